"""
Transactional updates (issue 8): no sample can poison a controller.

Hypothesis drives the offline closed loop (a 2DX on the figure eight) with random
sequences that mix good samples with NaN, +-Inf, huge (1e308, 1e30), tiny (1e-300,
denormals), repeated and backwards-in-time ones, in the time, the measured and referenced
velocities and the applied command, for the SMNAC under each adaptation law, Sw1 holding a
SMNAC (switched on and off), each baseline, and the derivative filter alone. It asserts:

- nothing but SampleError is raised, and a good sample is never rejected;
- every command is finite and within the speed limits;
- a rejected sample leaves the controller bit-identical: every attribute, recursively, and the
  learned state of ``state_dict``;
- a rejected sample is invisible: the accepted samples alone, fed to a fresh controller, give
  bit-identical commands and the same final state; when every bad sample was rejected, the
  run is bit-identical to the same run without them;
- tracking comes back on the good samples that follow: after 8 s of them the error is within
  1 cm of that clean run's (a tiny velocity is plausible, so it may be taken).

Gaps (0.6 s without a sample: the controllers restart) and, for Sw1, switching are mixed in.

Then the safety net behind the input checks: a value that overflows inside the update (the
least-squares solve, the activations, the derivative filter) is never committed.
"""

import json
import math
import struct

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from smnac_ros.core.baselines import AdaptiveDynamics, InverseDynamics, KinematicOnly
from smnac_ros.core.errors import SampleError
from smnac_ros.core.filters import DEFAULT_BOUND, FilteredDerivative, MIN_SAMPLE_INTERVAL
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.model import PIONEER_2DX, PioneerModel, point_h
from smnac_ros.core.smnac import laws
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.switch import Sw1
from smnac_ros.core.trajectory import figure8

pytestmark = pytest.mark.no_ros

#: the robot of the loop: the nominal 2DX, on which every adaptation law settles within the
#: tail (on a loaded one the S-driven laws leave transients of several cm for 20 s and more,
#: clean or not, which would hide what a bad sample did)
ROBOT = PIONEER_2DX
T = 0.1
#: good control instants after the random ones: tracking must come back within them
TAIL = 80
LIMITS = (0.75, 1.75)
NAN, INF = float('nan'), float('inf')
#: what a corrupted field becomes
BAD_VALUES = (NAN, INF, -INF, 1e308, -1e308, 1e30, -1e30, 1e-300, -1e-300, 5e-324, 1e-310,
              -2.5e-320)
#: a corrupted time: absolute values, or offsets from the last accepted time
BAD_TIMES = (NAN, INF, -INF, 1e308, -1e308, 1e30, 1e11, 1e-300, 5e-324, 0.0, -1.0)
TIME_OFFSETS = (0.0, 1e-300, 5e-324, 1e-12, 0.5 * MIN_SAMPLE_INTERVAL, -1e-9, -T, -3 * T,
                -100.0)
#: the fields of a sample: time, measured x, reference x_ref, applied command
FIELDS = ('t', 'x0', 'x1', 'xr0', 'xr1', 'a0', 'a1')

EXAMPLES = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


# -- bit-identical state ---------------------------------------------------------------------

def snapshot(obj):
    """Return a deep, hashable image of ``obj``: arrays and floats by their bytes."""
    if isinstance(obj, (np.ndarray, np.void)):  # a state record too: all its fields' bytes
        return ('array', obj.dtype.str, obj.shape, obj.tobytes())
    if callable(obj):  # the backend's functions: which they are
        return ('callable', getattr(obj, '__qualname__', type(obj).__name__))
    if isinstance(obj, (float, np.floating)):
        return ('float', struct.pack('<d', float(obj)))
    if obj is None or isinstance(obj, (bool, int, str, np.bool_, np.integer)):
        return (type(obj).__name__, obj)
    if isinstance(obj, (tuple, list)):
        return (type(obj).__name__, tuple(snapshot(v) for v in obj))
    if isinstance(obj, dict):
        return ('dict', tuple((k, snapshot(obj[k])) for k in sorted(obj)))
    if hasattr(obj, '__dict__'):
        return (type(obj).__name__, snapshot(vars(obj)))
    raise TypeError(f'cannot snapshot {type(obj)}')


