"""
The SMNAC's laws against the recorded answers of the reference implementation, on both backends.

``fixtures/smnac_reference.npz`` holds every call that fifteen closed-loop scenarios gave the
SMNAC (update, observe, engage, restart, with their arguments: good samples, bad ones that must
be rejected, gaps, restarts, Sw1 switching) and what the straightforward numpy implementation
of the controller (one expression per equation; the package's oracle until issue 18, at the
commit the fixture names) answered: the command, S, e, S_D, f^, g^ and the weights' norm, the
flags, which samples it rejected, and its learned state (the least squares' information
included) every 50 samples. The scenarios: the default prediction mode at 0.1 s and 0.01 s,
the tracking and composite modes, odometry noise with a payload change, Sw1 switched on and
off, saturation, gaps and rejected samples with a restart of the time base, centres on the axes
without the model prior, 16 neurons, frozen adaptation.

Here each scenario's calls are replayed on the package's SMNAC with each backend: the answers
must be the reference's to 1e-9 (absolute, or relative above 1), the same samples rejected,
and the compiled and the Python backend must agree with each other to 1e-12. The Pioneer
model's RK4 is checked the same way against the reference model's recorded states.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smnac_ros.core.errors import SampleError
from smnac_ros.core.model import Disturbance, PIONEER_2DX, PioneerModel
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.smnac.backend import select

pytestmark = pytest.mark.no_ros

FIXTURE = Path(__file__).parent / 'fixtures' / 'smnac_reference.npz'
#: the package's SMNAC against the reference: absolute, or relative above 1
TOLERANCE = 1e-9
#: the compiled backend against the Python one
BACKENDS_AGREE = 1e-12

SLOW = {'max_linear_speed': 0.12, 'max_angular_speed': 0.3}
#: the scenarios' controllers: (settings, adapt), as the fixture was recorded
CASES: dict[str, tuple[dict[str, Any], bool]] = {
    'prediction 0.1 s': ({}, True),
    'prediction 0.01 s': ({}, True),
    'tracking': ({'adaptation': 'tracking'}, True),
    'composite, leakage': ({'adaptation': 'composite', 'leakage': 0.01}, True),
    'composite 0.01 s': ({'adaptation': 'composite'}, True),
    'noise, payload': ({'velocity_noise': (0.004, 0.01)}, True),
    'Sw1 switching': ({}, True),
    'saturation': (SLOW, True),
    'saturation, composite': ({**SLOW, 'adaptation': 'composite'}, True),
    'gaps, rejected, restart': ({}, True),
    'tracking, rejected, Sw1': ({'adaptation': 'tracking'}, True),
    'axes, no model prior': ({'centres': 'axes', 'neurons': 5, 'model_prior': False,
                              'adaptation': 'composite'}, True),
    'axes, prediction': ({'centres': 'axes', 'neurons': 7, 'model_prior': False}, True),
    '16 neurons, noise': ({'neurons': 16, 'velocity_noise': (0.004, 0.01)}, True),
    'frozen': ({}, False),
}
#: the columns of a recorded call
KIND, T, X, X_REF, APPLIED, HAS_X, HAS_APPLIED, OK = 0, 1, slice(2, 4), slice(4, 6), \
    slice(6, 8), 8, 9, 10
ANSWER = slice(11, 26)
UPDATE, OBSERVE, ENGAGE, RESTART = range(4)


@pytest.fixture(scope='module')
def fixture() -> dict[str, Any]:
    with np.load(FIXTURE) as data:
        out = {key: data[key] for key in data.files}
    out['meta'] = json.loads(str(out['meta']))
    return out


def difference(a: Any, b: Any) -> float:
    """Return the largest difference of ``a`` and ``b``, relative where they exceed 1."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    fin = np.isfinite(a)
    d = np.abs(a[fin] - b[fin]) / np.maximum(1.0, np.maximum(np.abs(a[fin]), np.abs(b[fin])))
    return float(d.max()) if d.size else 0.0


def answer(out: Any) -> list[float]:
    """Return an update's answer as the fixture's columns."""
    return [out.u1, out.u2, *out.S, *out.e, *out.S_D, *out.f_hat, *out.g_hat,
            out.weight_norm, float(out.saturated), float(out.adapted)]


