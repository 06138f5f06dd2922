"""
The fast SMNAC core against the straightforward reference (issue 9: a fast core).

``reference_core.smnac`` (beside this file) is the SMNAC as it was before the fast core: numpy
on every vector, one expression per equation. Here the package's
:class:`~smnac_ros.core.smnac.Smnac` drives the Pioneer model in closed loop (kinematic
controller, Sw1, the figure eight) while a :class:`Twin` gives every call it gets (update,
observe, engage, restart) to the reference too, with the same arguments. The two must answer
alike at every sample, to 1e-9 (absolute, or relative above 1): the command, S, e, S_D, f^, g^
and the weights' norm, the same saturated and adapted flags, the same samples rejected; and at
the end the same learned state, the least squares' information matrices included.

The scenarios: the default prediction mode at 0.1 s and 0.01 s, the tracking and composite
modes, odometry noise with a payload change, Sw1 switched on and off, saturation, gaps and
rejected samples with a restart of the time base, centres on the axes without the model prior,
frozen adaptation, and a learned state handed from one implementation to the other.

Each comparison runs on both paths of the package's SMNAC (fixture ``core``): the compiled
kernel (``smnac_ros.core._jit``, numba) and the numpy path (``SMNAC_JIT=0``, also what runs
without numba); a controller handed from one path to the other every few samples, and the
safety net of dx_ref/dt, are checked on both.

The Pioneer model's RK4 with its stages inline is checked the same way against
``reference_core.model`` (the model with a call per stage): the same states to 1e-9.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
import pytest
from reference_core import model as reference_model
from reference_core import smnac as reference

from smnac_ros.core.errors import SampleError
from smnac_ros.core.filters import DerivativeState
from smnac_ros.core.kinematic import KinematicController
from smnac_ros.core.model import Disturbance, PIONEER_2DX, PioneerModel
from smnac_ros.core.smnac import controller as smnac_module
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.switch import Sw1
from smnac_ros.core.trajectory import figure8

#: what the two implementations may differ by: absolute, or relative above 1
TOLERANCE = 1e-9
#: the fields of SmnacOutput compared as numbers, and those that must be equal
NUMBERS = ('u1', 'u2', 'S', 'e', 'S_D', 'f_hat', 'g_hat', 'weight_norm')
FLAGS = ('saturated', 'adapted')


@pytest.fixture(params=['kernel', 'numpy'])
def core(request, monkeypatch):
    """Run the test on the compiled kernel, then on the numpy path (SMNAC_JIT=0)."""
    if request.param == 'numpy':
        monkeypatch.setenv('SMNAC_JIT', '0')
    else:
        monkeypatch.delenv('SMNAC_JIT', raising=False)
        if not smnac_module.jit_enabled():
            pytest.skip(f'no compiled kernel here: {smnac_module.JIT_PROBLEM}')
    return request.param


def on_kernel(ctrl: Smnac) -> bool:
    """Say whether ``ctrl`` takes its samples on the compiled kernel."""
    return ctrl._jit_cv is not None


def difference(a: Any, b: Any) -> float:
    """Return the largest difference of ``a`` and ``b``, relative where they exceed 1."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    if a.size == 0:
        return 0.0
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    fin = np.isfinite(a)
    d = np.abs(a[fin] - b[fin]) / np.maximum(1.0, np.maximum(np.abs(a[fin]), np.abs(b[fin])))
    return float(d.max()) if d.size else 0.0


