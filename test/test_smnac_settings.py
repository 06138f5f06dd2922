"""
SmnacConfig's Settings, without ROS: the ranges checked, the YAML defaults, what a change resets.

Each SmnacConfig field carries its :class:`Setting` (description, range, read-only, what a
change resets) once; here: ``config/smnac_controller.yaml`` equals SmnacConfig's defaults and
lies in those ranges, a value outside a range is a ConfigError naming the field, the value
and the range (its edges are accepted), :func:`reconfigure` keeps or drops the least
squares' information as the Settings say, on a controller that has learned, and
docs/parameters.md's table is the Settings'.
"""

from dataclasses import replace
import math
from pathlib import Path

import numpy as np
import pytest

from smnac_ros.core.config import load_params, smnac_config
from smnac_ros.core.errors import ConfigError
from smnac_ros.core.model import PIONEER_2DX, Theta
from smnac_ros.core.smnac import Smnac, SmnacConfig
from smnac_ros.core.smnac.config import Resets, settings, settings_table
from smnac_ros.core.smnac.reconfigure import INFORMATION, reconfigure, what_resets

pytestmark = pytest.mark.no_ros

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = settings()
#: what the SMNAC learns (Smnac.state_dict)
LEARNED = ('theta_f', 'theta_g', 'c', 'zeta', 'kp', 'ki')
NUMERIC = [name for name, m in SETTINGS.items() if m.limits is not None]


def test_every_field_has_a_setting_and_the_parameter_names_of_the_contract():
    assert list(SETTINGS) == list(SmnacConfig.__dataclass_fields__)
    assert all(m.description for m in SETTINGS.values())
    # ../shared/design/interface.md: `lambda` for lambda_, the others by their field name
    assert {n: m.name for n, m in SETTINGS.items() if m.name != n} == {'lambda_': 'lambda'}
    # the shape of what is learned is read-only, and a change of it resets everything
    assert {n for n, m in SETTINGS.items() if m.read_only} == {'neurons', 'centres'}
    assert {n for n, m in SETTINGS.items() if m.resets is Resets.EVERYTHING} == {
        'neurons', 'centres'}
    # what makes a new regression (f_nom's switch, the basis' scale, the setpoint the base
    # executes): as smnac_controller decided before the core did, and the acceleration limits
    assert {n for n, m in SETTINGS.items() if m.resets is Resets.REGRESSION} == {
        'model_prior', 'max_linear_speed', 'max_angular_speed', 'max_linear_acceleration',
        'max_angular_acceleration', 'estimate_acceleration_limits', 'linear_acceleration_grid',
        'angular_acceleration_grid', 'limit_estimate_window'}
    # every number has a range; a scalar's is closed (ROS's ranges are)
    for name, m in SETTINGS.items():
        if m.kind in (int, float):
            assert m.limits is not None, name
            assert m.size > 1 or not m.low_open, name


def test_the_yaml_defaults_equal_smnacconfigs_and_lie_in_the_ranges():
    params = load_params('smnac_controller')
    defaults = SmnacConfig()
    for name, m in SETTINGS.items():
        assert m.name in params, f'{m.name} missing from config/smnac_controller.yaml'
        value = params[m.name]
        default = getattr(defaults, name)
        expected = list(default) if isinstance(default, tuple) else default
        assert value == expected, (m.name, value, expected)
        assert type(value) is type(expected) or isinstance(default, tuple), m.name
        assert m.check(m.name, value) == default  # in its range
    assert smnac_config(params) == defaults


def _outside(m):
    """Return values just outside the range of ``m`` (below, at an open lower edge, above)."""
    lo, hi = m.limits
    below = [lo] if m.low_open else [lo - max(abs(lo) * 1e-6, 1e-12)]
    if m.kind is int:
        below = [lo - 1]
    return below + [hi * (1 + 1e-6) if m.kind is float else hi + 1, math.nan, math.inf]


@pytest.mark.parametrize('name', NUMERIC)
def test_a_value_outside_its_range_is_a_config_error_naming_field_value_and_range(name):
    m = SETTINGS[name]
    default = getattr(SmnacConfig(), name)
    for bad in _outside(m):
        if m.kind is int and not isinstance(bad, int):
            continue
        # for a pair or gamma: one element out of range, the others at their default
        value = (default[:-1] + (bad,)) if isinstance(default, tuple) else bad
        with pytest.raises(ConfigError) as err:
            SmnacConfig(**{name: value})
        text = str(err.value)
        assert text.startswith(f'{m.name} must be'), text
        assert m.range_text() in text and repr(value) in text, text


