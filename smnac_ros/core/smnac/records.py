"""
The SMNAC's two records: its gains (:func:`gains_table`) and its state (:data:`STATE`).

Each record is one numpy structured array of one element, laid out from one table of
``(name, shape, kind, meaning)``: numpy computes every offset, so the plain Python laws and
the compiled ones (:mod:`~smnac_ros.core.smnac.laws`) read the same fields by name, and
nothing is positional. Shapes name ``m`` (the neurons), ``n = m + 1`` (the least squares'
size) and ``k`` (the bank of ramp models, :data:`BANK`).

The gains are what a :class:`~smnac_ros.core.smnac.config.SmnacConfig` and the nominal model
fix (:func:`make_gains`, once per controller): every numeric field of SmnacConfig under its
own name, and the few quantities derived from them (:data:`DERIVED`). The state is everything
a controller learns and remembers: the learned quantities, the start they are pulled
towards, the memory of the last sample (integrals, regression, information matrices, the
dx_ref/dt filter) and what the last sample computed. A committed state is read-only
(``flags.writeable`` is False): a sample writes a new record, and a caller cannot change what
the controller holds.

A time that is NaN means "no sample yet"; flags are numpy booleans.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from smnac_ros.core.model import Theta
from smnac_ros.core.smnac.config import ADAPTATION_LAWS, settings, SmnacConfig

__all__ = ['BANK', 'DERIVED', 'STATE', 'LEARNED', 'PREDICTION', 'TRACKING', 'COMPOSITE',
           'gains_table', 'gains_dtype', 'state_dtype', 'make_gains', 'new_state', 'frozen',
           'Record', 'SmnacOutput']

#: a record: a one-element structured array (``r['theta_f'][0]``, or as ``np.recarray``
#: ``r[0].theta_f``)
Record = np.ndarray

#: the size of the bank of ramp models: no limit, then the seven of each acceleration grid
BANK = 8

#: ``adaptation`` of the gains: SmnacConfig.adaptation as a number
PREDICTION, TRACKING, COMPOSITE = 0, 1, 2
_MODES = {'prediction': PREDICTION, 'tracking': TRACKING, 'composite': COMPOSITE}
assert set(_MODES) == set(ADAPTATION_LAWS)

#: what the laws use besides SmnacConfig's own fields: (name, shape, kind, meaning)
DERIVED: tuple[tuple[str, tuple[Any, ...], str, str], ...] = (
    ('limit', (2,), 'f8', 'the speed limits (max_linear_speed, max_angular_speed)'),
    ('scale', (2,), 'f8', '1 / limit: the network sees x scaled by it'),
    ('c_bound', (2,), 'f8', 'the bound of the centres: 1.5 x the speed limits'),
    ('theta_nom', (6,), 'f8', 'the nominal model theta1..theta6 (Eqs. 1-2)'),
    ('mode', (), 'i8', 'SmnacConfig.adaptation as PREDICTION, TRACKING or COMPOSITE'),
    ('guard_g', (), 'f8', 'the g^ at which the bound guard fires (SmnacConfig.bound_guard_at)'),
)
_KINDS = {float: 'f8', bool: '?', int: 'i8'}


def gains_table() -> tuple[tuple[str, tuple[Any, ...], str, str], ...]:
    """
    Return the gains' table: each numeric SmnacConfig field by its own name, then DERIVED.

    A field's shape and kind are its Setting's (``size``, ``kind``); the string fields
    (``adaptation``, ``centres``) are not there (``mode`` says the first; the second only lays
    out the start). So a new numeric field of SmnacConfig is a gain the laws can read as
    ``g.<its name>``, with nothing else to write.
    """
    own = tuple((name, () if s.size == 1 else (s.size,), _KINDS[s.kind], s.description)
                for name, s in settings().items() if s.kind in _KINDS)
    return own + DERIVED


class SmnacOutput(NamedTuple):
    """What one update gives: the command and the internals to plot (from the new state)."""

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


#: what the controller learns (what reset forgets and a state file holds)
LEARNED = ('theta_f', 'c', 'zeta', 'theta_g', 'kp', 'ki')

#: the state: (name, shape, kind, meaning)
STATE: tuple[tuple[str, tuple[Any, ...], str, str], ...] = (
    # the learned quantities (Eqs. 26-31)
    ('theta_f', (2, 'm'), 'f8', 'the network weights, f^ = f_nom + theta_f xi'),
    ('c', ('m', 2), 'f8', 'the centres of the neurons (u, omega)'),
    ('zeta', ('m',), 'f8', 'the spreads of the neurons'),
    ('theta_g', (2,), 'f8', 'g^, the input gain'),
    ('kp', (2,), 'f8', 'kP of the PI term, Eq. 31'),
    ('ki', (2,), 'f8', 'kI of the PI term'),
    # where leakage and the least squares' prior pull: row i is (theta_f,i, g_i)
    ('p0', (2, 'n'), 'f8', 'the start of learning'),
    # the memory of the last sample
    ('t_prev', (), 'f8', 'time of the last sample (NaN: none yet)'),
    ('u_prev', (2,), 'f8', 'the last command (the reference while Sw1 is off)'),
    ('gap_mean', (2,), 'f8', "what the learned model adds to the start's predicted "
     "acceleration, over CALM_MEAN s of calm samples (the bound guard's bumpless return)"),
    ('int_e', (2,), 'f8', 'int(e) of Eq. 13'),
    ('int_S', (2,), 'f8', 'int(S) of Eq. 31'),
    ('engaging', (), '?', 'Sw1 went on: the next sample restarts the integrals'),
    ('engage_u', (2,), 'f8', '... and takes this as the last command'),
    ('u_exec', (2,), 'f8', "the base's ramped setpoint (its acceleration limits), modelled"),
    ('ua_prev', (2,), 'f8', 'the command applied over the interval before (the servos see it '
     'for transport_delay into the next)'),
    ('has_x_prev', (), '?', 'x_prev, xi_prev and f_nom_prev hold a sample'),
    ('x_prev', (2,), 'f8', 'the last measured velocities'),
    ('xi_prev', ('m',), 'f8', 'their activations'),
    ('f_nom_prev', (2,), 'f8', 'their nominal f(x)'),
    # the prediction regression (both sides filtered) and its least squares
    ('reg_ready', (), '?', 'the regression filter has a first value'),
    ('reg_y', (2,), 'f8', 'filtered (x_k - x_k-1) / T - f_nom'),
    ('reg_xi', ('m',), 'f8', 'filtered mean activations'),
    ('reg_u', (2,), 'f8', 'filtered applied command'),
    ('eps2', (2,), 'f8', 'mean square prediction error (the variable forgetting)'),
    ('eps2_start', (2,), 'f8', 'the same error of the start p0, over evidence_window (with '
     'evidence_authority)'),
    ('eps2_learned', (2,), 'f8', 'the same error of what was learned, over evidence_window'),
    ('has_R', (), '?', 'the least squares has started'),
    ('R', (2, 'n', 'n'), 'f8', 'its information matrices'),
    # the hold-offs after an outage and after Sw1 goes on
    ('holdoff', (), 'f8', 'nothing is learned for this much longer (s): a gap, a restart'),
    ('pi_holdoff', (), 'f8', 'the PI gains wait this much longer after Sw1 went on again (s)'),
    ('engaged', (), 'f8', '1: Sw1 has been on before'),
    # the oscillation guard
    ('reversals', (2,), 'f8', "the command's full-scale reversals, fading over about 5 s"),
    ('last_limit', (2,), 'f8', 'the sign of its last time at a speed limit, fading (0: none)'),
    ('limit_ref', (2,), 'f8', 'the reference at that time'),
    ('hold', (2,), 'f8', 'a backed-off channel passes the reference this much longer (s)'),
    ('latched', (2,), 'f8', '1: the channel backed off, it learns no more until reset'),
    ('backoffs', (2,), 'f8', 'how often each channel backed off'),
    ('bound_hits', (), 'f8', 'how often the bound guard froze the channels (g^ down to '
     'bound_guard_at)'),
    ('bound_return', (), 'f8', 'the bound guard returns them to the start this much longer (s)'),
    ('return_left', (), 'f8', "the share of the bound guard's return still to go"),
    ('swing_hits', (), 'f8', 'how many of bound_hits the swing trigger fired (laws.guard_bound)'),
    ('band_f', (2, 4), 'f8', 'the band-pass of the command and of the measured velocity '
     '(laws.band): the command slow, its band, the velocity slow, its band'),
    ('band_m', (2, 3), 'f8', 'the means of band(u) band(x), band(u)^2 and band(x)^2'),
    ('g_recent', (2,), 'f8', 'g^ over laws.RECENT s'),
    ('learned_for', (), 'f8', 'how long the SMNAC has learned (s)'),
    # the bank of ramp models that estimates the acceleration limits (candidate 0: none)
    ('bank_ready', (), '?', "the bank's filters have a first value"),
    ('bank_set', (2, 'k'), 'f8', "each candidate ramp's setpoint, modelled"),
    ('bank_y', (2,), 'f8', 'filtered measured acceleration (x_k - x_k-1) / T'),
    ('bank_x', (2,), 'f8', 'filtered mean velocity over the interval'),
    ('bank_m', (2, 'k'), 'f8', 'filtered mean setpoint of each candidate'),
    ('bank_R', (2, 'k', 3, 3), 'f8', 'the information matrices of their least squares'),
    ('bank_r', (2, 'k', 3), 'f8', '... and the right-hand sides'),
    ('bank_th', (2, 'k', 3), 'f8', '... and the fits (bias, velocity, setpoint)'),
    ('bank_e2', (2, 'k'), 'f8', 'their mean square prediction errors'),
    ('bank_over', (2, 'k'), 'f8', 'the share of time the measured acceleration was beyond each '
     "candidate's limit (a limit the base has broken is not its limit)"),
    ('bank_time', (), 'f8', 'how long the bank has judged (s)'),
    ('accel_hat', (2,), 'f8', 'the estimated acceleration limits (0: none, or not yet)'),
    ('slew', (2,), 'f8', "the command's rate limit from the estimate (0: none; released "
     'gradually)'),
    # the dx_ref/dt filter
    ('dx_ref', (2,), 'f8', 'filtered dx_ref/dt'),
    ('x_ref_prev', (2,), 'f8', 'the last reference'),
    # what the last sample computed
    ('limited', (), '?', "the base's acceleration limit held the setpoint back (not learned)"),
    ('S', (2,), 'f8', 'the sliding surface, Eq. 13'),
    ('e', (2,), 'f8', 'the velocity error, Eq. 12'),
    ('S_D', (2,), 'f8', 'S outside the boundary layer, Eq. 44'),
    ('f_hat', (2,), 'f8', 'f^(x)'),
    ('weight_norm', (), 'f8', 'the Frobenius norm of theta_f'),
    ('saturated', (), '?', 'the command saturated'),
    ('adapted', (), '?', 'the sample taught something'),
)


def _dtype(table: tuple[tuple[str, tuple[Any, ...], str, str], ...], m: int) -> np.dtype:
    size = {'m': m, 'n': m + 1, 'k': BANK}
    return np.dtype([(name, kind, tuple(size.get(d, d) for d in shape))
                     for name, shape, kind, _ in table])


def gains_dtype() -> np.dtype:
    """Return the dtype of the gains record."""
    return _dtype(gains_table(), 0)


def state_dtype(m: int) -> np.dtype:
    """Return the dtype of the state record of a network of ``m`` neurons."""
    return _dtype(STATE, m)


def frozen(record: np.ndarray) -> np.ndarray:
    """Return ``record`` made read-only (the same memory, as a plain structured array)."""
    if type(record) is not np.ndarray:
        record = record.view(np.ndarray)
    record.flags.writeable = False
    return record


def make_gains(cfg: SmnacConfig, nominal: Theta) -> Record:
    """Return the gains record of a controller of ``cfg`` believing the model ``nominal``."""
    g = np.zeros(1, gains_dtype())
    limit = (float(cfg.max_linear_speed), float(cfg.max_angular_speed))
    derived = {'limit': limit, 'scale': (1.0 / limit[0], 1.0 / limit[1]),
               'c_bound': (1.5 * limit[0], 1.5 * limit[1]), 'theta_nom': nominal.as_tuple(),
               'mode': _MODES[cfg.adaptation], 'guard_g': cfg.bound_guard_at}
    for name in g.dtype.names:
        g[name] = derived[name] if name in derived else getattr(cfg, name)
    return frozen(g)


def new_state(m: int, learned: dict[str, np.ndarray], p0: np.ndarray) -> Record:
    """
    Return a fresh state (no sample yet, the least squares not started): ``learned``'s values.

    ``learned``: an array for each name of :data:`LEARNED`; ``p0``: the start of learning,
    shape (2, m + 1). Everything else is zero, ``t_prev`` NaN and the flags false.
    """
    s = np.zeros(1, state_dtype(m))
    for name in LEARNED:
        s[name] = learned[name]
    s['p0'] = p0
    s['t_prev'] = np.nan
    return frozen(s)