def learned_json(ctrl):
    """Return the SMNAC's learned state as JSON (the SMNAC inside Sw1), or None."""
    inner = getattr(ctrl, 'controller', ctrl)
    return json.dumps(inner.state_dict()) if isinstance(inner, Smnac) else None


def bits(cmd):
    return tuple(struct.pack('<d', float(v)) for v in cmd)


# -- the controllers under test --------------------------------------------------------------

def _smnac(**cfg):
    return lambda: Smnac(SmnacConfig(**cfg), PIONEER_2DX)


def _sw1():
    return Sw1(Smnac(SmnacConfig(), PIONEER_2DX), blend_time=1.0, on=True)


TARGETS = {
    'smnac': _smnac(),
    'smnac-tracking': _smnac(adaptation='tracking'),
    'smnac-composite': _smnac(adaptation='composite'),
    'sw1-smnac': _sw1,
    'kinematic-only': KinematicOnly,
    'inverse-dynamics': lambda: InverseDynamics(PIONEER_2DX, derivative_time_constant=0.05),
    'adaptive-dynamics': lambda: AdaptiveDynamics(PIONEER_2DX, derivative_time_constant=0.05),
}


def call(ctrl, sample):
    """Give one sample to ``ctrl``; return its command."""
    t, x0, x1, xr0, xr1, a0, a1 = sample
    if isinstance(ctrl, Sw1):
        out = ctrl.step(t, (x0, x1), (xr0, xr1))
    else:
        out = ctrl.update(t, (x0, x1), (xr0, xr1), applied=(a0, a1))
    return (out.u1, out.u2)


# -- the random sequences --------------------------------------------------------------------

#: a corruption of one sample: a field made bad, a bad time, or a time offset from the last
#: accepted one (repeated, too close, backwards)
CORRUPTION = st.one_of(
    st.tuples(st.just('value'), st.sampled_from(FIELDS[1:]), st.sampled_from(BAD_VALUES)),
    st.tuples(st.just('time'), st.sampled_from(BAD_TIMES)),
    st.tuples(st.just('offset'), st.sampled_from(TIME_OFFSETS)),
)
#: one control instant: bad samples before the good one (mostly), none, a gap of 0.6 s without
#: samples (longer than max_sample_gap: the controllers restart; the robot, its commands timed
#: out, stops), or Sw1 switched
INSTANT = st.tuples(st.integers(0, 9), st.lists(CORRUPTION, min_size=1, max_size=4)).map(
    lambda d: d[1] if d[0] < 6 else [] if d[0] < 8 else 'gap' if d[0] == 8 else 'toggle')
INSTANTS = st.lists(INSTANT, min_size=5, max_size=25)
GAP = 6


def corrupt(sample, corruption, t_last):
    """Return ``sample`` with ``corruption`` applied."""
    bad = list(sample)
    kind = corruption[0]
    if kind == 'value':
        bad[FIELDS.index(corruption[1])] = corruption[2]
    elif kind == 'time':
        bad[0] = corruption[1]
    else:
        bad[0] = (t_last if t_last is not None else sample[0]) + corruption[1]
    return tuple(bad)