class Twin:
    """The fast SMNAC and the reference, given the same calls; every answer compared."""

    def __init__(self, adapt: bool = True, nominal=PIONEER_2DX, **cfg: Any) -> None:
        self.fast = Smnac(SmnacConfig(**cfg), nominal, adapt=adapt)
        self.ref = reference.Smnac(reference.SmnacConfig(**cfg), nominal, adapt=adapt)
        self.worst = 0.0
        self.samples = self.rejected = self.saturated = 0

    def _both(self, name: str, *args: Any, **kwargs: Any) -> Any:
        answers = []
        for ctrl in (self.fast, self.ref):
            try:
                answers.append((True, getattr(ctrl, name)(*args, **kwargs)))
            except SampleError as exc:
                answers.append((False, str(exc)))
        (ok, out), (ok_ref, out_ref) = answers
        assert ok == ok_ref, f'{name}{args}: fast {out!r}, reference {out_ref!r}'
        if not ok:
            self.rejected += 1
            raise SampleError(out)
        if name == 'update':
            self.samples += 1
            self.saturated += out.saturated
            for f in FLAGS:
                assert getattr(out, f) == getattr(out_ref, f), f'{f} at {args}'
            d = max(difference(getattr(out, f), getattr(out_ref, f)) for f in NUMBERS)
            assert d <= TOLERANCE, f'update{args}: {out} against {out_ref}'
            self.worst = max(self.worst, d)
        return out

    def update(self, *args: Any, **kwargs: Any) -> Any:
        return self._both('update', *args, **kwargs)

    def observe(self, *args: Any, **kwargs: Any) -> None:
        self._both('observe', *args, **kwargs)

    def engage(self, *args: Any, **kwargs: Any) -> None:
        self._both('engage', *args, **kwargs)

    def restart(self) -> None:
        self._both('restart')

    def compare_state(self) -> float:
        """Assert that the learned states agree; return their largest difference."""
        a, b = self.fast.state_dict(), self.ref.state_dict()
        assert sorted(a) == sorted(b) and a['config'] == b['config']
        d = max(difference(a[k], b[k]) for k in a if k not in ('format', 'config'))
        assert d <= TOLERANCE, 'learned states differ'
        self.worst = max(self.worst, d)
        return d


#: bad samples given just before a good one: (what, how) on the good sample's fields
BAD = (('x', (float('nan'), 0.0)), ('x', (4.0, 0.0)), ('x_ref', (0.1, 9.0)),
       ('t', 'repeat'), ('t', 'back'), ('applied', (float('inf'), 0.0)),
       ('applied', (0.0, 20.0)))


@dataclass
class Case:
    """One closed-loop scenario: the SMNAC's settings, the robot, and what happens."""

    cfg: dict[str, Any] = field(default_factory=dict)
    period: float = 0.1
    duration: float = 60.0
    time_scale: float = 1.0
    adapt: bool = True
    disturbance: Disturbance = field(default_factory=Disturbance)
    load_change_time: float | None = None
    #: (time, on) of Sw1 (on from the start without any)
    switches: tuple[tuple[float, bool], ...] = ()
    #: intervals without a sample (the model runs on with the last command)
    gaps: tuple[tuple[float, float], ...] = ()
    #: a bad sample before every n-th good one (0: none)
    bad_every: int = 0
    #: the time base restarts (goes back by 100 s) at these times
    restarts: tuple[float, ...] = ()
    #: the controller changes path (kernel / numpy) every n-th sample (0: never)
    alternate: int = 0


