"""``python -m diffbot_interception.studies.tune_combos``: every combo of a spec tuned with one
PSO budget on J_path, as a real subprocess; the params it writes load and give its numbers."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from diffbot_interception.core.params import load_config
from diffbot_interception.studies.design import load_spec
from diffbot_interception.studies.tune_combos import costs

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture
def spec(tmp_path):
    (tmp_path / 'paths').mkdir()
    (tmp_path / 'paths' / 'train.csv').write_text('x,y\n0,0\n1,0\n2,0.6\n2.5,1.5\n')
    base = load_config(CONFIG / 'benchmark_robot.yaml', {'scenario.duration': 6.0})
    from diffbot_interception.core.params import dump_config
    dump_config(base, tmp_path / 'base.yaml')
    doc = {'base': 'base.yaml', 'samples': 1,
           'combos': [{'strategy': 'interception', 'controller': 'fosmc', 'config': 'tuned/a.yaml'},
                      {'controller': 'rpp', 'config': 'tuned/b.yaml'}]}
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def test_every_combo_gets_the_same_budget_and_its_tuned_params(spec):
    out = subprocess.run([sys.executable, '-m', 'diffbot_interception.studies.tune_combos', str(spec),
                          '--train-path', 'paths/train.csv', '--swarm', '4', '--max-iterations', '2'],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert 'tuned 2 combos in' in out.stdout
    summary = json.loads((spec.parent / 'tuned' / 'tuning.json').read_text())
    assert (summary['swarm'], summary['max_iterations'], summary['cost']) == (4, 2, 'J_path')
    entries = {e['key']: e for e in summary['combos']}
    assert set(entries) == {'interception+fosmc', 'rpp'}
    assert 'T_h' in entries['interception+fosmc']['values']  # the strategy's horizon is tuned too
    lo, hi = entries['rpp']['bounds']['desired_linear_vel']  # held to the robot: limits.v_max 0.5
    assert hi == 0.5 and 0.1 < lo <= 0.3  # and to the reference's mean pace (v_d 0.3 m/s at most)
    for key, name in (('interception+fosmc', 'a.yaml'), ('rpp', 'b.yaml')):
        e = entries[key]
        assert e['simulations'] == 4 * 3  # the same budget: swarm x (iterations + 1)
        assert e['tuned']['J_path'] <= e['start']['J_path']  # the start is a particle
        cfg = load_config(spec.parent / 'tuned' / name)  # path.file found beside the file
        assert Path(cfg.path.file).resolve() == (spec.parent / 'paths' / 'train.csv').resolve()
        assert costs(cfg)['J_path'] == pytest.approx(e['tuned']['J_path'], rel=1e-12)
    load_spec(spec)  # the spec now finds every combo's config


def test_a_combo_without_a_config_file_is_refused(tmp_path):
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump({'base': str(CONFIG / 'benchmark_robot.yaml'), 'samples': 1,
                                    'combos': [{'controller': 'rpp'}]}))
    out = subprocess.run([sys.executable, '-m', 'diffbot_interception.studies.tune_combos', str(path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "combos[0]" in out.stderr and 'config:' in out.stderr
