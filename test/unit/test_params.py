"""The parameter loader: every bad input raises ConfigError naming the key; round trips."""
import dataclasses
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffbot_interception.core.params import Config, ConfigError, config_from_flat, dump_config, load_config
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS, defaults


def write(tmp_path, body, name='p.yaml'):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


def params_file(tmp_path, inner):
    """A ``/**: ros__parameters:`` file whose parameter block is ``inner`` (YAML text)."""
    body = '/**:\n  ros__parameters:\n' + textwrap.indent(textwrap.dedent(inner), '    ')
    return write(tmp_path, body)


def same_flat(a: Config, b: Config) -> bool:
    """Equality of two configs with NaN == NaN (the 'no limit' value)."""
    fa, fb = a.flat(), b.flat()
    if fa.keys() != fb.keys():
        return False
    for k in fa:
        x, y = fa[k], fb[k]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if type(x) is not type(y) or x != y:
            return False
    return True


# --- bad files and values -----------------------------------------------------------------

@pytest.mark.parametrize('inner, key, also', [
    ('fosmc: {lambda4: 1.0}\n', 'fosmc.lambda4', 'unknown'),
    ('robotics: {L: 0.1}\n', 'robotics.L', 'unknown'),
    ('fosmc: {gains: {hptc: [1.0, 2.0]}}\n', 'fosmc.gains.hptc', 'unknown'),
    ('robot: {L: fast}\n', 'robot.L', '[0.001, 10]'),
    ("robot: {L: '0.1'}\n", 'robot.L', '[0.001, 10]'),
    ('robot: {m: true}\n', 'robot.m', 'number'),
    ('perturbation: {enabled: 1.0}\n', 'perturbation.enabled', 'true or false'),
    ('perturbation: {enabled: 1}\n', 'perturbation.enabled', 'true or false'),
    ("perturbation: {enabled: 'yes please'}\n", 'perturbation.enabled', 'true or false'),
    ('strategy: {name: pursuit}\n', 'strategy.name', 'reference | line_of_sight | interception'),
    ('controller: {name: 3}\n', 'controller.name', 'string'),
    ('fosmc: {gains: {reference: [1.0]}}\n', 'fosmc.gains.reference', '2 numbers'),
    ('fosmc: {gains: {reference: 4.0}}\n', 'fosmc.gains.reference', '2 numbers'),
    ('fosmc: {gains: {reference: [1.0, x]}}\n', 'fosmc.gains.reference', 'number'),
    ('robot: {L: -0.15}\n', 'robot.L', '[0.001, 10]'),
    ('robot: {R: 11.0}\n', 'robot.R', '[0.001, 10]'),
    ('fosmc: {phi: 0.0}\n', 'fosmc.phi', '[1e-06, 1e+06]'),
    ('hptc: {t_p: -1.0}\n', 'hptc.t_p', '[0, 100000]'),
    ('fosmc: {gains: {interception: [1.0, -2.0]}}\n', 'fosmc.gains.interception', '[0, 1e+06]'),
    ('robot: {L: .inf}\n', 'robot.L', '[0.001, 10]'),
    ('limits: {v_max: -1.0}\n', 'limits.v_max', 'or NaN'),
    ('robot: {L: .nan}\n', 'robot.L', 'NaN'),
    ('fosmc: {lambda2: .nan}\n', 'fosmc.lambda2', '[0, 1e+06]'),
    ('scenario: {dt_control: 0.0015, dt_plant: 0.001}\n', 'scenario.dt_control', 'scenario.dt_plant'),
    ('scenario: {dt_control: 0.0005, dt_plant: 0.001}\n', 'scenario.dt_control', 'scenario.dt_plant'),
    ('scenario: {duration: 0.002, dt_control: 0.005}\n', 'scenario.duration', 'scenario.dt_control'),
    ('perturbation: {t_start: 4.0, t_end: 3.0}\n', 'perturbation.t_end', 'perturbation.t_start'),
])
def test_bad_parameter_names_the_key(tmp_path, inner, key, also):
    with pytest.raises(ConfigError) as info:
        load_config(params_file(tmp_path, inner))
    msg = str(info.value)
    assert key in msg and also in msg, msg
    assert '\n' not in msg