def run(name, instants, check=True):
    """
    Run the closed loop of ``TARGETS[name]`` over ``instants`` then ``TAIL`` good ones.

    At each instant the bad samples go first, then the good one, unless a bad one was
    taken (a tiny velocity is plausible): that one is the instant's sample. Return the
    commands of the accepted samples, the accepted calls (to replay), the error of point h
    after each instant, the controller and whether a bad sample was taken.
    """
    ctrl = TARGETS[name]()
    model = PioneerModel(theta=ROBOT, internal_step=0.025)   # RK4 at 25 ms: enough here
    model.reset()
    kin = KinematicController()
    traj = figure8()
    last, t_last = (0.0, 0.0), None
    log, cmds, errors = [], [], []
    took_bad = False
    tail = [[]] * TAIL
    if isinstance(ctrl, Sw1):
        tail[0] = 'on'   # the tail tracks with the SMNAC in the loop
    k = 0
    for instant in list(instants) + tail:
        t = k * T
        if instant == 'gap':   # no sample for a while: the robot stops (cmd_vel timed out)
            last = (0.0, 0.0)
            model.step(0.0, 0.0, GAP * T)
            k += GAP
            continue
        if isinstance(ctrl, Sw1) and (instant == 'toggle' or (instant == 'on' and not ctrl.on)):
            ctrl.set(not ctrl.on, t)
            log.append(('set', ctrl.on, t))
        m = model.measure()
        ref = traj.sample(t)
        u_ref, w_ref, _, _ = kin.compute(m.x, m.y, m.psi, ref.x, ref.y, ref.vx, ref.vy)
        good = (t, m.u, m.omega, u_ref, w_ref, last[0], last[1])
        samples = [corrupt(good, c, t_last) for c in instant if isinstance(instant, list)]
        for sample in samples + [good]:
            is_bad = sample is not good
            before = (snapshot(ctrl), learned_json(ctrl)) if is_bad and check else None
            try:
                cmd = call(ctrl, sample)
            except SampleError:
                assert is_bad, f'a good sample was rejected at t={t}: {sample}'
                if check:
                    assert (snapshot(ctrl), learned_json(ctrl)) == before, (
                        f'the rejected sample {sample} changed the state')
                continue
            assert all(math.isfinite(v) for v in cmd), (sample, cmd)
            assert abs(cmd[0]) <= LIMITS[0] and abs(cmd[1]) <= LIMITS[1], (sample, cmd)
            log.append(('call', sample))
            cmds.append(cmd)
            last, t_last = cmd, sample[0]
            took_bad = took_bad or is_bad
            break
        model.step(last[0], last[1], T)
        k += 1
        s = model.state
        h = point_h(s.x, s.y, s.psi, model.a)
        ref = traj.sample(k * T)
        errors.append(math.hypot(ref.x - h[0], ref.y - h[1]))
    return cmds, log, errors, ctrl, took_bad


def replay(name, log):
    """Feed only the accepted samples (and the switching) to a fresh controller."""
    ctrl = TARGETS[name]()
    cmds = []
    for entry in log:
        if entry[0] == 'set':
            ctrl.set(entry[1], entry[2])
        else:
            cmds.append(call(ctrl, entry[1]))
    return cmds, ctrl


def final(errors):
    return max(errors[-10:])


@pytest.mark.parametrize('name', sorted(TARGETS))
@EXAMPLES
@given(instants=INSTANTS)
def test_no_sample_poisons_the_controller(name, instants):
    cmds, log, errors, ctrl, took_bad = run(name, instants)
    # the same run without the bad samples
    clean = [i if not isinstance(i, list) else [] for i in instants]
    clean_cmds, _, clean_errors, clean_ctrl, _ = run(name, clean, check=False)
    # a rejected sample is invisible: the accepted ones alone give the same commands and
    # leave the same state (when every bad sample was rejected, they are the clean run's)
    again, fresh = (clean_cmds, clean_ctrl) if not took_bad else replay(name, log)
    assert [bits(c) for c in again] == [bits(c) for c in cmds]
    assert snapshot(fresh) == snapshot(ctrl)
    # and tracking comes back as in the clean run (a tiny velocity, plausible, may be taken)
    assert final(errors) <= final(clean_errors) + 0.01, (final(errors), final(clean_errors))
    inner = getattr(ctrl, 'controller', ctrl)
    if isinstance(inner, Smnac):
        L, cfg = inner.learned, inner.config
        assert np.all((L.theta_g >= cfg.g_min) & (L.theta_g <= cfg.g_max))
        assert np.all(np.abs(L.theta_f) <= cfg.weight_max)


# -- the derivative filter and the kinematic controller ---------------------------------------

GOOD = st.just(('good',))
FILTER_STEP = st.one_of(
    GOOD, GOOD,
    st.tuples(st.just('value'), st.sampled_from((0, 1)), st.sampled_from(BAD_VALUES)),
    st.tuples(st.just('time'), st.sampled_from(BAD_TIMES)),
    st.tuples(st.just('offset'), st.sampled_from(TIME_OFFSETS)),
    st.tuples(st.just('shape'), st.sampled_from(([0.1], [0.1, 0.2, 0.3], 'ab', None))),
)


