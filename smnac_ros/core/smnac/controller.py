"""
The sliding mode neuro-adaptive controller (SMNAC), Eqs. 12-31, 44 and 51-55.

One :class:`Smnac` object is one dynamic controller: a node (or the offline loop) holds it and
calls :meth:`Smnac.update` once per sample with the measured velocities ``x = (u, omega)``,
the kinematic controller's references ``x_ref`` and the command the robot got over the last
interval; it answers the velocity command for the robot's servos. While Sw1 is off,
:meth:`Smnac.observe` keeps its filters (and, by default, its learning) running.

The control law (Eq. 28)::

    e   = x - x_ref                                   (12)
    S   = e + Lambda int(e)                           (13)
    S_D = S - Phi sat(S / Phi)                        (44)
    u   = g^^-1 (-f^(x) - Lambda e - delta^(S) + dx_ref/dt - eta sat(S / Phi))

with ``f^ = f_nom + theta_f xi(x)`` (Eqs. 26, 29: a nominal model plus an RBF network on a grid
of centres), the input gain ``g^ = diag(theta_g)`` (Eq. 30) and the adaptive PI term
``delta^ = kP S + kI int(S)`` (Eq. 31). What adapts (``SmnacConfig.adaptation``):

- ``prediction`` (the default): ``theta_f`` and ``g^`` are the least-squares fit, with variable
  forgetting and a weak prior at the start, of the filtered one-step prediction error
  ``(x_k - x_{k-1}) / T - f^ - g^ u_{k-1}`` with the command actually applied
  (:meth:`Smnac._predict_step`);
- ``tracking``: the paper's S-driven laws, Eqs. 51-52 and 54-55 (:meth:`Smnac._track_step`),
  with a dead zone of their own;
- ``composite``: both (Slotine and Li's composite adaptation).

The PI gains follow Eq. 53 in every mode. Projection keeps ``g^``, the weights, the spreads,
the PI gains and the centres within bounds; saturated channels stop integrating. Nothing is
learned from a first sample, after a gap, or from a rejected sample.

Each sample is a transaction: :meth:`Smnac.update` and :meth:`Smnac.observe` compute the new
state aside (the learned quantities, the integrals, the regression, the least squares'
information and the dx_ref/dt filter) and commit it by assignment only when the command and
every new value are finite and within their bounds; otherwise, as for a sample that is not
finite, implausible or at a time that does not advance, they raise ``SampleError`` and the
controller is left exactly as it was. :meth:`Smnac.restart` starts a new time base (inputs
whose time jumped back) and keeps what was learned.

``docs/equations.md`` of the package gives every equation as implemented, the table equation
-> function -> test, and each departure from the paper with its reason and figure.

The implementation is the fast one (issue 9): the two channels' quantities are plain floats
(the control law channel by channel, the least squares' scalars, the regression's pairs, the
projection and the checks of the pairs), the neurons and the least squares are vectorised
over both channels (the weights and g^ are views of one stacked array that the next sample's
least squares starts from, kept by the commit with the scaled centres), and a sample's checks
look again at nothing that is still committed nor at what is finite by construction (the
activations; the projection of finite parameters plus a finite step). The straightforward
implementation it was derived from is kept as ``test/reference_core/smnac.py``;
``test/test_fast_core.py`` asks both for the same commands and learned state to 1e-9.

Compiled (issue 9): with numba installed, and unless the environment variable ``SMNAC_JIT`` is
``0`` when the controller is made, :meth:`Smnac.update` and :meth:`Smnac.observe` (with a
measured ``x``) check their inputs here and hand the rest of the sample to one compiled kernel,
:func:`smnac_ros.core._jit.step`: the dx_ref/dt filter, the activations, the prediction
term's least squares, the control law, the S-driven laws, the projection and the commit's
checks. Every adaptation mode, ``adapt`` on or off, and every configuration run on it; the
state it commits is the one this module keeps (the same ``_Learned`` and ``_Memory``, whose
arrays are then views of the sample's fresh buffer), so the two paths take over from each
other at any sample. What stays on the numpy path: an :meth:`observe` without ``x`` (nothing
to compute but the filter), ``_predict_step`` (the least squares alone, for the tests), and
everything outside a sample (state files, restart, reset). Without numba, with ``SMNAC_JIT=0``
or where numba can neither compile nor cache (:data:`JIT_PROBLEM` says why) the numpy path
runs, unchanged; ``test/test_fast_core.py`` compares both paths with the reference.

References
----------
Rossomando, Soria, Carelli (2013), Sects. 4.2-4.3, Eqs. 12-31, 43-44, 51-55. Slotine, Li,
"Composite adaptive control of robot manipulators", Automatica 25 (1989). Ioannou, Sun,
Robust Adaptive Control (1996). Fortescue, Kershenbaum, Ydstie, "Implementation of
self-tuning regulators with variable forgetting factors", Automatica 17 (1981).

"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
import json
import math
import os
from pathlib import Path
import sys
from typing import Any, NamedTuple

import numpy as np

from smnac_ros.core import rbf
from smnac_ros.core.errors import SampleError, StateFileError
from smnac_ros.core.filters import (all_finite, checked_pair, checked_sample, DerivativeState,
                                    FilteredDerivative, non_finite_derivative,
                                    PLAUSIBLE_FACTOR)
from smnac_ros.core.model import PIONEER_2DX, Theta
from smnac_ros.core.smnac.config import (
    ADAPTATION_LAWS, CENTRE_LAYOUTS, default_centres, grid_centres, Pair, SmnacConfig)

__all__ = ['SmnacConfig', 'SmnacOutput', 'Smnac', 'default_centres', 'grid_centres',
           'STATE_FORMAT', 'ADAPTATION_LAWS', 'CENTRE_LAYOUTS', 'PLAUSIBLE_FACTOR', 'jit_enabled',
           'jit_problem', 'JIT_PROBLEM']

#: ``format`` field of a learned-state file
STATE_FORMAT = 'smnac_ros/learned_state/1'
#: the bound of checked_pair that only asks for two finite numbers
_FINITE = (sys.float_info.max, sys.float_info.max)
_ZERO = (0.0, 0.0)
#: a.sum() and a.max() without their Python wrappers
_sum, _max = np.add.reduce, np.maximum.reduce
#: the compiled kernel's module (smnac_ros.core._jit) once imported; False: it cannot be here
_jit: Any = None
#: why the compiled kernel is not used ('' while it is, or before it was asked for)
JIT_PROBLEM = ''


def jit_enabled() -> bool:
    """
    Say whether a controller made now runs its samples on the compiled kernel.

    True unless the environment variable ``SMNAC_JIT`` is ``0`` or ``smnac_ros.core._jit``
    cannot be imported or compiled (no numba, numba cannot compile or cache here, or
    ``NUMBA_DISABLE_JIT`` is set: the reason is left in :data:`JIT_PROBLEM`). The first call
    with ``SMNAC_JIT`` not ``0`` imports numba and loads the kernel from numba's cache (about
    0.4 s; with an empty cache it compiles it, several seconds). The first :class:`Smnac`
    made asks, so a command that makes none (``smnac --help``, ``smnac switch``) never
    pays for numba; a timed loop calls this before it starts the clock.
    """
    global _jit, JIT_PROBLEM
    if os.environ.get('SMNAC_JIT', '') == '0':
        return False
    if _jit is None:
        try:
            from smnac_ros.core import _jit as module
        except Exception as exc:  # no numba, or numba cannot compile or cache the kernel here
            _jit, JIT_PROBLEM = False, f'{type(exc).__name__}: {exc}'
        else:
            if module.numba_config.DISABLE_JIT:  # the "kernel" would be Python: numpy is faster
                _jit, JIT_PROBLEM = False, 'NUMBA_DISABLE_JIT is set'
            else:
                _jit = module
    return _jit is not False


def jit_problem() -> str:
    """Return why a controller made now runs on numpy ('' when it runs on the kernel)."""
    if os.environ.get('SMNAC_JIT', '') == '0':
        return 'SMNAC_JIT=0'
    return '' if jit_enabled() else JIT_PROBLEM


class SmnacOutput(NamedTuple):
    """What one :meth:`Smnac.update` gives: the command and the internals to plot."""

    u1: float
    u2: float
    S: tuple[float, float]
    e: tuple[float, float]
    S_D: tuple[float, float]
    f_hat: tuple[float, float]
    g_hat: tuple[float, float]
    weight_norm: float
    saturated: bool
    adapted: bool


@dataclass
class _Learned:
    """
    The adapted quantities: what reset forgets and save_state writes.

    The arrays are never changed in place: an adapted sample builds a new ``_Learned``.
    """

    theta_f: np.ndarray
    c: np.ndarray
    zeta: np.ndarray
    theta_g: np.ndarray
    kp: np.ndarray
    ki: np.ndarray

    def copy(self) -> _Learned:
        return _Learned(*(np.array(getattr(self, f.name)) for f in fields(self)))

    def flat(self) -> np.ndarray:
        """Return every learned number in one vector (the order of the fields)."""
        return np.concatenate((self.theta_f.ravel(), self.c.ravel(), self.zeta, self.theta_g,
                               self.kp, self.ki))


class _Regression(NamedTuple):
    """
    The filtered one-step regression of the prediction-error term (both sides filtered).

    The two-channel quantities are pairs of floats; ``y``, ``u`` and ``eps2`` give them as
    arrays.
    """

    yf: Pair            # filtered (x_k - x_{k-1}) / T - mean f_nom
    xi: np.ndarray      # filtered mean activations, shape (m,)
    uf: Pair            # filtered applied command
    ready: bool
    e2: Pair            # mean square prediction error (the variable forgetting's)

    y = property(lambda self: np.array(self.yf))
    u = property(lambda self: np.array(self.uf))
    eps2 = property(lambda self: np.array(self.e2))


class _Memory(NamedTuple):
    """
    What a sample changes apart from the learned quantities and the dx_ref/dt filter.

    Never changed in place: a sample builds a new one, committed with the learned quantities
    and the filter state once all of them are finite and within bounds. The two-channel
    quantities are pairs of floats (the maths on them is plain float arithmetic).
    """

    t_prev: float | None          # time of the last accepted sample
    u_prev: Pair                  # the SMNAC's last command (the applied one when not given)
    int_e: Pair                   # int(e) of Eq. 13
    int_S: Pair                   # int(S) of Eq. 31
    x_prev: Pair | None           # the last sample, its activations and f_nom: the start of
    xi_prev: np.ndarray           # the next interval's regression (None: no sample to start
    f_nom_prev: Pair              # from)
    reg: _Regression
    R: np.ndarray | None          # information matrices of the least squares (None: not yet)
    engage: Pair | None           # command of an engage that the next sample applies


@dataclass
class Smnac:
    """The SMNAC dynamic controller; see the module docstring for the equations."""

    config: SmnacConfig = field(default_factory=SmnacConfig)
    nominal_theta: Theta = PIONEER_2DX
    adapt: bool = True

    def __post_init__(self) -> None:
        """Warm-start the network from the nominal model and clear the integrators."""
        cfg = self.config
        # per-configuration constants, once: the speed limits as floats and as an array, the
        # scale of the network's inputs, the identity of the least squares (one per channel)
        self._limits = (float(cfg.max_linear_speed), float(cfg.max_angular_speed))
        self._limit = np.array(self._limits)
        self._bound = PLAUSIBLE_FACTOR * self._limit
        self._bounds = (float(self._bound[0]), float(self._bound[1]))
        self._scales = (1.0 / self._limits[0], 1.0 / self._limits[1])
        self._scale = np.array(self._scales)
        self._dz_S = np.array(cfg.tracking_dead_zone)
        # Lambda, Phi, eta, the integrals' clamp and the speed limit of each channel (Eq. 28)
        self._law = tuple(zip(cfg.lambda_, cfg.boundary_layer, cfg.eta, cfg.integral_limit,
                              self._limits))
        self._nominal = self.nominal_theta.as_tuple()
        self._eye = np.eye(cfg.neurons + 1)
        self._eyes = np.stack((self._eye, self._eye))
        # the projection's bounds of p_i = (theta_f,i, g_i), row by row
        self._p_hi = np.array([[cfg.weight_max] * cfg.neurons + [cfg.g_max]] * 2)[:, :, None]
        self._p_lo = np.array([[-cfg.weight_max] * cfg.neurons + [cfg.g_min]] * 2)[:, :, None]
        # the centres' bound: 1.5 x the speed limits
        self._c_bound = 1.5 * self._limit
        # what the hot path works out once for the committed centres (_xi) and weights and g^
        # (_predict), installed by the commit: looked up by identity, the arrays are never
        # changed in place
        self._xi_cache: tuple[Any, ...] = (None, None, None, None)
        self._p_cache: tuple[Any, ...] = (None, None, None)
        # the compiled kernel (smnac_ros.core._jit): its constants, its buffer's size and
        # offsets (None: the numpy path)
        self._jit_cv = None
        if jit_enabled():
            self._jit_cv = _jit.constants(cfg, self._nominal)
            self._jit_at = _jit.offsets(cfg.neurons)
            # what the kernel committed last: the memory, the learned quantities, the filter's
            # state, and all of them laid out as the state part of its buffer
            self._jit_mem: _Memory | None = None
            self._jit_learned: _Learned | None = None
            self._jit_dx: DerivativeState | None = None
            self._jit_prev: np.ndarray | None = None
        self._initial = self.nominal_start()
        self.learned = self._initial.copy()
        self._set_prior(self._initial.copy())
        self._xref_dot = FilteredDerivative(cfg.derivative_time_constant, cfg.max_sample_gap,
                                            bound=self._bound)
        self.reset_integrators()

    # -- state -------------------------------------------------------------------------------

    def nominal_start(self) -> _Learned:
        """Return the start of learning: zero network weights, g^ = the nominal g."""
        cfg = self.config
        if cfg.centres == 'grid':
            c = grid_centres(cfg.neurons, cfg.max_linear_speed, cfg.max_angular_speed)
        else:
            c = default_centres(cfg.neurons, cfg.max_linear_speed, cfg.max_angular_speed)
        zeta = np.full(cfg.neurons, cfg.spread)
        g = np.clip(np.array(self.nominal_theta.g), cfg.g_min, cfg.g_max)
        return _Learned(theta_f=np.zeros((2, cfg.neurons)), c=c, zeta=zeta, theta_g=g,
                        kp=np.array(cfg.kp0), ki=np.array(cfg.ki0))

    def f_prior(self, x: np.ndarray) -> np.ndarray:
        """Nominal ``f(x)`` of Eq. 9 when ``model_prior`` is on, else zero."""
        return np.array(self._f_nom(*x))

    def _f_nom(self, u: float, w: float) -> Pair:
        """Return :meth:`f_prior` at ``x = (u, w)`` as two floats."""
        if not self.config.model_prior:
            return (0.0, 0.0)
        t1, t2, t3, t4, t5, t6 = self._nominal
        return ((t3 * w * w - t4 * u) / t1, (-t5 * u * w - t6 * w) / t2)

    def activations(self, x: np.ndarray) -> np.ndarray:
        """``xi(x)`` of Eq. 26 on velocities scaled by the speed limits."""
        return self._xi(self.learned, *x)

    def _xi(self, L: _Learned, u: float, w: float) -> np.ndarray:
        """Return ``xi`` at ``x = (u, w)``, every neuron at once (the scaled centres cached)."""
        c, zeta = L.c, L.zeta
        cache = self._xi_cache
        cs = cache[1] if cache[0] is c else c * self._scale
        nz2 = cache[3] if cache[2] is zeta else -(zeta * zeta)
        s0, s1 = self._scales
        return rbf.activations(np.array((u * s0, w * s1)), cs, zeta, nz2)

    def f_hat(self, x: Any) -> np.ndarray:
        """Return the learned ``f^(x) = f_prior(x) + theta_f xi(x)`` at velocities ``x``."""
        x = np.asarray(x, dtype=float)
        return self.f_prior(x) + self.learned.theta_f @ self.activations(x)

    def _set_prior(self, prior: _Learned) -> None:
        """Make ``prior`` the start that leakage and the least-squares prior pull towards."""
        self._prior = prior
        self._p0 = np.concatenate([prior.theta_f, prior.theta_g[:, None]], axis=1)
        self._p0_3 = self._p0[:, :, None]

    def reset_integrators(self) -> None:
        """Clear int(e), int(S), the filters, the least squares' information and the time."""
        m = self.config.neurons
        self._mem = _Memory(t_prev=None, u_prev=_ZERO, int_e=_ZERO, int_S=_ZERO, x_prev=None,
                            xi_prev=np.zeros(m), f_nom_prev=_ZERO,
                            reg=_Regression(_ZERO, np.zeros(m), _ZERO, False, _ZERO),
                            R=None, engage=None)
        self._xref_dot.reset()

    def restart(self) -> None:
        """
        Start a new time base, keeping what was learned and the least squares' information.

        For inputs whose time jumps back (a bag replayed again, a simulator restarted): the
        time of the last sample, the integrals, the dx_ref/dt filter and the regression's last
        sample are forgotten, as after a gap; the learned quantities, the information matrices
        ``R`` of the least squares and their error estimate stay, so learning goes on from the
        next sample (which, like a first sample, is not learned from).
        """
        m = self.config.neurons
        mem = self._mem
        self._mem = _Memory(t_prev=None, u_prev=_ZERO, int_e=_ZERO, int_S=_ZERO, x_prev=None,
                            xi_prev=np.zeros(m), f_nom_prev=_ZERO,
                            reg=mem.reg._replace(ready=False), R=mem.R, engage=mem.engage)
        self._xref_dot.reset()

    def reset(self) -> None:
        """Forget what was learned (back to the nominal start) and clear the integrators."""
        self.learned = self._initial.copy()
        self._set_prior(self._initial.copy())
        self.reset_integrators()

    # the tests' window on the memory (read-only: a sample replaces the memory as a whole)
    _t_prev = property(lambda self: self._mem.t_prev)
    _int_e = property(lambda self: np.array(self._mem.int_e))
    _int_S = property(lambda self: np.array(self._mem.int_S))
    _reg = property(lambda self: self._mem.reg)
    _R = property(lambda self: self._mem.R)

    def state_dict(self) -> dict[str, Any]:
        """
        Return the learned state as plain lists (JSON-ready).

        Once the least squares has started, three optional keys let learning resume where it
        stopped: ``R``, its information matrices (2 x (m+1) x (m+1)), ``eps2``, the error
        estimate of the variable forgetting, and ``p0``, the start its prior and the leakage
        pull towards (row i: ``theta_f,i`` then ``g_i``).
        """
        d = {f.name: getattr(self.learned, f.name).tolist() for f in fields(_Learned)}
        out = {'format': STATE_FORMAT, 'neurons': self.config.neurons, **d}
        mem = self._mem
        if mem.R is not None:
            out.update(R=mem.R.tolist(), eps2=list(mem.reg.e2), p0=self._p0.tolist())
        out['config'] = {k: list(v) if isinstance(v, tuple) else v
                         for k, v in asdict(self.config).items()}
        return out

    def load_state_dict(self, d: dict[str, Any], source: str = 'state') -> None:
        """
        Install a learned state from :meth:`state_dict`; checks shapes, bounds, finiteness.

        Without the optional ``R``, ``eps2`` and ``p0`` (a file of an earlier version), what
        is loaded becomes the start that the least squares' prior pulls towards and the least
        squares starts from that prior, as a fresh one. With them, learning resumes where it
        stopped: the controller continues exactly as the one that wrote the state would have
        after :meth:`restart`. ``R`` must be symmetric and positive definite (a Cholesky
        factor exists), ``eps2`` >= 0; ``p0`` is projected onto the bounds of g^ and the
        weights. Raises :class:`StateFileError` naming the key and what is wrong; nothing is
        installed then.
        """
        if not isinstance(d, dict) or d.get('format') != STATE_FORMAT:
            raise StateFileError(f'{source}: not a learned-state file (format {STATE_FORMAT})')
        m = self.config.neurons
        shapes = {'theta_f': (2, m), 'c': (m, 2), 'zeta': (m,), 'theta_g': (2,),
                  'kp': (2,), 'ki': (2,)}
        arrays = {name: self._state_array(d, name, shape, source, m)
                  for name, shape in shapes.items()}
        cfg = self.config
        if np.any(arrays['theta_g'] < cfg.g_min) or np.any(arrays['theta_g'] > cfg.g_max):
            raise StateFileError(
                f'{source}: theta_g {arrays["theta_g"].tolist()} outside '
                f'[g_min, g_max] = [{cfg.g_min}, {cfg.g_max}]')
        if np.any(arrays['zeta'] <= 0.0):
            raise StateFileError(f'{source}: spreads zeta must be > 0')
        saved = d.get('config', {})
        if isinstance(saved, dict) and saved.get('centres', cfg.centres) != cfg.centres:
            raise StateFileError(
                f'{source}: learned with centres: {saved.get("centres")}, this controller has '
                f'centres: {cfg.centres}')
        R, eps2, p0 = (self._state_array(d, name, shape, source, m) if name in d else None
                       for name, shape in (('R', (2, m + 1, m + 1)), ('eps2', (2,)),
                                           ('p0', (2, m + 1))))
        if R is not None:
            self._check_information(R, source)
        if eps2 is not None and np.any(eps2 < 0.0):
            raise StateFileError(f"{source}: 'eps2' {eps2.tolist()} must be >= 0 (a mean "
                                 'square error)')
        self.learned = self._project(_Learned(**arrays))
        if p0 is None:
            # what was loaded is the new start: leakage and the least-squares prior pull there
            self._set_prior(self.learned.copy())
        else:
            start = self._project(_Learned(p0[:, :m].copy(), self.learned.c, self.learned.zeta,
                                           p0[:, m].copy(), self.learned.kp, self.learned.ki),
                                  everything=False)
            self._set_prior(start)
        mem = self._mem
        reg = mem.reg if eps2 is None else mem.reg._replace(e2=_floats(eps2))
        self._mem = mem._replace(R=R, reg=reg)

    @staticmethod
    def _state_array(d: dict[str, Any], name: str, shape: tuple[int, ...], source: str,
                     neurons: int) -> np.ndarray:
        """Return ``d[name]`` as a finite float array of ``shape``, or raise StateFileError."""
        try:
            a = np.array(d[name], dtype=float)
        except KeyError:
            raise StateFileError(f'{source}: missing {name!r}') from None
        except (TypeError, ValueError):
            raise StateFileError(f'{source}: {name!r} is not an array of numbers') from None
        if a.shape != shape:
            raise StateFileError(
                f'{source}: {name!r} has shape {a.shape}, this controller needs {shape} '
                f'(neurons = {neurons})')
        if not np.all(np.isfinite(a)):
            raise StateFileError(f'{source}: {name!r} holds a non-finite value')
        return a

    @staticmethod
    def _check_information(R: np.ndarray, source: str) -> None:
        """Raise StateFileError unless each ``R_i`` is symmetric and positive definite."""
        for i, Ri in enumerate(R):
            scale = float(np.max(np.abs(Ri)))
            asym = float(np.max(np.abs(Ri - Ri.T)))
            if asym > 1e-9 * scale:
                raise StateFileError(
                    f"{source}: 'R' (information matrix of channel {i}) is not symmetric: "
                    f'|R - R^T| reaches {asym:.3g} against {scale:.3g}')
            try:
                np.linalg.cholesky(Ri)
            except np.linalg.LinAlgError:
                raise StateFileError(
                    f"{source}: 'R' (information matrix of channel {i}) is not positive "
                    'definite (no Cholesky factor)') from None

    def save_state(self, path: str | Path) -> None:
        """Write the learned state to ``path`` as JSON (atomically: a temporary file renamed)."""
        path = Path(path)
        tmp = path.with_name(path.name + '.tmp')
        try:
            tmp.write_text(json.dumps(self.state_dict(), indent=1) + '\n')
            tmp.replace(path)
        except OSError as exc:
            raise StateFileError(f'{path}: cannot write learned state ({exc})') from None

    def load_state(self, path: str | Path) -> None:
        """Load a learned state written by :meth:`save_state`."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise StateFileError(f'{path}: no such learned-state file') from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise StateFileError(f'{path}: cannot read learned state ({exc})') from None
        self.load_state_dict(d, str(path))

    @property
    def weight_norm(self) -> float:
        """Frobenius norm of the network weights theta_f."""
        return float(np.linalg.norm(self.learned.theta_f))

    # -- control -----------------------------------------------------------------------------

    def engage(self, t: float, command: tuple[float, float]) -> None:
        """
        Sw1 on at time ``t``, the robot having last received ``command``.

        The next accepted sample (:meth:`update` or :meth:`observe`) restarts the integrals,
        so that the surface starts from the current error, and takes ``command`` as the last
        one; a sample rejected meanwhile leaves the engagement pending. The derivative filter
        and the prediction regression keep running when :meth:`observe` fed them while Sw1 was
        off. Raises :class:`SampleError` (and changes nothing) unless ``command`` is two finite
        numbers (whether they are plausible is checked where they are used).
        """
        u = checked_pair(t, 'engage command', command, _FINITE)
        self._mem = self._mem._replace(engage=u)

    def _engaged(self) -> _Memory:
        """Return the memory with a pending engagement applied (not committed)."""
        mem = self._mem
        if mem.engage is None:
            return mem
        return mem._replace(u_prev=mem.engage, int_e=_ZERO, int_S=_ZERO, engage=None)

    def observe(self, t: float, x_ref: tuple[float, float],
                x: tuple[float, float] | None = None,
                applied: tuple[float, float] | None = None) -> None:
        """
        Feed a sample while the SMNAC is out of the loop (Sw1 off).

        The reference goes through the derivative filter. With the measured ``x`` and the
        command ``applied`` over the last interval (what the kinematic controller sent), the
        prediction-error term learns from the robot driven by someone else. Raises
        :class:`SampleError`, and changes nothing, as :meth:`update` does.
        """
        t, xm, xr = self._check(t, x_ref if x is None else x, x_ref)
        mem = self._engaged()
        if x is not None and self._jit_cv is not None:
            self._jit_sample(t, xm, xr, self._applied(t, applied, mem.u_prev), mem, False,
                             self.adapt and self.config.learn_while_off)
            return
        dx, dt, _ = self._derivative(t, xr)
        L, P = self.learned, None
        if x is not None:
            u_applied = self._applied(t, applied, mem.u_prev)
            xi = self._xi(L, *xm)
            f_nom = self._f_nom(*xm)
            reg, R, P = mem.reg, mem.R, None
            if self.adapt and self.config.learn_while_off and dt > 0.0:
                L, reg, R, P = self._predict(L, mem, dt, xm, xi, f_nom, u_applied)
            mem = mem._replace(u_prev=xr, x_prev=xm, xi_prev=xi, f_nom_prev=f_nom,
                               reg=reg if dt > 0.0 else reg._replace(ready=False), R=R)
        self._commit(t, L, mem._replace(t_prev=t), dx, None, P)

    def _derivative(self, t: float, xr: Pair) -> tuple[DerivativeState, float, Pair]:
        """
        Return the dx_ref/dt filter's proposal for a checked sample, its dt and its value.

        The sample's checks (:meth:`_check`) are the filter's own (the same bound, the time
        after the same last one), so the filter does not check again unless its time base
        and the controller's differ.
        """
        f = self._xref_dot
        if f.state.t_prev == self._mem.t_prev:
            return f.propose_pair(t, xr)
        dx, dt = f.propose(t, xr)
        return dx, dt, _floats(dx.value)

    def _applied(self, t: float, applied: Any, u_prev: Pair) -> Pair:
        """Return the command over the last interval: ``applied`` or the SMNAC's own, checked."""
        return checked_pair(t, 'applied command', u_prev if applied is None else applied,
                            self._bounds)

    def _check(self, t: float, x: Any, x_ref: Any) -> tuple[float, Pair, Pair]:
        return checked_sample(t, self._mem.t_prev, x, x_ref, self._bounds)

    def update(self, t: float, x: tuple[float, float], x_ref: tuple[float, float],
               applied: tuple[float, float] | None = None) -> SmnacOutput:
        """
        One control step: measured ``x = (u, omega)`` and reference ``x_ref`` at time ``t``.

        ``applied`` is the command the robot received over the last interval (Sw1 passes
        what it sent, a blend included); without it the SMNAC's own previous command is
        assumed. Returns the saturated command and the internals.

        Transactional: the new state is computed aside and committed only when the command,
        what was learned and every internal value are finite and within their bounds.
        Otherwise, and for a sample that is not finite, implausible (beyond
        ``PLAUSIBLE_FACTOR`` x the speed limits) or at a time that
        :func:`~smnac_ros.core.filters.check_time` rejects, it raises :class:`SampleError` and
        the controller is left exactly as it was.

        The two channels are decoupled, so Eqs. 12-13, 28, 31 and 44 are worked out on plain
        floats, channel by channel (:func:`_control_law`); the network and the least squares
        work on every neuron at once. On the compiled kernel (the module docstring) all of it
        is one call after the input checks.
        """
        mem = self._mem
        t, x, xr = checked_sample(t, mem.t_prev, x, x_ref, self._bounds)
        if mem.engage is not None:
            mem = self._engaged()
        u_applied = checked_pair(t, 'applied command', mem.u_prev if applied is None else applied,
                                 self._bounds)
        if self._jit_cv is not None:
            return self._jit_sample(t, x, xr, u_applied, mem, True, self.adapt)
        cfg = self.config
        dx, dt, dxr = self._derivative(t, xr)
        if dt == 0.0:  # first sample or after a gap: restart the integrals
            int_e0, int_S0 = _ZERO, _ZERO
        else:
            int_e0, int_S0 = mem.int_e, mem.int_S
        L = self.learned
        xi = self._xi(L, *x)
        f_nom = self._f_nom(*x)
        learn = self.adapt and dt > 0.0
        reg, R, P = mem.reg, mem.R, None
        if learn:
            # the last interval's regression first, so the command uses the newest f^, g^
            L, reg, R, P = self._predict(L, mem, dt, x, xi, f_nom, u_applied)
        # f^ = f_nom + theta_f xi (Eq. 29), then Eq. 28 on each channel
        net = (L.theta_f @ xi).tolist()
        kp, ki, g = L.kp.tolist(), L.ki.tolist(), L.theta_g.tolist()
        law0, law1 = self._law
        u0, S0, e0, SD0, fh0, ie0, is0, free0 = _control_law(
            x[0], xr[0], int_e0[0], int_S0[0], dt, *law0, f_nom[0] + net[0], kp[0], ki[0],
            dxr[0], g[0])
        u1, S1, e1, SD1, fh1, ie1, is1, free1 = _control_law(
            x[1], xr[1], int_e0[1], int_S0[1], dt, *law1, f_nom[1] + net[1], kp[1], ki[1],
            dxr[1], g[1])
        saturated = not (free0 and free1)
        # what this sample taught: the prediction term learns from the command applied over
        # the last interval even now; the S-driven laws and the PI gains wait while saturated
        adapted = learn and (cfg.adaptation != 'tracking' or not saturated)
        if learn:
            L = self._track_step(L, dt, x, (S0, S1), (SD0, SD1), (is0, is1), xi, u_applied,
                                 saturated)
        # the S-driven laws move the centres and spreads; otherwise xi(x) is still current
        moved = learn and cfg.adaptation != 'prediction'
        # anti-windup: a saturated channel keeps its integrals
        new = _Memory(t_prev=t, u_prev=(u0, u1),
                      int_e=(ie0 if free0 else int_e0[0], ie1 if free1 else int_e0[1]),
                      int_S=(is0 if free0 else int_S0[0], is1 if free1 else int_S0[1]),
                      x_prev=x, xi_prev=self._xi(L, *x) if moved else xi, f_nom_prev=f_nom,
                      reg=reg if dt > 0.0 else reg._replace(ready=False), R=R, engage=None)
        self._commit(t, L, new, dx, (u0, u1), P)
        return SmnacOutput(u0, u1, (S0, S1), (e0, e1), (SD0, SD1), (fh0, fh1),
                           tuple(L.theta_g.tolist()), _norm(L.theta_f), saturated, adapted)

    def _jit_sample(self, t: float, x: Pair, xr: Pair, u_applied: Pair, mem: _Memory,
                    control: bool, learn: bool) -> SmnacOutput | None:
        """
        Take a checked sample on the compiled kernel (:func:`smnac_ros.core._jit.step`).

        What :meth:`update` (``control``) or :meth:`observe` with a measured ``x`` does after
        their input checks, the dx_ref/dt filter included, in one call of compiled code: the
        same state, committed the same way (by assignment, once the kernel found every new
        value finite and within bounds), the same :class:`SampleError` otherwise. ``mem``: the
        memory with a pending engagement applied; ``learn``: the prediction term may learn
        (``adapt``, and for observe ``learn_while_off``). Returns the output of an update,
        None for an observe.

        The kernel starts from the state part of the last sample's buffer when the committed
        state is still the one it made (the learned quantities, the memory and the filter's
        state, by identity); otherwise from the same layout filled here
        (:meth:`_jit_state`).
        """
        jit, at = _jit, self._jit_at
        f = self._xref_dot
        fs = f.state
        committed = self._mem
        dx = None
        if fs.t_prev == committed.t_prev:  # the filter's checks are the sample's (_derivative)
            dt = 0.0 if fs.t_prev is None else t - fs.t_prev
            if fs.prev is None or dt > f.max_gap:
                dmode, dt = jit.RESTART, 0.0
            else:
                dmode = jit.FILTER_SAMPLE
            if (committed is self._jit_mem and self.learned is self._jit_learned
                    and fs is self._jit_dx):
                prev = self._jit_prev
            else:
                prev = self._jit_state(committed, fs)
        else:
            dx, dt = f.propose(t, xr)
            dmode, prev = jit.GIVEN, self._jit_state(committed, dx)
        buf = np.empty(at[-1])
        # the integrals restart with an engagement, and for an update after a first sample or
        # a gap
        status = jit.step(self._jit_cv, self._p0, prev, buf, control, bool(learn),
                          mem is not committed or (control and dt == 0.0), dmode, x[0], x[1],
                          xr[0], xr[1], u_applied[0], u_applied[1], dt)
        (u0, u1, S0, S1, e0, e1, SD0, SD1, fh0, fh1, g0, g1, wn, sat, adapted, ie0, ie1, is0,
         is1, fn0, fn1, yf0, yf1, uf0, uf1, e20, e21, ready, _, _, _, _, p_new, R_new, reg_new,
         rxi_new, cz_new, k_new) = buf[:at[0]].tolist()
        L = self.learned
        if p_new or k_new or cz_new:
            m = self.config.neurons
            L = _Learned(buf[at[0]:at[1]].reshape(2, m) if p_new else L.theta_f,
                         buf[at[4]:at[5]].reshape(m, 2) if cz_new else L.c,
                         buf[at[5]:at[6]] if cz_new else L.zeta,
                         buf[at[1]:at[2]] if p_new else L.theta_g,
                         buf[at[2]:at[3]] if k_new else L.kp, buf[at[3]:at[4]] if k_new else L.ki)
        if status:
            if status == jit.DERIVATIVE:
                raise SampleError(non_finite_derivative(xr, t, dt))
            raise SampleError(self._jit_problem(status, t, L, (u0, u1)))
        reg, R = mem.reg, mem.R
        if reg_new:
            reg = _Regression((yf0, yf1), buf[at[7]:at[8]] if rxi_new else reg.xi, (uf0, uf1),
                              ready != 0.0, (e20, e21))
        if R_new:
            m1 = self.config.neurons + 1
            R = buf[at[6]:at[7]].reshape(2, m1, m1)
        self.learned = self._jit_learned = L
        # the fields in order: t_prev, u_prev, int_e, int_S, x_prev, xi_prev, f_nom_prev, reg,
        # R, engage
        self._mem = self._jit_mem = _Memory(
            t, (u0, u1) if control else xr, (ie0, ie1), (is0, is1), x, buf[at[8]:at[9]],
            (fn0, fn1), reg if dt > 0.0 else reg._replace(ready=False), R, None)
        if dx is None:
            dx = DerivativeState(buf[at[9]:at[10]], buf[at[10]:at[11]], t)
        f.commit(dx)
        self._jit_dx = dx
        self._jit_prev = buf[:at[11]]
        if control:
            return SmnacOutput(u0, u1, (S0, S1), (e0, e1), (SD0, SD1), (fh0, fh1), (g0, g1),
                               wn, sat != 0.0, adapted != 0.0)
        return None

    def _jit_state(self, mem: _Memory, dx: DerivativeState) -> np.ndarray:
        """
        Return the committed state laid out as the state part of the kernel's buffer (new).

        The learned quantities, ``mem``'s floats and arrays (``R`` zero when there is none)
        and the derivative filter's ``dx``: its value, and its last sample (zero when none).
        """
        at, L = self._jit_at, self.learned
        h = np.zeros(at[11])
        r = mem.reg
        h[_jit.MEMORY_SLOTS] = (*mem.int_e, *mem.int_S, *mem.f_nom_prev, *r.yf, *r.uf, *r.e2,
                                r.ready, *(mem.x_prev or _ZERO), mem.x_prev is not None,
                                mem.R is not None)
        for k, a in enumerate((L.theta_f, L.theta_g, L.kp, L.ki, L.c, L.zeta, mem.R, r.xi,
                               mem.xi_prev, dx.value, dx.prev)):
            if a is not None:
                h[at[k]:at[k + 1]] = a.ravel()
        return h

    def _jit_problem(self, status: int, t: float, L: _Learned, cmd: Pair) -> str:
        """Return the message of the SampleError that the kernel's ``status`` stands for."""
        if status == _jit.SINGULAR:
            return _singular('an information matrix is not positive definite')
        if status == _jit.STEP:
            return _STEP_NOT_FINITE
        if status == _jit.COMMAND:
            problem = _command_not_finite(cmd)
        elif status == _jit.BOUNDS:
            problem = self._out_of_bounds(L)
        else:
            problem = _STATE_NOT_FINITE
        return _rejected(t, problem)

    # -- the transaction ---------------------------------------------------------------------

    def _commit(self, t: float, L: _Learned, mem: _Memory, dx: DerivativeState,
                cmd: Pair | None, P: tuple[Any, ...] | None = None) -> None:
        """
        Install a sample's new state, or raise :class:`SampleError` and change nothing.

        ``P``: what :meth:`_predict` stacked, ``(theta_f, theta_g, p)``; with the state, the
        commit keeps it (and the scaled centres and ``-zeta^2`` of ``L``) for the next
        sample.
        """
        problem = self._invalid(L, mem, dx, cmd)
        if problem:
            raise SampleError(_rejected(t, problem))
        self.learned = L
        self._mem = mem
        self._xref_dot.commit(dx)
        if P is not None:
            self._p_cache = P
        cache = self._xi_cache
        if cache[0] is not L.c or cache[2] is not L.zeta:
            self._xi_cache = (L.c, L.c * self._scale, L.zeta, -(L.zeta * L.zeta))

    def _invalid(self, L: _Learned, mem: _Memory, dx: DerivativeState,
                 cmd: Pair | None) -> str:
        """
        Say what of a sample's new state is non-finite or out of bounds ('' if nothing).

        The learned quantities in one vector against the bounds of their projection, the
        integrals against their clamp, the rest finite: the regression, f_nom, dx_ref/dt and
        the information matrices (an array that is still the committed one was checked when
        it was committed). Every comparison is false for a NaN.
        """
        if cmd is not None and not (abs(cmd[0]) <= self._limits[0]
                                    and abs(cmd[1]) <= self._limits[1]):
            return _command_not_finite(cmd)
        if not self._within_bounds(L):
            return self._out_of_bounds(L)
        old, r = self._mem, mem.reg
        b0, b1 = self.config.integral_limit
        (e0, e1), (s0, s1) = mem.int_e, mem.int_S
        # the activations and the regression's filtered mean of them are not looked at: xi is
        # exp of a finite argument <= 0 (a checked sample, centres and spreads within their
        # bounds), in [0, 1], and its filtered means stay there
        floats = (*mem.f_nom_prev, *dx.value.tolist())
        if r is not old.reg:
            floats += (*r.yf, *r.uf, *r.e2)
        if (abs(e0) <= b0 and abs(e1) <= b1 and abs(s0) <= b0 and abs(s1) <= b1
                and all_finite(*floats)
                and (mem.R is None or mem.R is old.R or _all_finite(mem.R))):
            return ''
        return _STATE_NOT_FINITE

    def _within_bounds(self, L: _Learned) -> bool:
        """
        Say whether the learned quantities ``L`` are within the bounds of the projection.

        False for a NaN. An array that is still the committed one is not looked at again: what
        is committed was within its bounds (this check, the projection of a loaded state, or
        the nominal start).
        """
        cfg, old = self.config, self.learned
        return ((L.theta_g is old.theta_g or _within(L.theta_g, cfg.g_min, cfg.g_max))
                and (L.kp is old.kp or _within(L.kp, 0.0, cfg.kp_max))
                and (L.ki is old.ki or _within(L.ki, 0.0, cfg.ki_max))
                and (L.theta_f is old.theta_f
                     or _max(np.abs(L.theta_f), None) <= cfg.weight_max)
                and (L.zeta is old.zeta
                     or (L.zeta.min() >= cfg.zeta_min and L.zeta.max() <= cfg.zeta_max))
                and (L.c is old.c or bool((np.abs(L.c) <= self._c_bound).all())))

    def _out_of_bounds(self, L: _Learned) -> str:
        cfg = self.config
        checks = (('g^', L.theta_g, cfg.g_min, cfg.g_max),
                  ('the weights', L.theta_f, -cfg.weight_max, cfg.weight_max),
                  ('the spreads', L.zeta, cfg.zeta_min, cfg.zeta_max),
                  ('kP', L.kp, 0.0, cfg.kp_max), ('kI', L.ki, 0.0, cfg.ki_max))
        for name, a, lo, hi in checks:
            if not np.all((lo <= a) & (a <= hi)):
                return f'{name} {a.tolist()} would leave [{lo:g}, {hi:g}] or not be finite'
        return f'the centres {L.c.tolist()} would leave 1.5 x the speed limits or not be finite'

    # -- adaptation --------------------------------------------------------------------------

    def _remember(self, x: np.ndarray, xi: np.ndarray, f_nom: np.ndarray, dt: float) -> None:
        """Keep this sample as the start of the next interval's regression (at once)."""
        mem = self._mem
        reg = mem.reg if dt != 0.0 else mem.reg._replace(ready=False)
        self._mem = mem._replace(x_prev=_floats(x), xi_prev=xi, f_nom_prev=_floats(f_nom),
                                 reg=reg)

    def _predict_step(self, dt: float, x: np.ndarray, xi: np.ndarray, f_nom: np.ndarray,
                      u_applied: np.ndarray) -> None:
        """Apply :meth:`_predict` to this controller at once (update does it in its commit)."""
        L, reg, R, _ = self._predict(self.learned, self._mem, dt, _floats(x), xi,
                                     _floats(f_nom), _floats(u_applied))
        self.learned = L
        self._mem = self._mem._replace(reg=reg, R=R)

    def _predict(self, L: _Learned, mem: _Memory, dt: float, x: Pair, xi: np.ndarray,
                 f_nom: Pair, u_applied: Pair) -> tuple[_Learned, _Regression, np.ndarray | None]:
        """
        Learn f^ and g^ from the prediction error of the last interval (least squares).

        Returns the new learned quantities, regression and information matrices (``L`` and
        ``mem`` are not changed). Over the interval ``[t_{k-1}, t_k]`` the command ``u`` was
        held, so by the trapezoidal rule ``(x_k - x_{k-1}) / T = mean f(x) + g u``. Both
        sides go through the same first-order filter (time constant ``prediction_filter``),
        which keeps the relation for constant parameters and removes most of the difference
        quotient's noise. With
        ``phi_i = (xi_f, u_f,i)`` and the error ``eps_i = y_f,i - theta_f,i xi_f - g_i u_f,i``
        outside a dead zone sized from ``velocity_noise``, ``p_i = (theta_f,i, g_i)`` is the
        least-squares fit of the regression with exponential forgetting ``lambda = exp(-T /
        prediction_memory)`` and a prior ``R0 = prediction_prior / T I`` at the start of
        learning (stabilised forgetting: the information matrix never falls below ``R0``, so
        the gain stays bounded where the data do not excite), in recursive form::

            R_i   = lambda R_i + phi_i phi_i^T + (1 - lambda) R0
            p_i  += R_i^-1 (phi_i eps_D,i + (1 - lambda) R0 (p0_i - p_i))

        References: Slotine and Li, "Composite adaptive control of robot manipulators",
        Automatica 25 (1989); Ioannou and Sun, Robust Adaptive Control (1996), Sects. 4.3.6
        (least squares with forgetting) and 8.5.4 (dead zones); Kulhavy and Zarrop, "On a
        general concept of forgetting", Int. J. Control 58 (1993) (stabilised forgetting).

        The scalars of each channel (the regression's left side, the error, its dead zone,
        the forgetting) are plain floats; the regressors, the parameters and the information
        matrices are arrays over the two channels, one numpy operation for both.
        """
        cfg = self.config
        reg, R_prev = mem.reg, mem.R
        if mem.x_prev is None or cfg.adaptation == 'tracking':
            return L, reg, R_prev, None
        (x0, x1), (xp0, xp1) = x, mem.x_prev
        (fp0, fp1), (fn0, fn1) = mem.f_nom_prev, f_nom
        y = ((x0 - xp0) / dt - 0.5 * (fp0 + fn0), (x1 - xp1) / dt - 0.5 * (fp1 + fn1))
        xi_sum = mem.xi_prev + xi  # twice the trapezoidal mean of the activations
        u = (_clip(u_applied[0], self._limits[0]), _clip(u_applied[1], self._limits[1]))
        alpha = dt / (cfg.prediction_filter + dt)
        if not reg.ready:
            return L, _Regression(y, 0.5 * xi_sum, u, True, reg.e2), R_prev, None
        # the filter y += alpha (raw - y) on both sides of the regression
        (a0, a1), (b0, b1) = reg.yf, y
        ry = (a0 + alpha * (b0 - a0), a1 + alpha * (b1 - a1))
        rxi = (1.0 - alpha) * reg.xi + (0.5 * alpha) * xi_sum
        (a0, a1), (b0, b1) = reg.uf, u
        ru = (a0 + alpha * (b0 - a0), a1 + alpha * (b1 - a1))
        m = cfg.neurons
        # the error eps_i = y_f,i - theta_f,i xi_f - g_i u_f,i, its dead zone (the noise of
        # the filtered difference quotient: sigma alpha / T sqrt(2 / (2 - alpha))) and the
        # variable forgetting: the memory shortens as the mean square error exceeds what
        # noise and the tolerance explain (Fortescue, Kershenbaum, Ydstie 1981)
        net, g = (L.theta_f @ rxi).tolist(), L.theta_g.tolist()
        noise = alpha / dt * math.sqrt(2.0 / (2.0 - alpha))
        beta = dt / (1.0 + dt)
        rho = cfg.prediction_prior / dt
        (n0, n1), (tol0, tol1), (e2_0, e2_1) = (cfg.velocity_noise, cfg.prediction_tolerance,
                                                reg.e2)
        k = cfg.dead_zone_sigmas, beta, dt, cfg.prediction_memory, cfg.prediction_memory_min
        eD0, e2_0, lam0 = _forgetting(ry[0] - (net[0] + g[0] * ru[0]), e2_0, n0 * noise, tol0, *k)
        eD1, e2_1, lam1 = _forgetting(ry[1] - (net[1] + g[1] * ru[1]), e2_1, n1 * noise, tol1, *k)
        reg = _Regression(ry, rxi, ru, True, (e2_0, e2_1))
        if R_prev is None:
            R_prev = rho * self._eyes
        if eD0 == 0.0 and eD1 == 0.0:  # inside its dead zone a channel keeps p_i and R_i
            return L, reg, R_prev, None
        # parameters p_i = (theta_f,i, g_i) and regressors phi_i = (xi_f, u_f,i) as columns,
        # shape (2, m + 1, 1); p is the array that theta_f and g^ are views of when the last
        # sample's least squares made them
        cache = self._p_cache
        if cache[0] is L.theta_f and cache[1] is L.theta_g:
            p = cache[2]
        else:
            p = np.concatenate((L.theta_f, L.theta_g[:, None]), axis=1)[:, :, None]
        phi = np.empty((2, m + 1, 1))
        phi[:, :m, 0] = rxi
        phi[0, m, 0], phi[1, m, 0] = ru
        # per channel: lambda_i, (1 - lambda_i) rho and eps_D,i, as (2, 1, 1) columns
        col = np.array((lam0, lam1, (1.0 - lam0) * rho, (1.0 - lam1) * rho, eD0, eD1))
        col.shape = (3, 2, 1, 1)  # in place: no view to make
        lam, prior, err = col[0], col[1], col[2]
        R = lam * R_prev + phi * phi.transpose(0, 2, 1)
        R += prior * self._eye
        rhs = phi * err + prior * (self._p0_3 - p)
        try:
            step = np.linalg.solve(R, rhs)
        except np.linalg.LinAlgError as exc:
            raise SampleError(_singular(str(exc))) from None
        if not _all_finite(step):  # the projection would hide an infinite step
            raise SampleError(_STEP_NOT_FINITE)
        if eD0 != 0.0 and eD1 != 0.0:
            p = p + step
        else:
            keep = np.array((eD0 != 0.0, eD1 != 0.0))
            R = np.where(keep[:, None, None], R, R_prev)
            p = p + np.where(keep[:, None, None], step, 0.0)
        L = self._project(_Learned(p[:, :m, 0], L.c, L.zeta, p[:, m, 0], L.kp, L.ki),
                          everything=False, stacked=p)
        # what the next sample starts from: the projected stack, when theta_f and g^ are its
        # views
        base = L.theta_f.base
        P = (L.theta_f, L.theta_g, base) if base is not None and L.theta_g.base is base else None
        return L, reg, R, P

    def _track_step(self, L: _Learned, dt: float, x: Pair, S: Pair, S_D: Pair, int_S: Pair,
                    xi: np.ndarray, u_applied: Pair, saturated: bool) -> _Learned:
        """
        Eqs. 51-55 integrated over ``dt``, the leakage, then the projection onto the bounds.

        Returns the new learned quantities (``L`` is not changed). The weights and g^
        (Eqs. 51-52) and the centres and spreads (Eqs. 54-55) learn from ``S`` outside a
        dead zone sized from the odometry noise (``velocity_noise``), not from the robust
        term's boundary layer; the PI gains (Eq. 53), which only grow, keep the boundary
        layer's ``S_D``. g^ learns with the command applied over the last interval.
        Nothing S-driven is learned while the command saturates (the robot did not get what
        the law assumed) nor under ``adaptation: prediction``. The leakage towards the start
        acts on every adapted sample.
        """
        cfg = self.config
        g1, g2, g3, g4, g5 = cfg.gamma
        theta_f, c, zeta, theta_g, kp, ki = L.theta_f, L.c, L.zeta, L.theta_g, L.kp, L.ki
        sigma = cfg.leakage
        s_driven = cfg.adaptation != 'prediction' and not saturated
        if not saturated:
            (kp0, kp1), (ki0, ki1), (SD0, SD1) = kp.tolist(), ki.tolist(), S_D
            if (SD0 == 0.0 and SD1 == 0.0 and not (s_driven or sigma != 0.0)
                    and kp0 > 0.0 and kp1 > 0.0 and ki0 > 0.0 and ki1 > 0.0):
                # inside the boundary layer the PI gains add zero (gain + 0.0 is the gain
                # when it is > 0), and nothing else moves
                return L
            kp = (kp0 + dt * g3 * SD0 * S[0], kp1 + dt * g3 * SD1 * S[1])
            ki = (ki0 + dt * g3 * SD0 * int_S[0], ki1 + dt * g3 * SD1 * int_S[1])
            if not (s_driven or sigma != 0.0):
                # only the PI gains moved: the rest is where the last projection (or the
                # commit's check) left it, within its bounds
                return _Learned(theta_f, c, zeta, theta_g, _clipped(kp, 0.0, cfg.kp_max),
                                _clipped(ki, 0.0, cfg.ki_max))
            kp, ki = np.array(kp), np.array(ki)
        if s_driven:
            S = np.array(S)
            S_L = S - np.clip(S, -self._dz_S, self._dz_S)
            dxi_dc, dxi_dzeta = rbf.gradients(np.array(x) * self._scale, c * self._scale, zeta,
                                              xi)
            s = theta_f.T @ S_L  # sum_i S_L,i theta_f,ij
            theta_f = theta_f + dt * g1 * np.outer(S_L, xi)
            theta_g = theta_g + dt * g2 * S_L * np.array(u_applied)
            c = c + dt * g4 * s[:, None] * dxi_dc * self._scale
            zeta = zeta + dt * g5 * s * dxi_dzeta
        if sigma != 0.0:
            theta_f = theta_f - dt * sigma * (theta_f - self._prior.theta_f)
            theta_g = theta_g - dt * sigma * (theta_g - self._prior.theta_g)
        if s_driven or sigma != 0.0:
            return self._project(_Learned(theta_f, c, zeta, theta_g, kp, ki))
        return L  # saturated under the prediction term: nothing moved

    def _project(self, L: _Learned, everything: bool = True,
                 stacked: np.ndarray | None = None) -> _Learned:
        """
        Return ``L`` projected onto the bounds (``L`` is not changed).

        g^ in [g_min, g_max], zeta in [zeta_min, zeta_max], the weights, the PI gains and the
        centres bounded; ``everything=False``: only the weights and g^ (what the prediction
        term moves). ``stacked``: the weights and g^ of ``L`` as one (2, m + 1, 1) array (the
        least squares'), projected at once (np.clip's numbers); the weights and g^ returned
        are views of the projected array.
        """
        cfg = self.config
        if stacked is not None:
            p = np.minimum(np.maximum(stacked, self._p_lo), self._p_hi)
            m = cfg.neurons
            return _Learned(p[:, :m, 0], L.c, L.zeta, p[:, m, 0], L.kp, L.ki)
        theta_g = _clip_pair(L.theta_g, cfg.g_min, cfg.g_max)
        theta_f = np.minimum(np.maximum(L.theta_f, -cfg.weight_max), cfg.weight_max)  # np.clip
        if not everything:
            return _Learned(theta_f, L.c, L.zeta, theta_g, L.kp, L.ki)
        bound = self._c_bound
        return _Learned(theta_f, np.clip(L.c, -bound, bound),
                        np.clip(L.zeta, cfg.zeta_min, cfg.zeta_max), theta_g,
                        _clip_pair(L.kp, 0.0, cfg.kp_max), _clip_pair(L.ki, 0.0, cfg.ki_max))