@pytest.mark.parametrize('name', NUMERIC)
def test_the_edges_of_a_closed_range_are_allowed(name):
    m = SETTINGS[name]
    edges = [m.high] if m.low_open else [m.low, m.high]
    for edge in edges:
        value = tuple([edge] * m.size) if m.size > 1 else edge
        assert m.check(m.name, value) == value


def test_the_cross_field_checks_and_the_other_kinds_are_kept():
    cases = [({'prediction_memory': 5.0, 'prediction_memory_min': 6.0},
              'prediction_memory_min .* must not exceed'),
             ({'neurons': 7}, 'centres: grid needs a square number of neurons'),
             ({'g_min': 5.0, 'g_max': 1.0}, 'must be below g_max'),
             ({'zeta_min': 2.0, 'zeta_max': 1.0}, 'must be below zeta_max'),
             ({'spread': 20.0}, r'spread 20.0 must lie in \[zeta_min, zeta_max\]'),
             ({'kp0': (4.0, 1.0)}, 'kp0 / ki0 must not exceed kp_max / ki_max'),
             ({'adaptation': 'paper'}, 'adaptation must be one of composite, tracking'),
             ({'centres': 'ring'}, 'centres must be one of grid, axes'),
             ({'gamma': (1.0, 2.0)}, 'gamma needs five numbers'),
             ({'lambda_': 'x'}, 'lambda needs one number or two numbers'),
             ({'neurons': 9.0}, 'neurons must be an integer >= 1 and <= 100'),
             ({'model_prior': 'yes'}, 'model_prior must be true or false'),
             ({'prediction_memory': '60'}, 'prediction_memory must be a number')]
    for values, match in cases:
        with pytest.raises(ConfigError, match=match):
            SmnacConfig(**values)
    # one number stands for both channels of a pair; lists become tuples of floats
    assert SmnacConfig(eta=0.01).eta == (0.01, 0.01)
    assert SmnacConfig.from_dict({'lambda': [2, 3]}).lambda_ == (2.0, 3.0)


# -- what a reconfiguration resets ------------------------------------------------------------

def _learned(ctrl, samples=80):
    """Drive ``ctrl`` on a varied velocity reference until its least squares has started."""
    for k in range(samples):
        t = 0.1 * k
        x = (0.2 + 0.05 * np.sin(0.3 * k), 0.1 * np.cos(0.2 * k))
        ctrl.update(t, x, (0.22, 0.12))
    assert 'R' in ctrl.state_dict()
    return ctrl


@pytest.fixture
def old():
    # no oscillation guard: the drive's x ignores the commands, which swing from limit to
    # limit, and the guard would drop what was learned (what these tests look at); nor the
    # bound guard (g^ driven to g_min); no hold-off: the drive is short
    return _learned(Smnac(SmnacConfig(oscillation_guard=0.0, learn_holdoff=0.0,
                                      bound_guard=False), PIONEER_2DX))


def _other(name, value):
    """Return a valid value of the field ``name`` other than ``value``."""
    m = SETTINGS[name]
    if m.choices:
        return next(c for c in m.choices if c != value)
    if m.kind is bool:
        return not value
    if isinstance(value, tuple):
        return tuple(0.9 * v if v else 0.01 for v in value)
    return 0.9 * value if value else 0.01


def test_a_regression_field_drops_the_information_and_keeps_what_was_learned(old):
    before = old.state_dict()
    new = reconfigure(old, replace(old.config, max_linear_speed=0.7), PIONEER_2DX, True)
    after = new.state_dict()
    assert not set(INFORMATION) & set(after)
    for key in LEARNED:
        assert np.array_equal(after[key], before[key]), key
    assert old.state_dict() == before  # the old controller is left as it was
    # and it learns on: the least squares starts again from its prior
    assert 'R' in _learned(new, 40).state_dict()


