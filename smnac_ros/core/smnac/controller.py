"""
The SMNAC dynamic controller: one :class:`Smnac` object per robot, one call per sample.

A node (or the offline loop) holds a :class:`Smnac` and calls :meth:`Smnac.update` once per
sample with the measured velocities ``x = (u, omega)``, the kinematic controller's references
``x_ref`` and the command the robot got over the last interval; it answers the velocity
command for the robot's servos. While Sw1 is off, :meth:`Smnac.observe` keeps its filters
(and, by default, its learning) running.

This module checks the inputs, holds the state and runs the transaction; the equations are
:mod:`~smnac_ros.core.smnac.laws` (each once), the state and gains records
:mod:`~smnac_ros.core.smnac.records`, and which code runs the laws
:mod:`~smnac_ros.core.smnac.backend`. What adapts (``SmnacConfig.adaptation``):
``prediction`` (the default: the least squares of the filtered one-step prediction error with
the command actually applied), ``tracking`` (the paper's S-driven laws, Eqs. 51-55) or
``composite`` (both). The PI gains follow Eq. 53 in every mode.

Each sample is a transaction: :meth:`Smnac.update` and :meth:`Smnac.observe` give the laws a
copy of the committed state record and commit it (read-only) only when the laws find the
command and every new value finite and within bounds; otherwise, as for a sample that is not
finite, implausible or at a time that does not advance, they raise ``SampleError`` and the
controller is left exactly as it was. :meth:`Smnac.restart` starts a new time base (inputs
whose time jumped back) and keeps what was learned.

``docs/equations.md`` gives every equation as implemented with the function that computes it.

References
----------
Rossomando, Soria, Carelli (2013), Sects. 4.2-4.3, Eqs. 12-31, 43-44, 51-55.

"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
import math
from pathlib import Path
import sys
from typing import Any, NamedTuple

import numpy as np

from smnac_ros.core.errors import SampleError, StateFileError
from smnac_ros.core.filters import (checked_pair, checked_sample, non_finite_derivative,
                                    PLAUSIBLE_FACTOR)
from smnac_ros.core.model import PIONEER_2DX, Theta
from smnac_ros.core.smnac import laws
from smnac_ros.core.smnac.backend import Backend, select
from smnac_ros.core.smnac.config import (ADAPTATION_LAWS, CENTRE_LAYOUTS, default_centres,
                                         grid_centres, Pair, SmnacConfig)
from smnac_ros.core.smnac.records import (BANK, frozen, LEARNED, make_gains, new_state, Record,
                                          SmnacOutput)

__all__ = ['SmnacConfig', 'SmnacOutput', 'Smnac', 'Learned', 'default_centres',
           'grid_centres', 'STATE_FORMAT', 'ADAPTATION_LAWS', 'CENTRE_LAYOUTS',
           'PLAUSIBLE_FACTOR']

#: ``format`` field of a learned-state file
STATE_FORMAT = 'smnac_ros/learned_state/1'
#: the bound of checked_pair that only asks for two finite numbers
_FINITE = (sys.float_info.max, sys.float_info.max)
#: what restart and reset_integrators start the memory from: the fields and their values
_RESTART = {'t_prev': np.nan, 'u_prev': 0.0, 'int_e': 0.0, 'int_S': 0.0, 'has_x_prev': False,
            'x_prev': 0.0, 'xi_prev': 0.0, 'f_nom_prev': 0.0, 'reg_ready': False,
            'dx_ref': 0.0, 'x_ref_prev': 0.0}
_FORGET = {**_RESTART, 'engaging': False, 'engage_u': 0.0, 'reg_y': 0.0, 'reg_xi': 0.0,
           'reg_u': 0.0, 'eps2': 0.0, 'eps2_start': 0.0, 'eps2_learned': 0.0, 'has_R': False,
           'R': 0.0, 'band_m': 0.0, 'learned_for': 0.0}


class Learned(NamedTuple):
    """The learned quantities as arrays (a start of learning, or what a state file holds)."""

    theta_f: np.ndarray
    c: np.ndarray
    zeta: np.ndarray
    theta_g: np.ndarray
    kp: np.ndarray
    ki: np.ndarray


def _replaced(state: Record, **values: Any) -> Record:
    """Return a committed copy of ``state`` with ``values`` in those fields."""
    s = state.copy()
    for name, value in values.items():
        s[name] = value
    return frozen(s)


@dataclass
class Smnac:
    """The SMNAC dynamic controller; see the module docstring and :mod:`.laws`."""

    config: SmnacConfig = field(default_factory=SmnacConfig)
    nominal_theta: Theta = PIONEER_2DX
    adapt: bool = True
    #: which code runs the laws: ``auto``, ``compiled`` or ``python`` (:mod:`.backend`)
    backend: str = 'auto'

    def __post_init__(self) -> None:
        """Start from the nominal model: zero network weights, g^ = the nominal g."""
        cfg = self.config
        self._backend: Backend = select(self.backend)
        self.backend = self._backend.name
        self._gains = make_gains(cfg, self.nominal_theta)
        self._g = self._gains.view(np.recarray)[0]  # the gains by attribute, for Python
        self._limits = (float(cfg.max_linear_speed), float(cfg.max_angular_speed))
        self._bounds = (PLAUSIBLE_FACTOR * self._limits[0], PLAUSIBLE_FACTOR * self._limits[1])
        self._initial = self.nominal_start()
        self._state = self._fresh(self._initial, self._initial)

    # -- state -------------------------------------------------------------------------------

    @property
    def state(self) -> np.record:
        """Return the committed state record (read-only; fields: :data:`.records.STATE`)."""
        return self._state.view(np.recarray)[0]

    @property
    def learned(self) -> np.record:
        """Return what was learned: the state record (``theta_f``, ``c``, ``zeta``, ...)."""
        return self._state.view(np.recarray)[0]

    @property
    def why(self) -> str:
        """Why the ``python`` backend runs where ``auto`` was asked for ('' otherwise)."""
        return self._backend.why

    def describe_backend(self) -> str:
        """Return a line for a log: which backend runs the samples, and why."""
        return self._backend.describe()

    def nominal_start(self) -> Learned:
        """Return the start of learning: zero network weights, g^ = the nominal g."""
        cfg = self.config
        layout = grid_centres if cfg.centres == 'grid' else default_centres
        c = layout(cfg.neurons, cfg.max_linear_speed, cfg.max_angular_speed)
        g = np.clip(np.array(self.nominal_theta.g), cfg.g_min, cfg.g_max)
        return Learned(np.zeros((2, cfg.neurons)), c, np.full(cfg.neurons, cfg.spread), g,
                       np.array(cfg.kp0), np.array(cfg.ki0))

    def _fresh(self, learned: Learned, start: Learned) -> Record:
        """Return a state of ``learned`` with no memory, pulled towards ``start``."""
        p0 = np.concatenate([start.theta_f, np.asarray(start.theta_g)[:, None]], axis=1)
        return new_state(self.config.neurons, learned._asdict(), p0)

    def f_prior(self, x: Any) -> np.ndarray:
        """Nominal ``f(x)`` of Eq. 9 when ``model_prior`` is on, else zero."""
        u, w = (float(v) for v in x)
        return np.array(laws.f_nominal(self._g, u, w))

    def activations(self, x: Any) -> np.ndarray:
        """``xi(x)`` of Eq. 26 on velocities scaled by the speed limits."""
        u, w = (float(v) for v in x)
        s = self.state
        out = np.empty(self.config.neurons)
        laws.activations(u, w, s.c, s.zeta, self._g.scale, out)
        return out

    def f_hat(self, x: Any) -> np.ndarray:
        """Return the learned ``f^(x) = f_prior(x) + theta_f xi(x)`` at velocities ``x``."""
        return self.f_prior(x) + self.state.theta_f @ self.activations(x)

    @property
    def band_correlation(self) -> tuple[float, float]:
        """
        Return per channel how the command and the measured velocity move together.

        :func:`.laws.band_correlation`, in the band of a swing (about 0.2-1 Hz): near +1 the
        base follows the command; below :data:`.laws.SWING_CORR`, with g^ falling below half
        its last second's mean, the bound guard fires (its swing trigger).
        """
        s = self.state
        return (float(laws.band_correlation(s, 0)), float(laws.band_correlation(s, 1)))

    @property
    def acceleration_limits(self) -> tuple[float, float]:
        """
        Return the acceleration limits the prediction term learns with (0: none).

        Per channel the told limit (``max_linear_acceleration``, ``max_angular_acceleration``)
        where it is > 0, else the online estimate (``estimate_acceleration_limits``; 0 until
        the bank of ramp models has ``limit_estimate_window`` of data, or when no limit
        predicts better than none).
        """
        cfg, est = self.config, self.state.accel_hat
        told = (cfg.max_linear_acceleration, cfg.max_angular_acceleration)
        return tuple(float(a) if a > 0.0 else (float(e) if cfg.estimate_acceleration_limits
                                               else 0.0)
                     for a, e in zip(told, est))  # type: ignore[return-value]

    @property
    def weight_norm(self) -> float:
        """Frobenius norm of the network weights theta_f."""
        return float(np.linalg.norm(self.state.theta_f))

    def reset_integrators(self) -> None:
        """Clear int(e), int(S), the filters, the least squares' information and the time."""
        self._state = _replaced(self._state, **_FORGET)

    def restart(self) -> None:
        """
        Start a new time base, keeping what was learned and the least squares' information.

        For inputs whose time jumps back (a bag replayed again, a simulator restarted): the
        time of the last sample, the integrals, the dx_ref/dt filter and the regression's last
        sample are forgotten, as after a gap; the learned quantities, the information matrices
        ``R`` of the least squares and their error estimate stay, so learning goes on from the
        next sample (which, like a first sample, is not learned from).
        """
        self._state = _replaced(self._state, **_RESTART)

    def reset(self) -> None:
        """Forget what was learned (back to the nominal start) and clear the integrators."""
        self._state = self._fresh(self._initial, self._initial)

    def state_dict(self) -> dict[str, Any]:
        """
        Return the learned state as plain lists (JSON-ready).

        Once the least squares has started, five optional keys let learning resume where it
        stopped: ``R``, its information matrices (2 x (m+1) x (m+1)), ``eps2``, the error
        estimate of the variable forgetting, ``eps2_start`` and ``eps2_learned``, the same
        error of the start and of what was learned over ``evidence_window`` (the evidence of
        ``evidence_authority``), and ``p0``, the start its prior and the leakage pull towards
        (row i: ``theta_f,i`` then ``g_i``); with them ``learned_for`` and ``band_m``, how long
        it has learned and the band's moments (the bound guard's swing trigger,
        :func:`.laws.band`). With ``estimate_acceleration_limits``, once
        the bank of ramp models has judged, ``bank`` holds what it has estimated (its least
        squares, their errors, how long it judged, the limits it chose, and its grids), so that
        a controller started from the file chooses as this one did, without its 20 s again.
        """
        s = self.state
        cfg = self.config
        out = {'format': STATE_FORMAT, 'neurons': cfg.neurons,
               **{name: s[name].tolist() for name in LEARNED}}
        if s.has_R:
            out.update(R=s.R.tolist(), eps2=s.eps2.tolist(), eps2_start=s.eps2_start.tolist(),
                       eps2_learned=s.eps2_learned.tolist(), p0=s.p0.tolist(),
                       learned_for=float(s.learned_for), band_m=s.band_m.tolist())
        if cfg.estimate_acceleration_limits and s.bank_time > 0.0:
            out['bank'] = {'time': float(s.bank_time), 'R': s.bank_R.tolist(),
                           'r': s.bank_r.tolist(), 'th': s.bank_th.tolist(),
                           'e2': s.bank_e2.tolist(), 'over': s.bank_over.tolist(),
                           'accel_hat': s.accel_hat.tolist(),
                           'grids': [list(cfg.linear_acceleration_grid),
                                     list(cfg.angular_acceleration_grid)]}
        out['config'] = {k: list(v) if isinstance(v, tuple) else v
                         for k, v in asdict(self.config).items()}
        return out

    def load_state_dict(self, d: dict[str, Any], source: str = 'state') -> None:
        """
        Install a learned state from :meth:`state_dict`; checks shapes, bounds, finiteness.

        Without the optional ``R``, ``eps2``, ``eps2_start``, ``eps2_learned`` and ``p0`` (a
        file of an earlier version), what is loaded becomes the start that the least squares'
        prior pulls towards and the least squares starts from that prior, as a fresh one
        (without ``eps2_learned`` alone, a file of the last release, the evidence of what was
        learned starts from nothing, as at the start of learning; without ``learned_for`` and
        ``band_m``, the swing trigger's time and band start afresh). With them, learning
        resumes where it stopped: the controller continues exactly as the one that wrote the
        state would have after :meth:`restart`. ``R`` must be symmetric and positive definite
        (a Cholesky factor exists), the three mean squares >= 0; ``p0`` is projected onto
        the bounds of g^ and the weights. Raises :class:`StateFileError` naming the key and
        what is wrong; nothing is installed then.
        """
        if not isinstance(d, dict) or d.get('format') != STATE_FORMAT:
            raise StateFileError(f'{source}: not a learned-state file (format {STATE_FORMAT})')
        m = self.config.neurons
        shapes = {'theta_f': (2, m), 'c': (m, 2), 'zeta': (m,), 'theta_g': (2,),
                  'kp': (2,), 'ki': (2,)}
        arrays = {name: _state_array(d, name, shape, source, m)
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
        R, eps2, eps2_start, eps2_learned, p0 = (
            _state_array(d, name, shape, source, m) if name in d else None
            for name, shape in (('R', (2, m + 1, m + 1)), ('eps2', (2,)),
                                ('eps2_start', (2,)), ('eps2_learned', (2,)),
                                ('p0', (2, m + 1))))
        if R is not None:
            _check_information(R, source)
        for name, e2 in (('eps2', eps2), ('eps2_start', eps2_start),
                         ('eps2_learned', eps2_learned)):
            if e2 is not None and np.any(e2 < 0.0):
                raise StateFileError(f"{source}: '{name}' {e2.tolist()} must be >= 0 (a mean "
                                     'square error)')
        swing = self._swing(d, source) if R is not None else None
        learned = self._projected(Learned(**arrays), everything=True)
        start = learned if p0 is None else self._projected(
            learned._replace(theta_f=p0[:, :m], theta_g=p0[:, m]), everything=False)
        # the memory stays (a time base, the integrals, the regression's filter): what is
        # loaded replaces what was learned, its start and the least squares' information
        s = self._state.copy()
        for name in LEARNED:
            s[name] = getattr(learned, name)
        s['p0'] = np.concatenate([start.theta_f, start.theta_g[:, None]], axis=1)
        s['has_R'] = R is not None
        s['R'] = 0.0 if R is None else R
        if eps2 is not None:
            s['eps2'] = eps2
        if eps2_start is not None:
            s['eps2_start'] = eps2_start
        if eps2_learned is not None:
            s['eps2_learned'] = eps2_learned
        if swing is not None:
            s['learned_for'], s['band_m'] = swing
        bank = self._bank(d.get('bank'), source)
        if bank is not None:
            for name, value in bank.items():
                s[name] = value
        self._state = frozen(s)

    def _swing(self, d: dict[str, Any], source: str) -> tuple[float, np.ndarray] | None:
        """
        Return a state file's ``learned_for`` and ``band_m``, or None where it has none.

        A file of an earlier version has neither: the swing trigger then waits its
        :data:`.laws.SWING_AGE` again and the band's means start from zero. One without the
        other, a negative time, or a negative mean square raises StateFileError.
        """
        if 'learned_for' not in d and 'band_m' not in d:
            return None
        t = _state_array(d, 'learned_for', (), source, self.config.neurons)
        band_m = _state_array(d, 'band_m', (2, 3), source, self.config.neurons)
        if t < 0.0:
            raise StateFileError(f"{source}: 'learned_for' {float(t)} must be >= 0 (a time)")
        if np.any(band_m[:, 1:] < 0.0):
            raise StateFileError(f"{source}: 'band_m' {band_m.tolist()} holds a negative mean "
                                 'square (columns 2 and 3)')
        return float(t), band_m

    def _bank(self, b: Any, source: str) -> dict[str, Any] | None:
        """
        Return a state file's ``bank`` as state fields, or None where it does not apply.

        It applies with ``estimate_acceleration_limits`` and the same grids (another grid's
        candidates are other limits: the bank then starts afresh); a bank that is there but
        malformed (shapes, non-finite values, negative errors or time, an information matrix
        not positive definite, a limit not on its grid) raises StateFileError.
        """
        cfg = self.config
        if b is None or not cfg.estimate_acceleration_limits:
            return None
        if not isinstance(b, dict):
            raise StateFileError(f"{source}: 'bank' is not an object")
        grids = (tuple(cfg.linear_acceleration_grid), tuple(cfg.angular_acceleration_grid))
        try:
            theirs = tuple(tuple(float(v) for v in g) for g in b.get('grids', ()))
        except (TypeError, ValueError):
            raise StateFileError(f"{source}: 'bank' grids are not lists of numbers") from None
        if theirs != grids:
            return None
        k = BANK
        src = f'{source} bank'
        out = {'bank_' + name: _state_array(b, name, shape, src, cfg.neurons)
               for name, shape in (('R', (2, k, 3, 3)), ('r', (2, k, 3)), ('th', (2, k, 3)),
                                   ('e2', (2, k)))}
        # how long each limit was broken (absent from files of earlier versions: none yet)
        out['bank_over'] = (_state_array(b, 'over', (2, k), src, cfg.neurons) if 'over' in b
                            else np.zeros((2, k)))
        hat = _state_array(b, 'accel_hat', (2,), src, cfg.neurons)
        time = _state_array(b, 'time', (), src, cfg.neurons)
        if float(time) < 0.0 or np.any(out['bank_e2'] < 0.0) or np.any(out['bank_over'] < 0.0):
            raise StateFileError(f'{src}: its time, errors and broken times must be >= 0')
        _check_information(out['bank_R'].reshape(2 * k, 3, 3), src)
        for i in range(2):
            if hat[i] != 0.0 and hat[i] not in grids[i]:
                raise StateFileError(f'{src}: accel_hat {hat[i]!r} is not on its grid '
                                     f'{list(grids[i])}')
        out['bank_time'] = float(time)
        out['accel_hat'] = hat
        return out

    def _projected(self, learned: Learned, everything: bool) -> Learned:
        """Return ``learned`` projected onto the bounds (:func:`~.laws.project`)."""
        s = self._fresh(learned, learned).copy().view(np.recarray)
        laws.project(self._g, s[0], everything)
        return Learned(*(s[name][0].copy() for name in LEARNED))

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
        self._state = _replaced(self._state, engaging=True, engage_u=u)

    def _t_prev(self) -> float | None:
        t = float(self._state['t_prev'][0])
        return None if math.isnan(t) else t

    def _applied(self, t: float, applied: Any) -> Pair:
        """Return the command over the last interval: ``applied`` or the SMNAC's own, checked."""
        if applied is None:  # the last command (a pending engagement's)
            s = self._state[0]
            applied = s['engage_u'] if s['engaging'] else s['u_prev']
        return checked_pair(t, 'applied command', applied, self._bounds)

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
        t, xm, xr = checked_sample(t, self._t_prev(), x_ref if x is None else x, x_ref,
                                   self._bounds)
        if x is None:
            status, new = self._backend.reference_sample(self._gains, self._state, t, *xr)
        else:
            u = self._applied(t, applied)
            status, new, _ = self._backend.sample(self._gains, self._state, False,
                                                  self.adapt and self.config.learn_while_off,
                                                  t, *xm, *xr, *u)
        self._commit(status, new, t, xr)

    def update(self, t: float, x: tuple[float, float], x_ref: tuple[float, float],
               applied: tuple[float, float] | None = None) -> SmnacOutput:
        """
        One control step: measured ``x = (u, omega)`` and reference ``x_ref`` at time ``t``.

        ``applied`` is the command the robot received over the last interval (Sw1 passes
        what it sent, a blend included); without it the SMNAC's own previous command is
        assumed. Returns the saturated command and the internals.

        Transactional: the laws (:func:`~.laws.sample`) work on a copy of the state, committed
        only when the command, what was learned and every internal value are finite and
        within their bounds. Otherwise, and for a sample that is not finite, implausible
        (beyond ``PLAUSIBLE_FACTOR`` x the speed limits) or at a time that
        :func:`~smnac_ros.core.filters.check_time` rejects, it raises :class:`SampleError` and
        the controller is left exactly as it was.
        """
        t, x, xr = checked_sample(t, self._t_prev(), x, x_ref, self._bounds)
        u = self._applied(t, applied)
        status, new, out = self._backend.sample(self._gains, self._state, True, self.adapt, t,
                                                *x, *xr, *u)
        self._commit(status, new, t, xr)
        return out

    def _commit(self, status: int, new: Record, t: float, xr: Pair) -> None:
        """Commit ``new`` (read-only) when the laws took the sample, else raise SampleError."""
        if status != laws.OK:
            raise SampleError(self._rejection(status, new.view(np.recarray)[0], t, xr))
        self._state = frozen(new)

    def _rejection(self, status: int, s: np.record, t: float, xr: Pair) -> str:
        """Return the message of the SampleError that the laws' ``status`` stands for."""
        if status == laws.DERIVATIVE:
            t_prev = self._t_prev()
            return non_finite_derivative(xr, t, 0.0 if t_prev is None else t - t_prev)
        if status == laws.SINGULAR:
            return ('sample rejected: the least squares cannot take it (an information matrix '
                    'is not positive definite); the controller is left as it was')
        if status == laws.STEP:
            return ('sample rejected: the least-squares step would not be finite; the '
                    'controller is left as it was')
        if status == laws.COMMAND:
            problem = f'its command {s.u_prev.tolist()} is not finite'
        elif status == laws.BOUNDS:
            problem = self._out_of_bounds(s)
        else:
            problem = ('its integrals, dx_ref/dt, the prediction regression or the '
                       'information matrix of the least squares would not be finite')
        return f'sample at t={t} rejected: {problem}; the controller is left as it was'

    def _out_of_bounds(self, s: np.record) -> str:
        cfg = self.config
        checks = (('g^', s.theta_g, cfg.g_min, cfg.g_max),
                  ('the weights', s.theta_f, -cfg.weight_max, cfg.weight_max),
                  ('the spreads', s.zeta, cfg.zeta_min, cfg.zeta_max),
                  ('kP', s.kp, 0.0, cfg.kp_max), ('kI', s.ki, 0.0, cfg.ki_max))
        for name, a, lo, hi in checks:
            if not np.all((lo <= a) & (a <= hi)):
                return f'{name} {a.tolist()} would leave [{lo:g}, {hi:g}] or not be finite'
        return f'the centres {s.c.tolist()} would leave 1.5 x the speed limits or not be finite'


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
