"""
The stability bounds behind SmnacConfig's ranges (docs/equations.md, "Stability bounds").

The ranges are sized for the slowest control period, ``SLOWEST_PERIOD`` = 0.1 s: lambda T
<= 1, gamma T^2 <= 1, leakage T <= 1, kP T <= 1, kI T^2 <= 0.2, memories of 5 periods or more,
and per channel the loop gain ``T (lambda + (kp_max + eta / Phi)(1 + lambda T)) <= 1`` and
``ki_max <= 4 (kp0 + eta / Phi)^2``. Here: the linear closed loop of Eq. 28 (one channel, inside
the boundary layer) is stable over the box those bounds accept, at every period up to 0.1 s,
for a robot whose g is 0.45-1.8 times g^, and unstable just outside them (the bounds are not
vacuous); hand-written edges and refusals with their reasons; the offline loop (``smnac sim``'s
path) refuses lambda 1e308 with the node's reason; the accepted edge does not chatter in the
closed loop with the robot, a forced lambda beyond it does; and every configuration of the
repository (YAML, the ablations) lies inside.
"""

from dataclasses import replace
import importlib.util
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.loop import Scenario, simulate
from smnac_ros.core.smnac import SmnacConfig
from smnac_ros.core.smnac.config import (
    DAMPING,
    loop_gain,
    LOOP_GAIN_MAX,
    settings,
    SLOWEST_PERIOD,
)

pytestmark = pytest.mark.no_ros

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = settings()
#: the robot's g over the controller's g^ that the bounds are shown to tolerate
GAIN_RATIOS = (0.45, 1.0, 1.8)
PERIODS = (SLOWEST_PERIOD, 0.05, 0.02, 0.01, 0.001)
#: the reason of a lambda of 1e308 (the issue's), offline and at the node
LAMBDA_REASON = ('lambda must be > 0 and <= 10 (each of its two numbers), got [1e+308, 4.0]: '
                 'lambda T must stay <= 1 at the slowest control period, 0.1 s '
                 "(docs/equations.md, 'Stability bounds')")


def closed_loop(lam, K, kI, T, ratio=1.0):
    """
    Return the matrix of one channel's closed loop over one period, on ``(e, int e, int S)``.

    Eq. 28 inside the boundary layer with f^ = f at the sample and a constant reference, as
    laws.control_law computes it: ``int(e)`` and ``int(S)`` take the sample's ``e`` and ``S``
    times ``T``, ``S = e + lambda int(e)``, and the command ``g^^-1 (-f - lambda e - K S - kI
    int(S))``, ``K = kP + eta / Phi``, held over the period moves ``e`` by ``ratio T`` times
    ``-(lambda e + K S + kI int(S))`` (``ratio``: the robot's g over g^, times its hold's
    ``(1 - exp(-a T)) / (a T)`` <= 1).
    """
    phi = ratio * T
    row_e = np.array([1.0 - phi * (lam + K), -phi * K * lam, -phi * kI])
    row_i = np.array([0.0, 1.0, 0.0]) + T * row_e
    row_s = row_e + lam * row_i
    row_j = np.array([0.0, 0.0, 1.0]) + T * row_s
    return np.array([row_e, row_i, row_j])


def radius(*args):
    """Return the spectral radius of :func:`closed_loop` (below 1: stable)."""
    return float(max(abs(np.linalg.eigvals(closed_loop(*args)))))


def _config(lam, k_min, k_max, ki, r=1.0):
    """Return the SmnacConfig of a corner: eta / Phi = ``r``, kP from k_min to k_max."""
    phi = 0.1
    return SmnacConfig(lambda_=lam, boundary_layer=phi, eta=r * phi, kp0=k_min - r,
                       kp_max=k_max - r, ki0=0.0, ki_max=ki)


def _largest_k(lam):
    """Return the largest K = kp_max + eta / Phi that the loop gain bound accepts at ``lam``."""
    T = SLOWEST_PERIOD
    return (LOOP_GAIN_MAX / T - lam) / (1.0 + lam * T)


@pytest.mark.parametrize('k_min', [1.0, 1.5, 2.0, 3.0])
def test_the_linear_loop_is_stable_over_everything_the_bounds_accept(k_min):
    worst = 0.0
    for lam in np.linspace(0.02, 10.0, 9):
        k_max = _largest_k(lam)
        if k_max < k_min:
            continue
        ki_max = min(DAMPING * k_min ** 2, SETTINGS['ki_max'].high)
        # the corner is what SmnacConfig accepts (1 % inside the edges, for the rounding)
        _config(lam, k_min, 0.99 * k_max + 0.01 * k_min, 0.99 * ki_max)
        for K in np.linspace(k_min, k_max, 7):
            for ki in np.linspace(ki_max / 7, ki_max, 7):
                for T in PERIODS:
                    for ratio in GAIN_RATIOS:
                        worst = max(worst, radius(lam, K, ki, T, ratio))
    assert worst < 1.0, worst