def test_nan_is_a_valid_limit(tmp_path):
    cfg = load_config(params_file(tmp_path, 'limits: {v_max: .nan, w_max: 2.5}\n'))
    assert math.isnan(cfg.limits.v_max) and cfg.limits.w_max == 2.5


def test_ints_are_accepted_as_floats(tmp_path):
    cfg = load_config(params_file(tmp_path, 'robot: {m: 5}\nfosmc: {gains: {reference: [1, 2]}}\n'))
    assert cfg.robot.m == 5.0 and type(cfg.robot.m) is float
    assert cfg.fosmc.gains_reference == (1.0, 2.0)


@pytest.mark.parametrize('body, needle', [
    ('/**:\n  ros__parameters:\n    robot: {L: [0.1\n', 'not valid YAML'),
    ('/**:\n  ros__parameters:\n    robot:\n   L: 1\n  R: 2\n', 'not valid YAML'),
    ('/**: {ros__parameters: {robot: {L: 0.1}}\n', 'not valid YAML'),
    ('robot: {L: 0.1}\n', 'ros__parameters'),  # no node level
    ('/**:\n  robot: {L: 0.1}\n', 'ros__parameters'),  # no ros__parameters
    ('/**:\n  ros__parameters: {robot: {L: 0.1}}\n  extra: 1\n', 'ros__parameters'),
    ('- robot\n- L\n', 'mapping'),
    ('/**:\n  ros__parameters: [1, 2]\n', 'ros__parameters'),
])
def test_malformed_file_names_the_problem(tmp_path, body, needle):
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert needle in str(info.value) and str(path) in str(info.value), str(info.value)


def test_missing_file(tmp_path):
    path = tmp_path / 'nope.yaml'
    with pytest.raises(ConfigError, match='nope.yaml'):
        load_config(path)
    with pytest.raises(ConfigError, match='cannot read'):
        load_config(tmp_path)  # a directory


def test_overrides_are_checked_like_the_file(paper_yaml):
    with pytest.raises(ConfigError, match="'robot.L'.*0.001, 10"):
        load_config(paper_yaml, {'robot.L': 100.0})
    with pytest.raises(ConfigError, match='robot.Q'):
        load_config(paper_yaml, {'robot.Q': 1.0})
    cfg = load_config(paper_yaml)
    with pytest.raises(ConfigError, match='strategy.name'):
        cfg.replace(**{'strategy.name': 'chase'})
    with pytest.raises(ConfigError, match='fosmc.lambda2_schedule'):
        config_from_flat({'fosmc.lambda2_schedule': 'adaptive'})
    assert load_config(paper_yaml, {'robot.L': 0.2}).robot.L == 0.2
    assert cfg.replace(**{'robot.L': 0.2}).robot.L == 0.2 and cfg.robot.L == 0.15


def test_every_out_of_range_value_is_refused():
    """Each bounded float parameter: just outside either bound raises, naming key and range."""
    for spec in SPECS:
        if spec.kind != 'float':
            continue
        for bound, step in ((spec.lo, -1.0), (spec.hi, 1.0)):
            if bound is None:
                continue
            bad = bound + step * max(1.0, abs(bound)) * 1e-3
            with pytest.raises(ConfigError) as info:
                config_from_flat({spec.name: bad})
            assert spec.name in str(info.value) and spec.range_text() in str(info.value)
        if not spec.allow_nan:
            with pytest.raises(ConfigError, match=spec.name.replace('.', r'\.')):
                config_from_flat({spec.name: math.nan})


# --- good files ---------------------------------------------------------------------------

def test_empty_and_default_files(tmp_path):
    base = load_config(None)
    assert same_flat(base, config_from_flat({}))
    assert base.flat().keys() == defaults().keys() == SPEC_BY_NAME.keys()
    for body in ('', '/**:\n  ros__parameters: {}\n', '/**:\n  ros__parameters:\n'):
        assert same_flat(load_config(write(tmp_path, body)), base)