@pytest.mark.parametrize('bound', [DEFAULT_BOUND, 5.0])
@EXAMPLES
@given(steps=st.lists(FILTER_STEP, min_size=1, max_size=40))
def test_the_derivative_filter_takes_a_sample_or_nothing(bound, steps):
    slope = np.array([0.3, -0.5])
    f = FilteredDerivative(0.05, 0.5, bound=bound)
    t_last, log = None, []
    for k, step in enumerate(list(steps) + [('good',)] * 40):
        t = k * T
        x = list(slope * t)
        kind = step[0]
        if kind == 'value':
            x[step[1]] = step[2]
        elif kind == 'time':
            t = step[1]
        elif kind == 'offset':
            t = (t_last if t_last is not None else t) + step[1]
        elif kind == 'shape':
            x = step[1]
        before = snapshot(f)
        try:
            dt = f.update(t, x)
        except SampleError:
            assert kind != 'good'
            assert snapshot(f) == before
        else:
            assert math.isfinite(dt) and dt >= 0.0
            assert np.all(np.isfinite(f.value))
            log.append((t, x))
            t_last = t
    fresh = FilteredDerivative(0.05, 0.5, bound=bound)
    for t, x in log:
        fresh.update(t, x)
    assert snapshot(fresh) == snapshot(f)
    # the good samples that follow give the ramp's slope again
    assert f.value == pytest.approx(slope, abs=1e-9)


@EXAMPLES
@given(st.lists(st.one_of(st.floats(-10.0, 10.0), st.sampled_from(BAD_VALUES)),
                min_size=7, max_size=7))
def test_the_kinematic_controller_answers_finite_or_rejects(args):
    kin = KinematicController()
    try:
        out = kin.compute(*args)
    except SampleError:
        assert not all(math.isfinite(v) for v in args) or max(map(abs, args)) > 1e300
    else:
        assert all(math.isfinite(v) for v in out)


def test_the_kinematic_controller_rejects_what_overflows():
    kin = KinematicController()
    with pytest.raises(SampleError, match='non-finite input'):
        kin.compute(0.0, NAN, 0.0, 1.0, 1.0, 0.0, 0.0)
    with pytest.raises(SampleError, match='non-finite result'):
        kin.compute(-1.7e308, 0.0, 0.0, 1.7e308, 0.0, 0.0, 0.0)


# -- the safety net: what overflows inside is never committed ---------------------------------

def _trained(backend='auto', **cfg):
    """Return a SMNAC that has run 3 s of the loop, and the next sample of that loop."""
    ctrl = Smnac(SmnacConfig(**cfg), PIONEER_2DX, backend=backend)
    log = run('smnac', [], check=False)[1]
    for entry in log[:30]:
        call(ctrl, entry[1])
    return ctrl, log[30][1]


def _nan_solve(R, rhs, out):
    out[...] = NAN
    return True


def _inf_solve(R, rhs, out):
    out[...] = INF
    return True


def _nan_activations(x0, x1, c, zeta, scale, out):
    out[...] = NAN


def _nan_gradients(x0, x1, c, zeta, scale, xi, dxi_dc, dxi_dzeta):
    dxi_dc[...] = NAN
    dxi_dzeta[...] = NAN


@pytest.mark.parametrize('adaptation, adapt, law, fault', [
    ('prediction', True, 'cholesky_solve', _nan_solve),   # the least squares
    ('composite', True, 'cholesky_solve', _inf_solve),    # (clipped, inf would hide)
    ('prediction', True, 'activations', _nan_activations),
    ('tracking', True, 'activations', _nan_activations),  # the command
    ('prediction', False, 'activations', _nan_activations),
    ('composite', True, 'gradients', _nan_gradients),     # centres, spreads
])
def test_a_value_that_overflows_inside_is_never_committed(monkeypatch, adaptation, adapt, law,
                                                          fault):
    # the fault is put in one law (smnac_ros.core.smnac.laws) and the controller runs on the
    # Python backend, which calls the laws by name; the compiled backend compiles the same
    # functions and the same check (laws.check), so what holds here holds there
    ctrl, sample = _trained(adaptation=adaptation, backend='python')
    ctrl.adapt = adapt
    before = (snapshot(ctrl), learned_json(ctrl))
    with monkeypatch.context() as patch:
        patch.setattr(laws, law, fault)
        with pytest.raises(SampleError, match='rejected'):
            call(ctrl, sample)
    assert (snapshot(ctrl), learned_json(ctrl)) == before
    # the same sample, computed right, is taken
    cmd = call(ctrl, sample)
    assert all(math.isfinite(v) for v in cmd)