def test_eta_over_phi_alone_is_a_damping_gain_too():
    # kp0 = 0: K_min is eta / Phi (0.5 here), ki_max up to 4 * 0.25 = 1
    cfg = SmnacConfig(kp0=0.0, eta=(0.05, 0.05), boundary_layer=(0.1, 0.1), ki0=0.0,
                      ki_max=1.0)
    assert cfg.ki_max == DAMPING * 0.5 ** 2
    worst = max(radius(lam, K, ki, T, ratio) for lam in (0.5, 4.0) for K in (0.5, 3.5)
                for ki in (0.5, 1.0) for T in PERIODS for ratio in GAIN_RATIOS)
    assert worst < 1.0, worst


def test_just_outside_the_bounds_the_loop_is_unstable():
    # break-checks: each bound is needed. A loop gain of 2.5 diverges with the exact model
    # (lambda 12, K 6: refused, the loop gain is 2.52)
    T = SLOWEST_PERIOD
    assert loop_gain(12.0, 5.0, 0.1, 0.1) == pytest.approx(2.52)
    assert radius(12.0, 6.0, 0.5, T) > 1.0
    # the lambda: far beyond
    assert radius(1e3, 2.0, 0.5, T) > 10.0
    # a PI pair damped less than ki <= 4 K^2 asks: K 0.2, kI 1 (> 0.16) at g = g^ / 2
    assert radius(1.5, 0.2, 1.0, T, 0.5) > 1.0
    with pytest.raises(ConfigError, match='ki_max'):
        _config(1.5, 0.2 + 1e-9, 2.0, 1.0, r=0.2)
    # and the margin is finite: at the loop gain's edge a robot 2.3 times g^ diverges
    k_edge = _largest_k(4.0)
    assert radius(4.0, k_edge, 0.5, T, 2.3) > 1.0 > radius(4.0, k_edge, 0.5, T, 1.8)


# -- hand-written edges and refusals ---------------------------------------------------------

def test_lambda_1e308_is_refused_with_the_reason():
    with pytest.raises(ConfigError) as err:
        SmnacConfig.from_dict({'lambda': [1e308, 4.0]})
    assert str(err.value) == LAMBDA_REASON


def test_lambda_edges():
    # lambda T = 1 at 0.1 s is accepted where nothing else adds to the loop gain ...
    cfg = SmnacConfig(lambda_=10.0, kp_max=0.0, kp0=0.0, eta=0.0, ki_max=0.0, ki0=0.0)
    assert cfg.lambda_ == (10.0, 10.0)
    assert loop_gain(10.0, 0.0, 0.0, 0.1) == pytest.approx(1.0)
    with pytest.raises(ConfigError, match=r'lambda must be > 0 and <= 10 .*lambda T must '
                       r'stay <= 1 at the slowest control period, 0.1 s'):
        SmnacConfig(lambda_=(10.01, 4.0), kp_max=0.0, kp0=0.0, eta=0.0, ki_max=0.0, ki0=0.0)
    # ... and with the default kp_max, eta and Phi, lambda 4.28 is (4.3 is not: 1.002)
    assert SmnacConfig(lambda_=(4.28, 4.0)).lambda_[0] == 4.28
    with pytest.raises(ConfigError) as err:
        SmnacConfig(lambda_=(4.0, 4.3))
    assert str(err.value) == (
        'the loop gain T (lambda + (kp_max + eta / boundary_layer)(1 + lambda T)) on omega at '
        'the slowest control period T = 0.1 s is 1.002 with lambda 4.3, kp_max 3, eta 0.1, '
        'boundary_layer 0.1; it must not exceed 1: lower lambda, kp_max or eta, or widen '
        "boundary_layer (docs/equations.md, 'Stability bounds')")
    assert loop_gain(4.3, 3.0, 0.1, 0.1) == pytest.approx(1.002)


def test_the_boundary_layer_must_exceed_what_eta_moves_s_in_a_period():
    # eta / Phi is a gain inside the layer: a thin layer under the default eta is refused
    # (u: eta 0.02 over Phi 0.01), a wider one accepted
    with pytest.raises(ConfigError, match='loop gain .* on u .* is 1.1 .*widen boundary_layer'):
        SmnacConfig(boundary_layer=(0.01, 0.1))
    assert SmnacConfig(boundary_layer=(0.0175, 0.1)).boundary_layer[0] == 0.0175
    # whatever the loop gain accepts keeps eta T (1 + lambda T) below Phi
    for cfg in (SmnacConfig(), SmnacConfig(boundary_layer=(0.0175, 0.1))):
        for i in range(2):
            lam, T = cfg.lambda_[i], SLOWEST_PERIOD
            assert cfg.eta[i] * T * (1.0 + lam * T) < cfg.boundary_layer[i]


def test_the_pi_damping_edge():
    assert SmnacConfig(ki_max=16.0).ki_max == 16.0   # 4 (kp0 1 + eta / Phi 1)^2
    with pytest.raises(ConfigError) as err:
        SmnacConfig(ki_max=16.5)
    assert str(err.value) == (
        'ki_max (16.5) must not exceed 4 (kp0 + eta / boundary_layer)^2 = 16 on u (kp0 1, eta '
        '0.02, boundary_layer 0.02), or the PI term of Eq. 31 is too little damped: lower '
        "ki_max, or raise kp0 or eta (docs/equations.md, 'Stability bounds')")