def test_several_node_entries_merge(tmp_path):
    path = write(tmp_path, '/plant:\n  ros__parameters: {robot: {L: 0.2}}\n'
                           '/controller:\n  ros__parameters: {fosmc: {phi: 0.7}}\n')
    cfg = load_config(path)
    assert (cfg.robot.L, cfg.fosmc.phi) == (0.2, 0.7)


def test_config_is_frozen(paper_yaml):
    cfg = load_config(paper_yaml)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.robot.L = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.robot = None


def test_paper_file_round_trips(paper_yaml, tmp_path):
    cfg = load_config(paper_yaml)
    out = tmp_path / 'dump.yaml'
    dump_config(cfg, out)
    back = load_config(out)
    assert same_flat(back, cfg)
    assert math.isnan(back.limits.v_max)  # NaN limits survive
    dump_config(back, tmp_path / 'again.yaml', node='/plant')
    assert same_flat(load_config(tmp_path / 'again.yaml'), cfg)


def _random_value(spec, draw):
    if spec.kind == 'bool':
        return draw(st.booleans())
    if spec.choices:
        return draw(st.sampled_from(spec.choices))
    if spec.kind == 'str':
        return draw(st.text(st.characters(codec='utf-8', exclude_categories=('Cs', 'Cc')), max_size=8))
    lo = -1e4 if spec.lo is None else spec.lo
    hi = 1e4 if spec.hi is None else spec.hi
    if spec.kind == 'int':
        return draw(st.integers(math.ceil(lo), math.floor(hi)))
    num = st.floats(lo, hi, allow_nan=False)
    if spec.kind == 'float_array':
        return [draw(num) for _ in range(spec.length)]
    if spec.allow_nan:
        num = st.one_of(st.just(math.nan), num)
    return draw(num)


@st.composite
def random_flat(draw):
    flat = {s.name: _random_value(s, draw) for s in SPECS}
    flat['scenario.dt_plant'] = draw(st.sampled_from([1e-4, 1e-3, 2.5e-3]))
    flat['scenario.dt_control'] = flat['scenario.dt_plant'] * draw(st.integers(1, 10))
    flat['scenario.duration'] = max(flat['scenario.duration'], flat['scenario.dt_control'])
    lo, hi = sorted((flat['perturbation.t_start'], flat['perturbation.t_end']))
    flat['perturbation.t_start'], flat['perturbation.t_end'] = lo, hi
    if flat['scenario.lag_slow'] > 0.0:  # time scaling: it waits (lag_stop) beyond where it slows
        flat['scenario.lag_slow'] = min(flat['scenario.lag_slow'], 50.0)
        flat['scenario.lag_stop'] = max(flat['scenario.lag_stop'], 2.0 * flat['scenario.lag_slow'])
    if flat['scenario.trajectory'] == 'path' and flat['scenario.v_d'] == 0.0:
        flat['scenario.v_d'] = 1.0  # a path's cruise speed must not be 0 (see below)
    if flat['scenario.trajectory'] == 'figure_eight' and flat['scenario.w_d'] == 0.0:
        flat['scenario.w_d'] = 1.0  # nor a figure-eight's frequency
    # a relative path.file is resolved against the file's directory on loading (see below)
    flat['path.file'] = draw(st.sampled_from(['', '/abs/waypoints.csv']))
    return flat


@settings(max_examples=40, deadline=None)
@given(random_flat())
def test_any_valid_config_round_trips(tmp_path_factory, flat):
    cfg = config_from_flat(flat)
    path = tmp_path_factory.mktemp('rt') / 'cfg.yaml'
    dump_config(cfg, path)
    assert same_flat(load_config(path), cfg)
    assert same_flat(cfg.replace(), cfg)
    np.testing.assert_equal(config_from_flat(cfg.flat()).flat(), cfg.flat())


