"""``diffbot tune`` and its shared logic (tools/tuning.py): bounds, key placement,
J lowered against the paper's gains, determinism, the YAML round trip through the
loader and bringup's config resolution, and one-line errors for bad bounds."""
import math
import re
from pathlib import Path

import numpy as np
import pytest

from diffbot_interception.core import tunables
from diffbot_interception.core.errors import UsageError
from diffbot_interception.core.params import dump_config, load_config
from diffbot_interception.core.simulate import cost, simulate
from diffbot_interception.core.spec import SPEC_BY_NAME
from diffbot_interception.testing.graph import run_diffbot
from diffbot_interception.tools import tuning

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'paper_circle.yaml'
SMALL = tuning.pso_options(2, swarm=8, max_iterations=6)


def changed_keys(a, b) -> set:
    """Dotted keys whose values differ between two flat configs (NaN equals NaN)."""
    def same(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
    return {k for k in a if not same(a[k], b[k])}


def tuned_row(stdout) -> list:
    """The cells of the printed 'tuned' row: name, values..., J_own, J_pose, J_path, T_c."""
    rows = [ln.split() for ln in stdout.splitlines() if re.match(r'tuned\s+[-\d.]', ln)]
    assert len(rows) == 1, stdout
    return rows[0]


def diffbot(*args, cwd=ROOT):
    return run_diffbot(*args, cwd=cwd, timeout=120)


@pytest.fixture(scope='module')
def short_yaml(tmp_path_factory):
    """The paper scenario shortened to 3 s, as a params file."""
    path = tmp_path_factory.mktemp('cfg') / 'paper_3s.yaml'
    dump_config(load_config(CONFIG, {'scenario.duration': 3.0}), path)
    return path


@pytest.fixture(scope='module')
def short_cfg(short_yaml):
    return load_config(short_yaml)


# --- bounds ------------------------------------------------------------------------------

def test_parse_bounds_and_defaults():
    b = tuning.parse_bounds(['g1=0:100', 'g2=1e-3:50', 'T_h=0.05:1'], 'interception', 'fosmc')
    assert b.names == ('g1', 'g2', 'T_h')
    np.testing.assert_array_equal(b.lb, [0.0, 1e-3, 0.05])
    np.testing.assert_array_equal(b.ub, [100.0, 50.0, 1.0])
    assert b.text() == 'g1=0:100 g2=0.001:50 T_h=0.05:1'
    hptc = tuning.parse_bounds(None, 'reference', 'hptc')
    assert hptc.names == ('gamma1', 'gamma2', 't_p', 'g1', 'g2')
    assert tuning.parse_bounds([], 'reference', 'fosmc').names == ('g1', 'g2')


def test_bound_notes_name_a_value_at_a_bound_and_only_then():
    """Issue 22 item 5: a tuned value at its bound is said (the box decided, not the swarm);
    T_h at its upper bound points at the README's section on the horizon's bound."""
    b = tuning.parse_bounds(['g1=0:20', 'g2=0:20', 'T_h=0.05:1.5'], 'interception', 'fosmc')
    assert tuning.bound_notes(b, [4.3, 0.68, 1.2]) == []
    notes = tuning.bound_notes(b, [0.0, 0.68, 1.5])
    assert len(notes) == 2
    assert notes[0].startswith('note: g1 = 0 is at its lower bound (g1=0:20)')
    assert 'T_h = 1.5 is at its upper bound (T_h=0.05:1.5)' in notes[1]
    assert "The horizon's bound" in notes[1] and "horizon's" not in notes[0]
    # with the combination: g1's lower bound 0 is where its allowed range ends
    ends = tuning.bound_notes(b, [0.0, 0.68, 1.5], 'interception', 'fosmc')
    assert "the end of fosmc.gains.interception's allowed range" in ends[0] and 'widen' not in ends[0]
    assert 'widen --bounds' in ends[1]


@pytest.mark.parametrize('items, strategy, controller, needle', [
    (['g1=5:1'], 'reference', 'fosmc', 'below'),
    (['g1=1:1'], 'reference', 'fosmc', 'below'),
    (['foo=0:1'], 'reference', 'fosmc', "unknown parameter 'foo'"),
    (['g1=a:1'], 'reference', 'fosmc', "'a' is not a number"),
    (['g1=0:nan'], 'reference', 'fosmc', 'not a finite number'),
    (['g1=0-1'], 'reference', 'fosmc', 'NAME=LO:HI'),
    (['g1=0:1', 'g1=0:2'], 'reference', 'fosmc', 'twice'),
    (['gamma1=0:1'], 'reference', 'fosmc', 'no effect on controller fosmc'),
    (['T_h=0.1:1'], 'reference', 'fosmc', 'only acts with strategy interception'),
    (['g1=-5:10'], 'reference', 'fosmc', 'must lie in'),
])
def test_parse_bounds_rejects(items, strategy, controller, needle):
    with pytest.raises(UsageError, match=re.escape(needle)) as err:
        tuning.parse_bounds(items, strategy, controller)
    assert items[-1] in str(err.value)


@pytest.mark.parametrize('item, needle', [
    ('g2=5:1', 'g2=5:1'), ('bogus=0:1', 'bogus'), ('g2=x:3', "'x' is not a number")])
def test_cli_bad_bounds_exit_2_one_line(item, needle, tmp_path):
    proc = diffbot('tune', '--config', CONFIG, '--strategy', 'reference', '--controller', 'fosmc',
                   '--bounds', 'g1=0:100', item, '--out', tmp_path / 'never.yaml')
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith('diffbot tune: error:')
    assert not (tmp_path / 'never.yaml').exists()


# --- values at their config keys ----------------------------------------------------------

@pytest.mark.parametrize('strategy, controller', [
    ('reference', 'fosmc'), ('line_of_sight', 'fosmc'), ('interception', 'fosmc'),
    ('reference', 'hptc'), ('interception', 'hptc'), ('interception', 'kanayama')])
def test_apply_values_places_every_name_where_the_simulator_reads_it(strategy, controller):
    cfg = tuning.combo_config(load_config(CONFIG), strategy, controller)
    names = list(tunables.used_names(strategy, controller))
    assert ('T_h' in names) == (strategy == 'interception')
    values = np.linspace(0.11, 0.9, len(names)) * 7.0
    out = tuning.apply_values(cfg, names, values)
    np.testing.assert_allclose(tuning.current_values(out, names), values)
    changed = changed_keys(out.flat(), cfg.flat())
    keys = {tuning.config_key(n, strategy, controller)[0] for n in names}
    assert changed == keys
    if controller == 'hptc':
        assert 'hptc.gains' in changed and not any(k.startswith('fosmc.gains') for k in changed)


# --- tuning -------------------------------------------------------------------------------

@pytest.mark.parametrize('strategy', ['reference', 'line_of_sight', 'interception'])
def test_tuning_lowers_J_against_paper_gains(short_cfg, strategy):
    cfg = tuning.combo_config(short_cfg, strategy, 'fosmc', perturb=False)
    bounds = tuning.parse_bounds(None, strategy, 'fosmc')
    paper = cost(cfg, bounds.names, tuning.current_values(cfg, bounds.names)[None, :])[0]
    out = tuning.run_tune(cfg, bounds, seed=1, options=SMALL)
    assert out.fun < paper
    # the tuned config reproduces the tuned cost: values sit at the keys the simulator reads
    assert simulate(out.cfg, record=False).J_own[0] == pytest.approx(out.fun, rel=1e-12)
    assert out.result.evaluations == 8 * (1 + out.result.iterations)


def test_same_seed_same_result(short_cfg):
    cfg = tuning.combo_config(short_cfg, 'interception', 'fosmc', perturb=False)
    bounds = tuning.parse_bounds(['g1=0:100', 'g2=0:100', 'T_h=0.05:1'], 'interception', 'fosmc')
    opts = tuning.pso_options(3, swarm=6, max_iterations=4)
    a, b, c = (tuning.run_tune(cfg, bounds, seed=s, options=opts) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.result.history, b.result.history)
    assert not np.array_equal(a.x, c.x)


def test_pose_variant_and_bad_variant(short_cfg):
    cfg = tuning.combo_config(short_cfg, 'interception', 'fosmc', perturb=False)
    bounds = tuning.parse_bounds(None, 'interception', 'fosmc')
    opts = tuning.pso_options(2, swarm=4, max_iterations=2)
    out = tuning.run_tune(cfg, bounds, variant='pose', seed=0, options=opts)
    assert simulate(out.cfg, record=False).J_pose[0] == pytest.approx(out.fun, rel=1e-12)
    with pytest.raises(UsageError, match='own'):
        tuning.Objective(cfg, bounds.names, 'bogus')


# --- the CLI and its YAML -----------------------------------------------------------------

@pytest.fixture(scope='module')
def cli_tune(short_yaml, tmp_path_factory):
    out = tmp_path_factory.mktemp('tune') / 'tuned.yaml'
    args = ('tune', '--config', short_yaml, '--strategy', 'interception', '--controller', 'fosmc',
            '--bounds', 'g1=0:100', 'g2=0:100', 'T_h=0.05:1', '--swarm', 6, '--max-iterations', 3,
            '--seed', 4, '--out', out)
    first = diffbot(*args)
    assert first.returncode == 0, first.stderr
    text = out.read_text()
    second = diffbot(*args)
    assert second.returncode == 0, second.stderr
    return out, first, text, out.read_text()


def test_cli_tune_output(cli_tune):
    out, proc, _, _ = cli_tune
    assert 'best J' in proc.stderr and 'sims/s' in proc.stderr and ' W ' in proc.stderr
    assert len(tuned_row(proc.stdout)) == 8 and 'J_own' in proc.stdout and 'T_c' in proc.stdout
    assert 'without perturbation' in proc.stdout and str(out) in proc.stdout


def test_cli_same_seed_same_yaml(cli_tune):
    _, _, first, second = cli_tune
    assert first == second


def test_tuned_yaml_round_trips_and_bringup_accepts_it(cli_tune, short_yaml):
    from diffbot_interception.launch.bringup import ConfigSource, build_parser, resolve_config
    out, proc, _, _ = cli_tune
    cfg = load_config(out)
    assert (cfg.strategy.name, cfg.controller.name) == ('interception', 'fosmc')
    assert 0.05 <= cfg.strategy.horizon <= 1.0
    base = load_config(short_yaml).flat()
    changed = changed_keys(cfg.flat(), base)
    assert changed <= {'fosmc.gains.interception', 'strategy.horizon'} and changed
    again = out.with_name('again.yaml')
    dump_config(cfg, again)
    assert not changed_keys(load_config(again).flat(), cfg.flat())
    args = build_parser().parse_args(['--config', str(out)])
    via_bringup = resolve_config(args, ConfigSource.read(args))
    assert not changed_keys(via_bringup.flat(), cfg.flat())
    # the file's values give the printed J (tuned without the perturbation, file keeps it on)
    assert cfg.perturbation.enabled is True
    row = tuned_row(proc.stdout)
    J_own = simulate(cfg.replace(**{'perturbation.enabled': False}), record=False).J_own[0]
    assert float(row[4]) == pytest.approx(J_own, rel=1e-4)
    assert math.isclose(float(row[1]), cfg.fosmc.gains_interception[0], rel_tol=1e-4)


def test_cli_hptc_yaml_places_gains(short_yaml, tmp_path):
    out = tmp_path / 'h.yaml'
    proc = diffbot('tune', '--config', short_yaml, '--strategy', 'reference', '--controller', 'hptc',
                   '--swarm', 5, '--max-iterations', 1, '--out', out)
    assert proc.returncode == 0, proc.stderr
    cfg, base = load_config(out), load_config(short_yaml)
    assert cfg.controller.name == 'hptc' and cfg.fosmc.gains_reference == base.fosmc.gains_reference
    for name in ('gamma1', 'gamma2', 't_p'):
        lo, hi = tunables.default_bounds('hptc')[name]
        assert lo <= getattr(cfg.hptc, name) <= hi
    assert SPEC_BY_NAME['hptc.gains'].length == 2 and len(cfg.hptc.gains) == 2


def test_help_states_no_perturbation_default():
    proc = diffbot('tune', '--help')
    assert proc.returncode == 0
    assert 'WITHOUT the perturbation' in proc.stdout and '--no-perturb' in proc.stdout


@pytest.fixture(scope='module')
def robot_yaml(tmp_path_factory):
    """An identified robot's params file as ``diffbot identify`` writes it without --config
    (the fit of test_sysid's stand-in: 50/80 ms lags, 0.4 m/s, 4 rad/s^2, 100 Hz odometry)."""
    from test_sysid import LIMITED, NOISE, profile, standin

    from diffbot_interception.identification.profile import identified_params_file
    from diffbot_interception.identification.sysid import identify
    cmd = profile(20.0)
    odom = standin(*cmd, LIMITED, NOISE, seed=5)
    ident = identify(*cmd, *(odom[k] for k in ('t', 'x', 'y', 'theta', 'v', 'w')))
    base = load_config(ROOT / 'config' / 'real_robot.yaml')
    path = tmp_path_factory.mktemp('robot') / 'robot.yaml'
    return identified_params_file(ident, base, path, scenario=True).path


def test_tune_for_an_identified_robot_at_its_rate_within_its_limits(robot_yaml, tmp_path):
    out = tmp_path / 'tuned.yaml'
    proc = diffbot('tune', '--config', robot_yaml, '--out', out)
    assert proc.returncode == 0, proc.stderr
    robot, tuned = load_config(robot_yaml), load_config(out)
    # the plant, sensing, limits, rate and scenario are the robot's; only the gains moved
    assert changed_keys(robot.flat(), tuned.flat()) == {'fosmc.gains.interception'}
    assert tuned.plant.model == 'velocity_lag' and tuned.scenario.dt_control == 0.01
    assert re.search(r'plant velocity_lag \(tau_v 4\d\.\d ms, tau_w [78]\d\.\d ms, delay \d+\.\d '
                     r'ms\), control at 100 Hz \(dt_control 0.01 s\), limits v 0.36 m/s, omega '
                     r'1.35 rad/s', proc.stdout), proc.stdout
    assert f'on the robot: bringup --no-plant --config {out}' in proc.stdout
    start = [ln.split() for ln in proc.stdout.splitlines() if ln.startswith('start ')][0]
    assert float(tuned_row(proc.stdout)[3]) <= float(start[3])  # J_own
    res = simulate(tuned)  # the tuned law as the swarm saw it: within the limits, converged
    lim = tuned.limits
    assert np.abs(res.cmd[0, :, 0]).max() <= lim.v_max + 1e-12
    assert np.abs(res.cmd[0, :, 1]).max() <= lim.w_max + 1e-12
    assert np.abs(np.diff(res.cmd[0, :, 1])).max() <= lim.alpha_max * 0.01 + 1e-12
    assert np.abs(res.err[0, res.t > 6.0, :2]).max() < 0.01