@pytest.mark.parametrize('name, edge, beyond, why', [
    ('gamma', (100.0,) * 5, (10.0, 5.0, 5.0, 0.5, 100.5), 'gamma T^2 must stay <= 1'),
    ('leakage', 10.0, 10.5, 'leakage T must stay <= 1'),
    ('prediction_memory_min', 0.5, 0.49, 'at least 5 samples of the slowest control period'),
    ('kp_max', 9.9, 10.5, 'kP T must stay <= 1'),
])
def test_a_rate_at_its_edge_is_accepted_and_beyond_refused(name, edge, beyond, why):
    # (kp_max near 10 with lambda and eta small enough for the loop gain: 0.992)
    base = {'lambda_': 0.01, 'eta': 0.0} if name == 'kp_max' else {}
    assert getattr(SmnacConfig(**base, **{name: edge}), name) == edge
    with pytest.raises(ConfigError) as err:
        SmnacConfig(**base, **{name: beyond})
    text = str(err.value)
    assert text.startswith(f'{name} must be') and why in text, text
    assert "(docs/equations.md, 'Stability bounds')" in text


def test_the_documented_bounds_are_the_ranges():
    T = SLOWEST_PERIOD
    assert SETTINGS['lambda_'].high * T == pytest.approx(1.0)
    assert max(SETTINGS['gamma'].limits) * T ** 2 == pytest.approx(1.0)
    assert SETTINGS['leakage'].high * T == pytest.approx(1.0)
    assert SETTINGS['kp_max'].high * T == pytest.approx(1.0)
    assert SETTINGS['ki_max'].high * T ** 2 == pytest.approx(0.2)
    assert SETTINGS['prediction_memory'].low == SETTINGS['prediction_memory_min'].low == 5 * T
    text = (ROOT / 'docs' / 'equations.md').read_text()
    assert '## 7. Stability bounds' in text
    for words in ('lambda T <= 1', 'ki_max <= 4 (kp0 + eta / Phi)^2', 'gamma T^2 <= 1',
                  'leakage T <= 1', 'test_smnac_ranges.py'):
        assert words in text, words


# -- offline, the same reason ----------------------------------------------------------------

def test_an_offline_config_with_lambda_1e308_is_refused_with_the_same_reason(tmp_path):
    params = load_params('smnac_controller')
    params['lambda'] = [1e308, 4.0]
    with pytest.raises(ConfigError) as err:
        smnac_config(params)
    assert LAMBDA_REASON in str(err.value)
    # smnac sim --params-file: one line, exit 2
    path = tmp_path / 'p.yaml'
    text = (ROOT / 'config' / 'smnac_controller.yaml').read_text()
    path.write_text(text.replace('lambda: [4.0, 4.0]', 'lambda: [1.0e+308, 4.0]'))
    proc = subprocess.run([sys.executable, '-m', 'smnac_ros.cli', 'sim', '--params-file',
                           str(path), '--duration', '1'], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert LAMBDA_REASON in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr


# -- the closed loop with the robot ----------------------------------------------------------

def _chatter(res):
    """Return (share of steps where u's increment changes sign, largest |du|), 2nd half."""
    u = res.cmd[len(res.cmd) // 2:, 0]
    d = np.diff(u)
    return float(np.mean(d[1:] * d[:-1] < 0.0)), float(np.max(np.abs(d)))


def test_the_accepted_edge_does_not_chatter_and_a_forced_lambda_beyond_does():
    # kP at its bound from the start (loop gain 0.96), lambda at its edge (0.999)
    for cfg in (SmnacConfig(kp0=(3.0, 3.0)), SmnacConfig(lambda_=(4.28, 4.28))):
        res = simulate(Scenario(duration=40.0, control_period=SLOWEST_PERIOD, smnac=cfg))
        flips, step = _chatter(res)
        assert res.finite and flips < 0.1 and step < 0.05, (flips, step)
        assert res.metrics['steady_rms_error_m'] < 0.001
    # break-check of the measure: lambda 25 (loop gain 3.2 at kP = kp0), forced past the check
    forced = SmnacConfig()
    object.__setattr__(forced, 'lambda_', (25.0, 4.0))
    flips, step = _chatter(simulate(Scenario(duration=40.0, control_period=SLOWEST_PERIOD,
                                             smnac=forced)))
    assert flips > 0.5 and step > 1.0, (flips, step)   # u reverses between its limits


# -- what the repository runs lies inside ----------------------------------------------------

def _ablations():
    spec = importlib.util.spec_from_file_location('ablations', ROOT / 'bench' / 'ablations.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.ABLATIONS


def test_the_yaml_and_the_ablations_lie_inside_the_ranges():
    base = smnac_config(load_params('smnac_controller'))
    for label, change in _ablations():
        replace(base, **change)   # SmnacConfig checks every field and bound (ConfigError)
    assert math.isclose(loop_gain(4.0, 3.0, 0.02, 0.02), 0.96)
