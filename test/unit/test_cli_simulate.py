"""``diffbot simulate`` end to end, as real subprocesses: outputs and error handling."""
import json
import math
from pathlib import Path

import pytest

from diffbot_interception.testing.graph import run_diffbot

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config' / 'paper_circle.yaml'
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
REQUIRED = ('strategy', 'controller', 'perturbed', 'J_itse_own', 'J_itse_pose', 'T_c',
            'peak_error', 'control_effort', 'guard_activations')
FIGURES = ('fig6_xy.png', 'fig7_posture_error.png', 'fig8_posture_error_zoom.png',
           'fig9_velocity_commands.png', 'fig_torques.png')


def diffbot(*args, cwd=ROOT):
    return run_diffbot(*args, cwd=cwd, timeout=120)


def assert_one_line_error(proc, *needles):
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0]


@pytest.fixture(scope='module')
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('sim') / 'out'
    proc = diffbot('simulate', '--config', CONFIG, '--duration', 2, '--out', out)
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_paper_combinations_metrics(paper_run):
    out, proc = paper_run
    doc = json.loads((out / 'metrics.json').read_text())
    runs = doc['runs']
    assert [(r['strategy'], r['controller']) for r in runs] == [
        ('reference', 'fosmc'), ('line_of_sight', 'fosmc'), ('interception', 'fosmc'),
        ('reference', 'hptc')]
    for run in runs:
        assert set(REQUIRED) <= set(run)
        assert math.isfinite(run['J_itse_own']) and math.isfinite(run['J_itse_pose'])
        assert run['source'] == 'simulate' and run['perturbed'] is True
        assert run['gains']['g1'] > 0 and run['duration'] == pytest.approx(2.0)
    assert runs[0]['gains']['g1'] == pytest.approx(32.5166)
    assert runs[3]['gains']['t_p'] == pytest.approx(0.001)
    assert doc['perturbation_window'] == [3.0, 4.0]
    assert 'metrics:' in proc.stdout and 'J_own' in proc.stdout
    assert proc.stdout.count('simulating ') == 4


def test_paper_combinations_figures(paper_run):
    out, _ = paper_run
    for name in FIGURES:
        data = (out / 'figures' / name).read_bytes()
        assert len(data) > 1000 and data.startswith(PNG_MAGIC), name


def test_single_combination_without_figures(tmp_path):
    proc = diffbot('simulate', '--config', CONFIG, '--strategy', 'interception', '--no-perturb',
                   '--duration', 0.5, '--no-figures', '--out', tmp_path)
    assert proc.returncode == 0, proc.stderr
    runs = json.loads((tmp_path / 'metrics.json').read_text())['runs']
    assert len(runs) == 1
    assert (runs[0]['strategy'], runs[0]['controller'], runs[0]['perturbed']) == (
        'interception', 'fosmc', False)
    assert runs[0]['T_h'] == pytest.approx(0.3)
    assert not (tmp_path / 'figures').exists()


def test_default_out_directory(tmp_path):
    proc = diffbot('simulate', '--config', CONFIG, '--controller', 'kanayama', '--duration', 0.2,
                   '--no-figures', cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = (tmp_path / 'runs').iterdir()
    assert run_dir.name.endswith('Z_simulate') and (run_dir / 'metrics.json').is_file()


def write_config(tmp_path, body):
    path = tmp_path / 'bad.yaml'
    path.write_text('/**:\n  ros__parameters:\n' + body)
    return path


def test_unknown_key_exits_2(tmp_path):
    path = write_config(tmp_path, '    fosmc: {phi: 0.5, lamda2: 6.0}\n')
    assert_one_line_error(diffbot('simulate', '--config', path, '--out', tmp_path / 'o'),
                          'fosmc.lamda2')
    assert not (tmp_path / 'o').exists()


def test_out_of_range_value_exits_2(tmp_path):
    path = write_config(tmp_path, '    robot: {R: -0.03}\n')
    assert_one_line_error(diffbot('simulate', '--config', path, '--out', tmp_path / 'o'),
                          'robot.R')


def test_bad_duration_and_missing_file_exit_2(tmp_path):
    assert_one_line_error(diffbot('simulate', '--config', CONFIG, '--duration', -1),
                          'scenario.duration')
    assert_one_line_error(diffbot('simulate', '--config', tmp_path / 'nope.yaml'), 'nope.yaml')


def test_help_shows_choices_and_defaults():
    proc = diffbot('simulate', '--help')
    assert proc.returncode == 0
    for text in ('--strategy', 'line_of_sight', 'kanayama', '--no-perturb', '--no-figures',
                 'runs/<UTC', 'default'):
        assert text in proc.stdout