#: speed limits of the SMNAC that the figure eight needs more than (it saturates)
SLOW = {'max_linear_speed': 0.12, 'max_angular_speed': 0.3}
NOISE = Disturbance(velocity_noise_std=(0.004, 0.01), process_std=(0.02, 0.05))
CASES = {
    'prediction 0.1 s': Case(duration=80.0),
    'prediction 0.01 s': Case(period=0.01, duration=25.0),
    'tracking': Case(cfg={'adaptation': 'tracking'}),
    'composite, leakage': Case(cfg={'adaptation': 'composite', 'leakage': 0.01}),
    'composite 0.01 s': Case(cfg={'adaptation': 'composite'}, period=0.01, duration=15.0),
    'noise, payload': Case(cfg={'velocity_noise': (0.004, 0.01)}, disturbance=NOISE,
                           load_change_time=30.0, duration=80.0),
    'Sw1 switching': Case(switches=((5.0, True), (20.0, False), (32.0, True), (45.0, False),
                                    (50.0, True)), duration=70.0),
    'saturation': Case(cfg=SLOW, duration=40.0),
    'saturation, composite': Case(cfg={**SLOW, 'adaptation': 'composite'}, duration=40.0),
    'gaps, rejected, restart': Case(gaps=((12.0, 12.7), (30.0, 31.0)), bad_every=5,
                                    restarts=(40.0,), duration=60.0),
    'tracking, rejected, Sw1': Case(cfg={'adaptation': 'tracking'}, bad_every=3,
                                    switches=((3.0, True), (25.0, False), (30.0, True)),
                                    gaps=((15.0, 15.8),), duration=45.0),
    'axes, no model prior': Case(cfg={'centres': 'axes', 'neurons': 5, 'model_prior': False,
                                      'adaptation': 'composite'}),
    'axes, prediction': Case(cfg={'centres': 'axes', 'neurons': 7, 'model_prior': False}),
    '16 neurons, noise': Case(cfg={'neurons': 16, 'velocity_noise': (0.004, 0.01)},
                              disturbance=NOISE, duration=40.0),
    'frozen': Case(adapt=False, duration=30.0, bad_every=4),
}


def _bad_sample(sw1: Sw1, twin: Twin, k: int, t: float, x: tuple, xr: tuple) -> None:
    """Give the controller one bad sample (both implementations must reject it)."""
    what, how = BAD[k % len(BAD)]
    ctrl_t = twin.fast._t_prev
    if what == 't':
        if ctrl_t is None:
            return
        bad_t = ctrl_t if how == 'repeat' else ctrl_t - 0.05
        args = (bad_t, x, xr)
    elif what == 'applied':
        args = (t, x, xr)
    else:
        args = (t, how, xr) if what == 'x' else (t, x, how)
    applied = how if what == 'applied' else sw1.last
    with pytest.raises(SampleError):
        if sw1.on:
            twin.update(*args, applied=applied)
        else:
            twin.observe(args[0], args[2], args[1], applied=applied)


