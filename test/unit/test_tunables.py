"""The one registry of tunables (core/tunables.py) agrees with the config, the packed
vectors, the simulator and the command line: a slot and a config key that drifted apart
(as PARAM_SPECS and config_key once did) fail here."""
import numpy as np
import pytest

from diffbot_interception.core import tunables
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.core.spec import SPEC_BY_NAME, STRATEGIES
from diffbot_interception.core.spec import TRACKING_LAWS as CONTROLLERS  # the followers: issue 24
from diffbot_interception.tools import tuning

COMBOS = [(s, c) for s in STRATEGIES for c in CONTROLLERS]


def _inside(spec, index):
    """A value well inside the spec's range, unlike the paper's defaults."""
    lo, hi = spec.lo, min(spec.hi, 50.0)
    return lo + 0.37 * (hi - lo) + 0.01 * (index or 0)


@pytest.mark.parametrize('strategy, controller', COMBOS)
def test_every_key_is_a_parameter_of_the_table(strategy, controller):
    for name in tunables.used_names(strategy, controller):
        t = tunables.tunable(name)
        spec = SPEC_BY_NAME[t.config_key(strategy, controller)]
        assert (spec.kind == 'float_array') == (t.index is not None), name


@pytest.mark.parametrize('strategy, controller', COMBOS)
def test_column_override_equals_the_value_at_its_config_key(paper_yaml, strategy, controller):
    """simulate(cfg, [name], [[v]]) runs exactly as the config with v at the name's key."""
    cfg = load_config(paper_yaml, {'strategy.name': strategy, 'controller.name': controller,
                                   'scenario.duration': 0.05})
    for name in tunables.used_names(strategy, controller):
        t = tunables.tunable(name)
        value = _inside(t.spec(strategy, controller), t.index)
        by_column = simulate(cfg, (name,), [[value]])
        by_config = simulate(tuning.apply_values(cfg, [name], [value]))
        assert by_column.value(name) == by_config.value(name) == value
        np.testing.assert_array_equal(by_column.state, by_config.state, err_msg=name)
        assert not np.array_equal(by_column.state, simulate(cfg).state), f'{name} changed nothing'


@pytest.mark.parametrize('strategy, controller', COMBOS)
def test_tune_accepts_every_registered_name_that_acts(strategy, controller):
    for t in tunables.TUNABLES:
        item = f'{t.name}=0.5:0.9'
        if t.acts_on(strategy, controller):
            assert tuning.parse_bounds([item], strategy, controller).names == (t.name,)
        else:
            with pytest.raises(tuning.UsageError, match='no effect|only acts'):
                tuning.parse_bounds([item], strategy, controller)


def test_default_bounds_lie_in_the_spec_ranges_and_keep_the_pso_order():
    assert list(tunables.default_bounds('hptc')) == ['gamma1', 'gamma2', 't_p', 'g1', 'g2']
    assert list(tunables.default_bounds('fosmc')) == ['g1', 'g2']
    for controller in CONTROLLERS:
        for name, (lo, hi) in tunables.default_bounds(controller).items():
            spec = tunables.tunable(name).spec('reference', controller)
            assert spec.lo <= lo < hi <= spec.hi, name


def test_out_of_range_column_names_the_key_of_the_combination(paper_yaml):
    cfg = load_config(paper_yaml, {'controller.name': 'hptc'})
    with pytest.raises(ValueError, match=r"'phi'.*as hptc.phi"):
        simulate(cfg, ('phi',), [[0.0]])
    with pytest.raises(ValueError, match="unknown tunable parameter 'nope'"):
        simulate(cfg, ('nope',), [[1.0]])


def test_robot_bounds_hold_the_followers_speeds_to_the_robot_and_the_pace():
    """By hand: a robot of 0.5 m/s top speed on a path it must drive at 0.2 m/s on average:
    RPP's desired_linear_vel 0.1-5 becomes 0.2-0.5; a bound already inside stays; the
    lookahead (not a speed) is left alone; a pace above the top speed is refused."""
    b = tunables.robot_bounds(tunables.default_bounds('rpp'), 0.5, 0.2)
    assert b['desired_linear_vel'] == (0.2, 0.5)
    assert b['lookahead_dist'] == tunables.default_bounds('rpp')['lookahead_dist']
    assert tunables.robot_bounds({'vx_max': (0.3, 0.4)}, 0.5, 0.2) == {'vx_max': (0.3, 0.4)}
    assert tunables.robot_bounds({'v_linear_max': (0.1, 5.0)}, 0.15, 0.15) == {'v_linear_max': (0.15, 0.15)}
    with pytest.raises(ValueError, match='limits.v_max'):
        tunables.robot_bounds({'vx_max': (0.1, 5.0)}, 0.5, 0.6)