def test_default_config_from_the_source_tree_or_an_install_prefix(tmp_path, monkeypatch):
    from diffbot_interception.core.params import default_config_path
    repo = Path(__file__).resolve().parents[2]
    assert default_config_path() == repo / 'config' / 'paper_circle.yaml'
    share = tmp_path / 'share' / 'diffbot_interception' / 'config'
    share.mkdir(parents=True)
    (share / 'only_installed.yaml').write_text('/**:\n  ros__parameters: {}\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'/nonexistent:{tmp_path}')
    assert default_config_path('only_installed.yaml') == share / 'only_installed.yaml'
    assert default_config_path('missing.yaml') == repo / 'config' / 'missing.yaml'


def test_a_path_needs_a_nonzero_speed(tmp_path):
    """build_timed_path refuses v_d = 0: the loader says so up front, naming the key."""
    path = params_file(tmp_path, 'scenario: {trajectory: path, v_d: 0.0}\n')
    with pytest.raises(ConfigError, match=r"'scenario.v_d' must not be 0 for the path"):
        load_config(path)
    assert load_config(path, {'scenario.v_d': -0.5}).scenario.v_d == -0.5  # backwards is fine


def test_relative_path_file_is_beside_the_config_file(tmp_path, monkeypatch):
    sub = tmp_path / 'cfg'
    sub.mkdir()
    path = write(sub, '/**:\n  ros__parameters:\n    path: {file: route.csv}\n')
    assert load_config(path).path.file == str(sub / 'route.csv')
    monkeypatch.chdir(tmp_path)  # from overrides (--set): in the working directory
    assert load_config(path, {'path.file': 'other.csv'}).path.file == str(tmp_path / 'other.csv')
    assert load_config(path, {'path.file': ''}).path.file == ''


def test_parse_overrides_reads_values_as_yaml():
    from diffbot_interception.core.params import parse_overrides
    assert parse_overrides(['scenario.v_d=1.0', 'perturbation.enabled=false', 'path.file=',
                            'fosmc.gains.reference=[1, 2]', 'path.topic=plan', 'ros.start_time=1e9']) == {
        'scenario.v_d': 1.0, 'perturbation.enabled': False, 'path.file': '',
        'fosmc.gains.reference': [1, 2], 'path.topic': 'plan', 'ros.start_time': 1e9}
    with pytest.raises(ConfigError, match="KEY=VALUE, got 'scenario.v_d'"):
        parse_overrides(['scenario.v_d'])


def test_config_types_file_is_generated_from_the_spec_table():
    """core/config_types.py is what core.config_gen makes of the spec table today (run
    ``python -m diffbot_interception.core.config_gen`` after changing the table)."""
    from diffbot_interception.core import config_gen
    from diffbot_interception.core.params import Config
    assert config_gen.TARGET.read_text() == config_gen.generate()
    assert set(Config.__dataclass_fields__) == set(config_gen.sections())


def test_fosmc_gains_are_reached_by_strategy():
    from diffbot_interception.core.params import load_config
    cfg = load_config(None, {'fosmc.gains.line_of_sight': [1.0, 2.0]})
    assert cfg.fosmc.gains_for('line_of_sight') == (1.0, 2.0)
    assert cfg.fosmc.gains_for('interception') == cfg.fosmc.gains_interception
    with pytest.raises(ValueError, match='no FOSMC gains'):
        cfg.fosmc.gains_for('nonsense')


@pytest.mark.parametrize('text', ['0e0', '1E5', '1_0e1', '-2e-3'])
def test_a_string_that_reads_as_a_number_round_trips_quoted(tmp_path, text):
    """Found by the round-trip fuzz: '1E5' as a frame id was dumped bare and read back as
    100000.0 (ROS's parser reads 1e5 as a float)."""
    from diffbot_interception.core.params import dump_config, load_config
    dump_config(load_config(None, {'ros.base_frame': text}), tmp_path / 'p.yaml')
    assert load_config(tmp_path / 'p.yaml').ros.base_frame == text