def run_case(case: Case) -> Twin:
    """Run ``case`` in closed loop with the fast SMNAC; return the twin that checked it."""
    twin = Twin(adapt=case.adapt, **case.cfg)
    loaded = PIONEER_2DX.loaded(2.0) if case.load_change_time is not None else None
    model = PioneerModel(disturbance=case.disturbance, load_change_time=case.load_change_time,
                         loaded_theta=loaded, seed=3)
    model.reset()
    kin = KinematicController()
    traj = figure8(case.time_scale)
    sw1 = Sw1(twin, blend_time=1.0, on=not case.switches)
    switches = list(case.switches)
    restarts = list(case.restarts)
    offset = 0.0
    T = case.period
    kernel = twin.fast._jit_cv
    for k in range(int(round(case.duration / T)) + 1):
        t = k * T
        if case.alternate and k % case.alternate == 0:
            twin.fast._jit_cv = kernel if (k // case.alternate) % 2 else None
        while switches and t >= switches[0][0] - 1e-9:
            sw1.set(switches.pop(0)[1], t - offset)
        while restarts and t >= restarts[0] - 1e-9:
            restarts.pop(0)
            twin.restart()
            offset += 100.0
        if any(a <= t < b for a, b in case.gaps):
            model.step(sw1.last[0], sw1.last[1], T)
            continue
        m = model.measure()
        ref = traj.sample(t)
        u_ref, w_ref, _, _ = kin.compute(m.x, m.y, m.psi, ref.x, ref.y, ref.vx, ref.vy)
        x, xr = (m.u, m.omega), (u_ref, w_ref)
        if case.bad_every and k % case.bad_every == 0:
            _bad_sample(sw1, twin, k // case.bad_every, t - offset, x, xr)
        out = sw1.step(t - offset, x, xr)
        model.step(out.u1, out.u2, T)
        if k % 50 == 0:
            twin.compare_state()
    twin.compare_state()
    return twin


@pytest.mark.parametrize('name', list(CASES))
def test_fast_core_gives_the_reference_commands(name, core):
    case = CASES[name]
    twin = run_case(case)
    assert on_kernel(twin.fast) == (core == 'kernel')
    assert twin.samples > 0.5 * case.duration / case.period * (0.5 if case.switches else 1.0)
    if case.bad_every:
        assert twin.rejected > 0
    if name.startswith('saturation'):
        assert twin.saturated > 20
    print(f'\n{name} ({core}): {twin.samples} samples, {twin.rejected} rejected, '
          f'{twin.saturated} saturated; max difference from the reference {twin.worst:.2e}')


#: a controller handed between the two paths: every state either path leaves (views of the
#: kernel's buffer, the numpy path's stacked least squares) is one the other path takes
HANDED = {
    'prediction, noise, payload': Case(cfg={'velocity_noise': (0.004, 0.01)}, disturbance=NOISE,
                                       load_change_time=10.0, duration=30.0, alternate=7),
    'composite, leakage, Sw1, rejected': Case(
        cfg={'adaptation': 'composite', 'leakage': 0.01}, bad_every=4, alternate=5,
        switches=((2.0, True), (12.0, False), (15.0, True)), gaps=((8.0, 8.7),),
        restarts=(20.0,), duration=30.0),
}


@pytest.mark.parametrize('name', list(HANDED))
def test_a_controller_handed_between_the_paths_gives_the_reference_commands(name, monkeypatch):
    monkeypatch.delenv('SMNAC_JIT', raising=False)
    if not smnac_module.jit_enabled():
        pytest.skip(f'no compiled kernel here: {smnac_module.JIT_PROBLEM}')
    case = HANDED[name]
    twin = run_case(case)
    assert twin.samples > 0.4 * case.duration / case.period
    print(f'\n{name}: {twin.samples} samples; max difference from the reference '
          f'{twin.worst:.2e}')


def test_a_derivative_that_overflows_is_never_committed(core):
    # the dx_ref/dt filter's own safety net (bounded samples cannot overflow it): a last
    # sample of the filter made huge, the quotient overflows; both paths reject the sample,
    # with the filter's message, and change nothing
    ctrl = Smnac(SmnacConfig())
    assert on_kernel(ctrl) == (core == 'kernel')
    out = None
    for k in range(20):
        applied = None if out is None else (out.u1, out.u2)
        out = ctrl.update(0.01 * k, (0.1, 0.01 * k), (0.12, 0.05), applied=applied)
    s = ctrl._xref_dot.state
    ctrl._xref_dot.state = DerivativeState(s.value, np.array([-1.7e308, 0.0]), s.t_prev)
    before = (ctrl.state_dict(), ctrl._mem, ctrl.learned, ctrl._xref_dot.state)
    with pytest.raises(SampleError, match='non-finite derivative'):
        ctrl.update(0.2, (0.1, 0.2), (0.12, 0.05))
    assert (ctrl.state_dict(), ctrl._mem, ctrl.learned, ctrl._xref_dot.state) == before
    ctrl._xref_dot.state = s
    assert math.isfinite(ctrl.update(0.2, (0.1, 0.2), (0.12, 0.05)).u1)


def test_a_learned_state_goes_from_one_implementation_to_the_other(core):
    # each writes its state after 30 s (the least squares included); the other loads it and
    # both go on alike from there
    twin = run_case(Case(duration=30.0))
    for a, b in ((twin.fast, twin.ref), (twin.ref, twin.fast)):
        other = type(b)(b.config, b.nominal_theta)
        other.load_state_dict(a.state_dict())
        pair = Twin()
        pair.fast, pair.ref = (other, a) if isinstance(other, Smnac) else (a, other)
        pair.restart()
        out = None
        for k in range(100):
            x = (0.2 + 0.05 * math.sin(0.3 * k), 0.4 * math.sin(0.2 * k))
            applied = None if out is None else (out.u1, out.u2)
            out = pair.update(k * 0.1, x, (0.25, 0.3 * math.cos(0.1 * k)), applied=applied)
        pair.compare_state()


def test_direct_calls_agree(core):
    # observe without x (the reference only), engage with a pending rejected sample, restart
    twin = Twin(adaptation='composite')
    twin.observe(0.0, (0.1, 0.0))
    twin.observe(0.1, (0.12, 0.05), (0.1, 0.01), applied=(0.1, 0.0))
    twin.engage(0.15, (0.12, 0.05))
    with pytest.raises(SampleError):
        twin.update(0.2, (9.0, 0.0), (0.1, 0.0))
    with pytest.raises(SampleError):
        twin.engage(0.2, (float('nan'), 0.0))
    out = None
    for k in range(2, 40):
        applied = None if out is None else (out.u1, out.u2)
        out = twin.update(0.1 * k, (0.1 + 0.002 * k, 0.03), (0.15, 0.05), applied=applied)
    twin.restart()
    for k in range(10):
        twin.update(0.1 * k, (0.15, 0.05), (0.15, 0.06))
    assert twin.compare_state() <= TOLERANCE
    for x in ((0.3, -0.4), (-0.5, 1.2)):
        assert difference(twin.fast.f_hat(x), twin.ref.f_hat(x)) <= TOLERANCE
        assert difference(twin.fast.activations(np.array(x)),
                          twin.ref.activations(np.array(x))) <= TOLERANCE


#: the model's scenarios: (internal step, step durations, disturbance, payload change)
MODEL_CASES = {
    'nominal, 0.01 s': (0.005, (0.01,), Disturbance(), None),
    'nominal, 0.1 s': (0.005, (0.1,), Disturbance(), None),
    'uneven steps': (0.004, (0.013, 0.1, 0.0, 0.0371, 0.25), Disturbance(), None),
    'slip, offsets, noise': (0.005, (0.02, 0.1),
                             Disturbance(delta_r=(0.01, -0.02), delta_x=(0.05, -0.1),
                                         process_std=(0.02, 0.05),
                                         velocity_noise_std=(0.004, 0.01)), None),
    'payload change': (0.005, (0.01, 0.1, 0.037), NOISE, 7.3),
}


@pytest.mark.parametrize('name', list(MODEL_CASES))
def test_model_steps_as_the_reference_model(name):
    internal, durations, dist, change = MODEL_CASES[name]
    loaded = PIONEER_2DX.loaded(2.0) if change is not None else None
    models = [cls(internal_step=internal, disturbance=dist, load_change_time=change,
                  loaded_theta=loaded, seed=5)
              for cls in (PioneerModel, reference_model.PioneerModel)]
    for mdl in models:
        mdl.reset(0.3, -0.2, 0.4)
    worst = 0.0
    rng = np.random.default_rng(1)
    for k in range(1500):
        u = (float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-2.2, 2.2)))  # saturates too
        if k % 97 == 0:
            u = (float('nan'), 0.3)  # a non-finite command stops the robot
        dt = durations[k % len(durations)]
        states = []
        for mdl in models:
            mdl.step(*u, dt)
            m = mdl.measure()
            states.append((mdl.state.t, mdl.state.x, mdl.state.y, mdl.state.psi, mdl.state.u,
                           mdl.state.omega, m.u, m.omega, *mdl.h))
        worst = max(worst, difference(*states))
        assert worst <= TOLERANCE, f'step {k}: {states[0]} against {states[1]}'
    print(f'\n{name}: max difference from the reference model {worst:.2e}')