def test_a_gain_that_is_not_the_regression_keeps_the_information(old):
    before = old.state_dict()
    new = reconfigure(old, replace(old.config, eta=(0.01, 0.05)), PIONEER_2DX, True)
    after = new.state_dict()
    assert new.config.eta == (0.01, 0.05)
    # (the bank of ramp models only with estimate_acceleration_limits: test_limit_estimate)
    assert set(INFORMATION) - set(before) == {'bank'} and set(after) == set(before)
    for key in LEARNED + INFORMATION[:-1]:
        assert np.array_equal(after[key], before[key]), key


def test_a_new_nominal_model_resets_the_regression(old):
    other = Theta(0.3, 0.3, -0.0005, 1.0, 0.003, 1.1)
    assert what_resets(old, old.config, other) is Resets.REGRESSION
    assert what_resets(old, old.config, PIONEER_2DX) is Resets.INTEGRATORS
    new = reconfigure(old, old.config, other, True)
    assert 'R' not in new.state_dict() and new.nominal_theta == other
    assert np.array_equal(new.state_dict()['theta_f'], old.state_dict()['theta_f'])


@pytest.mark.parametrize('name', [n for n, m in SETTINGS.items()
                                  if m.resets is not Resets.EVERYTHING])
def test_each_runtime_field_resets_what_its_setting_says(old, name):
    config = replace(old.config, **{name: _other(name, getattr(old.config, name))})
    expected = SETTINGS[name].resets
    assert what_resets(old, config, PIONEER_2DX) is expected
    after = reconfigure(old, config, PIONEER_2DX, True).state_dict()
    before = old.state_dict()
    assert ('R' in after) == (expected is Resets.INTEGRATORS), name
    if 'R' in after:
        assert np.array_equal(after['R'], before['R']) and after['eps2'] == before['eps2']
    # what was learned is kept (projected onto the new bounds)
    assert np.array_equal(after['c'], before['c'])
    assert np.array_equal(after['kp'], np.minimum(before['kp'], config.kp_max))


def test_a_change_of_shape_starts_from_the_nominal_model(old):
    config = replace(old.config, centres='axes', neurons=5)
    assert what_resets(old, config, PIONEER_2DX) is Resets.EVERYTHING
    new = reconfigure(old, config, PIONEER_2DX, False)
    fresh = Smnac(config, PIONEER_2DX).state_dict()
    assert new.state_dict() == fresh and new.adapt is False


def test_theta_g_is_clipped_into_new_bounds(old):
    g = old.state_dict()['theta_g']
    assert g[0] < 1.0 < 10.0 < g[1]  # what _learned makes: g^ spread over [g_min, g_max]
    new = reconfigure(old, replace(old.config, g_min=1.0, g_max=10.0), PIONEER_2DX, True)
    assert new.state_dict()['theta_g'] == [1.0, 10.0]
    assert 'R' in new.state_dict()


# -- docs ------------------------------------------------------------------------------------

def test_docs_parameters_md_holds_the_table_of_the_settings():
    text = (ROOT / 'docs' / 'parameters.md').read_text()
    start = '<!-- generated: smnac_ros.core.smnac.config.settings_table() -->\n'
    end = '<!-- end of the generated table -->'
    table = text[text.index(start) + len(start):text.index(end)]
    assert table == settings_table(), (
        'docs/parameters.md is out of date: replace its table with the output of PYTHONPATH=. '
        'python -c "from smnac_ros.core.smnac.config import settings_table; '
        'print(settings_table(), end=\'\')"')
    # and each row says what its Setting says (not only what settings_table printed)
    rows = {r.split(' | ')[0].strip('| `'): r for r in table.splitlines()[2:]}
    assert list(rows) == [m.name for m in SETTINGS.values()]
    for m in SETTINGS.values():
        if m.limits is not None:
            assert m.range_text() in rows[m.name], m.name
        assert ('read-only' in rows[m.name]) == m.read_only, m.name


def test_graph_md_names_every_setting_and_links_the_table():
    text = (ROOT / 'docs' / 'graph.md').read_text()
    assert '(parameters.md)' in text
    for m in SETTINGS.values():
        if m.name not in ('g_min', 'g_max', 'weight_max', 'zeta_min', 'zeta_max', 'kp_max',
                          'ki_max'):  # "bounds" there
            assert f'`{m.name}`' in text, m.name