#: what a sample's rejection says, on the numpy path and the kernel alike
_STEP_NOT_FINITE = ('sample rejected: the least-squares step would not be finite; the '
                    'controller is left as it was')
_STATE_NOT_FINITE = ('its integrals, dx_ref/dt, the prediction regression or the information '
                     'matrix of the least squares would not be finite')


def _singular(why: str) -> str:
    return (f'sample rejected: the least squares cannot take it ({why}); the controller is '
            'left as it was')


def _command_not_finite(cmd: Pair) -> str:
    return f'its command {list(cmd)} is not finite'


def _rejected(t: float, problem: str) -> str:
    return f'sample at t={t} rejected: {problem}; the controller is left as it was'


def _clip(v: float, bound: float) -> float:
    """Return ``v`` clipped to ``[-bound, bound]`` (a NaN stays a NaN, as with np.clip)."""
    return -bound if v < -bound else bound if v > bound else v


def _clip_pair(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Return the two elements of ``a`` clipped to ``[lo, hi]``, as np.clip does, on floats."""
    return _clipped(a.tolist(), lo, hi)


def _clipped(a: Pair, lo: float, hi: float) -> np.ndarray:
    """Return the pair ``a`` clipped to ``[lo, hi]`` as an array (a NaN stays a NaN)."""
    a0, a1 = a
    return np.array((lo if a0 < lo else hi if a0 > hi else a0,
                     lo if a1 < lo else hi if a1 > hi else a1))


def _within(a: np.ndarray, lo: float, hi: float) -> bool:
    """Say whether both elements of ``a`` lie in ``[lo, hi]`` (false for a NaN)."""
    a0, a1 = a.tolist()
    return lo <= a0 <= hi and lo <= a1 <= hi


def _floats(a: Any) -> Pair:
    """Return the two elements of ``a`` as floats."""
    return (float(a[0]), float(a[1]))


def _all_finite(a: np.ndarray) -> bool:
    """
    Say whether every element of ``a`` is finite.

    A finite sum says so at once (an inf or a NaN makes the sum an inf or a NaN); only a sum
    that is not finite, which finite elements can also give by overflowing, asks each element.
    """
    return math.isfinite(_sum(a, None)) or bool(np.isfinite(a).all())


def _norm(a: np.ndarray) -> float:
    """Return the Frobenius norm of ``a`` (np.linalg.norm's, to rounding)."""
    if a.ndim == 2 and a.shape[0] == 2:  # theta_f: its rows as lists (a view needs no copy)
        r0, r1 = a.tolist()
        return math.hypot(*r0, *r1)
    return math.hypot(*a.ravel().tolist())


def _forgetting(e: float, e2: float, sigma_y: float, tol: float, sigmas: float, beta: float,
                dt: float, memory: float, memory_min: float) -> tuple[float, float, float]:
    """
    Return ``(eps_D, eps2, lambda)`` of one channel of the prediction error ``e``.

    ``eps_D``: ``e`` outside its dead zone of ``sigmas`` x the noise ``sigma_y``; ``eps2``:
    the mean square error, filtered with ``beta``; ``lambda = exp(-T / memory)``, the memory
    shortened (down to ``memory_min``) as eps2 exceeds what the noise and ``tol`` explain.
    """
    b = sigmas * sigma_y
    eps_D = e - (-b if e < -b else b if e > b else e)  # e - _clip(e, b)
    e2 = e2 + beta * (e * e - e2)
    memory = max(memory / (1.0 + e2 / (sigma_y * sigma_y + tol * tol)), memory_min)
    return eps_D, e2, math.exp(-dt / memory)


def _control_law(x: float, x_ref: float, int_e0: float, int_S0: float, dt: float, lam: float,
                 phi: float, eta: float, int_limit: float, limit: float, f_hat: float,
                 kp: float, ki: float, dx_ref: float,
                 g: float) -> tuple[float, float, float, float, float, float, float, bool]:
    """
    Return Eq. 28 on one channel: ``(u, S, e, S_D, f^, int(e), int(S), free)``.

    ``e = x - x_ref`` (12), ``S = e + Lambda int(e)`` (13) with ``int(e)`` clamped,
    ``S_D = S - Phi sat(S / Phi)`` (44), ``delta^ = kP S + kI int(S)`` (31) with ``int(S)``
    clamped, and ``u = g^^-1 (-f^ - Lambda e - delta^ + dx_ref/dt - eta sat(S / Phi))``
    saturated at ``limit``; ``free``: ``u`` did not saturate (false for a NaN).
    """
    # the clamps are _clip written out (this runs twice a sample)
    e = x - x_ref
    v = int_e0 + e * dt
    int_e = -int_limit if v < -int_limit else int_limit if v > int_limit else v
    S = e + lam * int_e
    v = S / phi
    sat = -1.0 if v < -1.0 else 1.0 if v > 1.0 else v
    S_D = S - phi * sat
    v = int_S0 + S * dt
    int_S = -int_limit if v < -int_limit else int_limit if v > int_limit else v
    delta_hat = kp * S + ki * int_S
    u = (-f_hat - lam * e - delta_hat + dx_ref - eta * sat) / g
    u_sat = -limit if u < -limit else limit if u > limit else u
    return u_sat, S, e, S_D, f_hat, int_e, int_S, u_sat == u