def replay(ctrl: Smnac, calls: np.ndarray, checkpoints: list[int], states: np.ndarray,
           keys: list[str]) -> tuple[list[list[float]], float]:
    """Give ``ctrl`` the recorded calls; return its answers and the largest difference."""
    answers, worst = [], 0.0
    marks = dict(zip(checkpoints, states))
    for k, row in enumerate(calls):
        kind, t = int(row[KIND]), float(row[T])
        x, xr, applied = tuple(row[X]), tuple(row[X_REF]), tuple(row[APPLIED])
        applied = applied if row[HAS_APPLIED] else None
        ok, got = True, [math.nan] * 15
        try:
            if kind == UPDATE:
                got = answer(ctrl.update(t, x, xr, applied=applied))
            elif kind == OBSERVE:
                ctrl.observe(t, xr, x if row[HAS_X] else None, applied=applied)
            elif kind == ENGAGE:
                ctrl.engage(t, applied)
            else:
                ctrl.restart()
        except SampleError:
            ok = False
        assert ok == bool(row[OK]), f'call {k} ({kind}, t={t}): taken {ok}, reference {row[OK]}'
        if kind == UPDATE and ok:
            d = difference(got, row[ANSWER])
            assert d <= TOLERANCE, f'call {k} at t={t}: {got} against {row[ANSWER].tolist()}'
            worst = max(worst, d)
        answers.append(got)
        if k + 1 in marks:
            sd, s = ctrl.state_dict(), ctrl.state
            mine = np.concatenate([np.ravel(sd[key]) if key in sd
                                   else np.full(np.size(s[key]), np.nan) for key in keys])
            d = difference(mine, marks[k + 1])
            assert d <= TOLERANCE, f'learned state after call {k}'
            worst = max(worst, d)
    return answers, worst


@pytest.mark.parametrize('name', list(CASES))
def test_both_backends_give_the_reference_answers(name, fixture):
    cfg, adapt = CASES[name]
    calls = fixture[f'{name}/calls']
    meta = fixture['meta']['cases'][name]
    runs = {}
    for backend in ('compiled', 'python'):
        if backend == 'compiled':
            select('auto')  # numba's import before the run
        # the reference predates the learning hold-off, the oscillation and bound guards,
        # the evidence rule and the estimate of the acceleration limits: all off
        ctrl = Smnac(SmnacConfig(**{'learn_holdoff': 0.0, 'oscillation_guard': 0.0,
                                    'bound_guard': False, 'evidence_authority': False,
                                    'estimate_acceleration_limits': False, **cfg}),
                     PIONEER_2DX, adapt=adapt, backend=backend)
        runs[backend] = replay(ctrl, calls, meta['checkpoints'], fixture[f'{name}/states'],
                               meta['state_keys'])
    (compiled, worst_c), (python, worst_p) = runs['compiled'], runs['python']
    between = difference(compiled, python)
    assert between <= BACKENDS_AGREE
    updates = int(np.sum((calls[:, KIND] == UPDATE) & (calls[:, OK] == 1)))
    assert updates > 100
    print(f'\n{name}: {len(calls)} calls, {updates} updates taken, '
          f'{int(np.sum(calls[:, OK] == 0))} rejected; from the reference: compiled '
          f'{worst_c:.1e}, python {worst_p:.1e}; compiled from python {between:.1e}')


#: the model's scenarios: (internal step, step durations, disturbance, payload change)
NOISE = Disturbance(velocity_noise_std=(0.004, 0.01), process_std=(0.02, 0.05))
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
def test_model_steps_as_the_reference_model(name, fixture):
    # the reference model made a call per RK4 stage; its state every 10th step is recorded
    internal, durations, dist, change = MODEL_CASES[name]
    loaded = PIONEER_2DX.loaded(2.0) if change is not None else None
    mdl = PioneerModel(internal_step=internal, disturbance=dist, load_change_time=change,
                       loaded_theta=loaded, seed=5)
    mdl.reset(0.3, -0.2, 0.4)
    expected = fixture[f'model/{name}']
    rng = np.random.default_rng(1)
    worst = 0.0
    for k in range(1500):
        u = (float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-2.2, 2.2)))  # saturates too
        if k % 97 == 0:
            u = (float('nan'), 0.3)  # a non-finite command stops the robot
        mdl.step(*u, durations[k % len(durations)])
        m = mdl.measure()  # every step: the measurement noise draws from the model's generator
        if k % 10 == 9:
            state = (mdl.state.t, mdl.state.x, mdl.state.y, mdl.state.psi, mdl.state.u,
                     mdl.state.omega, m.u, m.omega, *mdl.h)
            worst = max(worst, difference(state, expected[k // 10]))
            assert worst <= TOLERANCE, f'step {k}: {state} against {expected[k // 10]}'
    print(f'\n{name}: max difference from the reference model {worst:.2e}')