def test_an_overflowing_derivative_is_never_committed(monkeypatch):
    f = FilteredDerivative(0.05, 0.5, bound=5.0)
    f.update(0.0, [0.1, 0.2])
    f.update(0.1, [0.2, 0.2])
    before = snapshot(f)
    monkeypatch.setattr(FilteredDerivative, '_filtered',
                        lambda self, s, x, dt: np.full_like(s.value, INF))
    with pytest.raises(SampleError, match='non-finite derivative'):
        f.update(0.2, [0.3, 0.2])
    assert snapshot(f) == before


@pytest.mark.filterwarnings('ignore:overflow encountered')
def test_baselines_never_commit_a_non_finite_theta():
    ctrl = AdaptiveDynamics(PIONEER_2DX, gamma_inv=1e308)
    ctrl.update(0.0, (0.1, 0.0), (0.2, 0.1))
    before = snapshot(ctrl)
    with pytest.raises(SampleError, match='theta'):
        ctrl.update(0.1, (0.1, 0.0), (0.5, 1.0))
    assert snapshot(ctrl) == before


# -- restart: a new time base, the learning kept ---------------------------------------------

def test_restart_keeps_the_learning_and_the_least_squares():
    ctrl, _ = _trained()
    learned, R = json.dumps(ctrl.state_dict()), ctrl.state.R.copy()
    t_end = float(ctrl.state.t_prev)
    with pytest.raises(SampleError, match='not after the previous'):
        ctrl.update(0.0, (0.1, 0.0), (0.1, 0.0))
    ctrl.restart()
    assert json.dumps(ctrl.state_dict()) == learned and np.array_equal(ctrl.state.R, R)
    assert math.isnan(ctrl.state.t_prev) and not ctrl.state.reg_ready
    assert not np.any(ctrl.state.int_e) and not np.any(ctrl.state.int_S)
    assert not np.any(ctrl.state.dx_ref) and not ctrl.state.has_x_prev
    # the time went back (a bag replayed again): the controller goes on from the new time,
    # the first sample like a first one (not learned from), nothing learned for the hold-off
    # (learn_holdoff, 1 s) while the regression fills, then learning resumes from R
    out = ctrl.update(0.0, (0.1, 0.0), (0.12, 0.0))
    assert not out.adapted and t_end > 0.0
    assert json.dumps(ctrl.state_dict()) == learned
    for k in range(1, 16):
        out = ctrl.update(k * T, (0.1, 0.01 * k), (0.12, 0.0), applied=(out.u1, out.u2))
        if k * T < ctrl.config.learn_holdoff - 1e-9:
            assert not out.adapted and np.array_equal(ctrl.state.R, R), k
    assert out.adapted and json.dumps(ctrl.state_dict()) != learned
    # R went on from what it held: a controller loaded from the state (which carries R, eps2
    # and p0) goes on identically; one loaded from a file without them (the least squares
    # back at its prior) differs
    for state, same in ((json.loads(learned), True),
                        ({k: v for k, v in json.loads(learned).items()
                          if k not in ('R', 'eps2', 'p0')}, False)):
        other = Smnac(ctrl.config, PIONEER_2DX)
        other.load_state_dict(state)
        out2 = other.update(0.0, (0.1, 0.0), (0.12, 0.0))
        for k in range(1, 16):
            out2 = other.update(k * T, (0.1, 0.01 * k), (0.12, 0.0), applied=(out2.u1, out2.u2))
        assert np.array_equal(other.state.R, ctrl.state.R) == same
        assert (json.dumps(other.state_dict()) == json.dumps(ctrl.state_dict())) == same


def test_an_engagement_waits_for_an_accepted_sample():
    # Sw1 on, then a rejected sample: nothing changes, and the next good sample engages
    sw1 = Sw1(Smnac(), blend_time=1.0)
    for k in range(5):
        sw1.step(k * T, (0.1, 0.0), (0.15, 0.02))
    sw1.set(True, 5 * T)
    before = snapshot(sw1)
    with pytest.raises(SampleError):
        sw1.step(5 * T, (4.0, 0.0), (0.15, 0.02))   # implausible: the SMNAC rejects it
    assert snapshot(sw1) == before
    out = sw1.step(5 * T, (0.1, 0.0), (0.15, 0.02))
    assert out.on and out.blending and out.inner is not None
    assert not sw1.controller.state.engaging
