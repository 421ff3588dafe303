"""Params files fuzzed with hypothesis: every rejection names the key, nothing starts;
every file that loads gives exactly the values it holds (and the defaults elsewhere)."""
import contextlib
import io
import math
from pathlib import Path

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from diffbot_interception.core.params import ConfigError, dump_config, flatten, load_config
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS, defaults
from diffbot_interception.launch import bringup

NAMES = [s.name for s in SPECS]
VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.lists(st.floats(-1e3, 1e3), max_size=3))
KEYS = st.one_of(st.sampled_from(NAMES), st.sampled_from(NAMES).map(lambda n: n + 'x'),
                 st.text('abcdefghij._', min_size=1, max_size=12))


class _QuotingDumper(yaml.SafeDumper):
    """Quotes every string, so that a text value such as ``1e5`` stays text for the ROS
    number rules of the loader (they would read it unquoted as a float)."""


_QuotingDumper.add_representer(
    str, lambda dumper, text: dumper.represent_scalar('tag:yaml.org,2002:str', text, style="'"))


def _write(path, tree):
    path.write_text(yaml.dump({'/**': {'ros__parameters': tree}}, Dumper=_QuotingDumper))


def _same(a, b) -> bool:
    """Equal, NaN equal to NaN, lists and tuples elementwise."""
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return (isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b)
                and all(_same(x, y) for x, y in zip(a, b)))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def _expected(spec, value):
    """``value`` as the loader must keep it: floats as float, the rest as written."""
    if spec.kind == 'float':
        return float(value)
    if spec.kind == 'float_array':
        return [float(v) for v in value]
    return value


def _check_loaded(cfg, written: dict, base_dir: Path) -> dict:
    """A config that loaded holds each written value (in range) and the defaults elsewhere;
    returns its flat values.  A relative ``path.file`` names a file beside the config file
    (``base_dir``), as the loader documents."""
    flat, base = cfg.flat(), defaults()
    for name in flat:
        if name not in written:
            assert _same(flat[name], _expected(SPEC_BY_NAME[name], base[name])), name
            continue
        spec = SPEC_BY_NAME[name]
        want = _expected(spec, written[name])
        if name == 'path.file' and want and not Path(want).is_absolute():
            want = str((base_dir / want).resolve())
        assert _same(flat[name], want), (name, flat[name], written[name])
        for v in (flat[name] if spec.kind == 'float_array' else [flat[name]]):
            if spec.kind in ('float', 'int', 'float_array') and not (spec.allow_nan and math.isnan(v)):
                assert (spec.lo is None or v >= spec.lo) and (spec.hi is None or v <= spec.hi), name
            if spec.choices:
                assert v in spec.choices, name
    assert set(written) <= set(flat), f'unknown keys accepted: {set(written) - set(flat)}'
    return flat


def _tree(flat):
    tree = {}
    for name, value in flat.items():
        parts = [p for p in name.split('.') if p] or ['x']
        node = tree
        for part in parts[:-1]:
            if not isinstance(node.get(part, {}), dict):
                break
            node = node.setdefault(part, {})
        else:
            node[parts[-1]] = value
    return tree


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(KEYS, VALUES, min_size=1, max_size=4))
def test_every_rejection_names_a_key(tmp_path_factory, flat):
    path = tmp_path_factory.mktemp('fuzz') / 'p.yaml'
    tree = _tree(flat)
    _write(path, tree)
    written = flatten(tree)
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        msg = str(exc)
        assert "'" in msg and len(msg.splitlines()) == 1
        assert any(f"'{key}'" in msg for key in list(written) + [
            'scenario.duration', 'scenario.dt_control', 'perturbation.t_end']), msg
        event('rejected')
        return
    event('loaded')
    _check_loaded(cfg, written, path.parent)


# keys the loader checks against each other (dt multiple, duration, window, figure-eight, time scaling)
COUPLED = {'scenario.dt_control', 'scenario.dt_plant', 'scenario.duration', 'scenario.w_d',
           'scenario.trajectory', 'perturbation.t_start', 'perturbation.t_end',
           'scenario.lag_slow', 'scenario.lag_stop'}


def _valid_value(spec):
    """Values inside the spec's range (NaN where it means 'no limit')."""
    if spec.kind == 'bool':
        return st.booleans()
    if spec.kind == 'str':
        return st.sampled_from(spec.choices) if spec.choices else st.text(
            st.characters(blacklist_characters='\x00'), max_size=8)  # a NUL is no file name
    if spec.kind == 'int':
        return st.integers(int(spec.lo), int(spec.hi))
    number = st.floats(spec.lo, spec.hi, allow_nan=False, allow_infinity=False)
    if spec.kind == 'float_array':
        return st.lists(number, min_size=spec.length, max_size=spec.length)
    return st.one_of(number, st.just(math.nan)) if spec.allow_nan else number


VALID = st.sampled_from([s for s in SPECS if s.name not in COUPLED]).flatmap(
    lambda spec: st.tuples(st.just(spec.name), _valid_value(spec)))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(VALID, min_size=1, max_size=6, unique_by=lambda kv: kv[0]))
def test_valid_files_load_with_exactly_their_values(tmp_path_factory, items):
    tmp = tmp_path_factory.mktemp('valid')
    written = dict(items)
    tree = {}
    for name, value in written.items():
        section, rest = name.split('.', 1)
        node = tree.setdefault(section, {})
        *parents, leaf = rest.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    _write(tmp / 'p.yaml', tree)
    cfg = load_config(tmp / 'p.yaml')
    flat = _check_loaded(cfg, written, tmp)
    dump_config(cfg, tmp / 'node.yaml')  # what bringup hands the nodes
    again = load_config(tmp / 'node.yaml').flat()
    assert all(_same(again[k], flat[k]) for k in flat), [k for k in flat if not _same(again[k], flat[k])]


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from([s for s in SPECS if s.kind == 'float' and s.hi is not None]),
       st.sampled_from(['high', 'text']))
def test_bringup_refuses_fuzzed_files_before_any_node(tmp_path_factory, spec, how):
    value = spec.hi * 10 + 1 if how == 'high' else 'oops'
    section, rest = spec.name.split('.', 1)
    tmp = tmp_path_factory.mktemp('fz')
    path = tmp / 'p.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {section: {rest: value}}}}))
    out = tmp / 'run'
    # bringup's main in process (its command line as a subprocess, exit 2 and the message:
    # test_graph.py::test_bad_params_stop_bringup_before_any_node)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = bringup.main(['--config', str(path), '--out', str(out)])
    assert code == 2
    assert spec.name in err.getvalue() and 'Traceback' not in err.getvalue()
    assert not (out / 'logs').exists()
