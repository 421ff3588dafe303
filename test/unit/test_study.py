"""``diffbot study`` end to end: real CLI subprocesses, a real Dask cluster over TCP.

A LocalCluster of 2 worker processes (a real scheduler on 127.0.0.1) runs the same
study as the local executor and must give byte-identical samples.csv; a study killed
mid-way resumes to the same file; a worker killed mid-study is replaced and the study
still completes with the same numbers; bad specs exit 2 with one line naming the key.
"""
import csv
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.graph import diffbot_cmd, run_diffbot

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / 'config' / 'paper_circle.yaml'
#: big enough to take a few seconds (so it can be killed mid-way), small enough for CI
SLOW = f"""
base: {PAPER}
combos:
  - {{strategy: interception, controller: fosmc}}
  - {{strategy: reference, controller: fosmc}}
samples: 1200
seed: 5
vary:
  perturbation.v_amp: {{uniform: [0.0, 6.0]}}
  plant.mass_scale: {{normal: [1.0, 0.1]}}
set: {{scenario.duration: 10.0}}
chunk: 80
"""
SMALL = f"""
base: {PAPER}
combos:
  - {{strategy: interception, controller: fosmc}}
  - {{strategy: reference, controller: hptc}}
samples: 6
seed: 3
vary:
  perturbation.v_amp: {{uniform: [0.0, 6.0]}}
  plant.model: {{choice: [torque, velocity_lag]}}
  dynamics.k_v: {{grid: [35, 100]}}
  strategy.horizon: {{grid: [0.2, 0.4]}}
set: {{scenario.duration: 2.0, sensing.noise_xy: 0.002}}
chunk: 7
"""


def diffbot(*args, **kw):
    return run_diffbot(*args, timeout=300, **kw)


def start(*args):
    return subprocess.Popen(diffbot_cmd(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def rows(out):
    with open(out / 'samples.csv') as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope='module')
def slow_spec(tmp_path_factory):
    return write(tmp_path_factory.mktemp('spec'), 'slow.yaml', SLOW)


@pytest.fixture(scope='module')
def slow_local(slow_spec):
    out = slow_spec.parent / 'local'
    proc = diffbot('study', slow_spec, '--out', out, '--no-figures')
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture
def cluster():
    """A real Dask scheduler over TCP on localhost with 2 worker processes (one per test:
    no process may outlive its test, see diffbot_interception.testing.leaks)."""
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      protocol='tcp', dashboard_address=None) as lc, Client(lc) as client:
        yield lc.scheduler_address, client


def test_small_study_outputs_are_paired_and_match_the_simulator(tmp_path):
    spec = write(tmp_path, 'small.yaml', SMALL)
    out = tmp_path / 'out'
    proc = diffbot('study', spec, '--out', out)
    assert proc.returncode == 0, proc.stderr
    table = rows(out)
    assert len(table) == 6 * 2 * 4  # samples x combos x grid points
    by_sample = {}
    for r in table:  # paired design: every combo and grid point sees the sample's draws
        by_sample.setdefault(r['sample'], set()).add((r['perturbation.v_amp'], r['plant.model'],
                                                     r['sensing.seed']))
    assert all(len(v) == 1 for v in by_sample.values()) and len(by_sample) == 6
    r = next(r for r in table if r['combo'] == 'reference+hptc' and r['plant.model'] == 'velocity_lag')
    cfg = load_config(PAPER).replace(**{
        'strategy.name': 'reference', 'controller.name': 'hptc', 'scenario.duration': 2.0,
        'sensing.noise_xy': 0.002, 'perturbation.v_amp': float(r['perturbation.v_amp']),
        'plant.model': 'velocity_lag', 'dynamics.k_v': float(r['dynamics.k_v']),
        'strategy.horizon': float(r['strategy.horizon']), 'sensing.seed': int(r['sensing.seed'])})
    sim = simulate(cfg)
    assert float(r['J_itse_pose']) == pytest.approx(sim.J_pose[0], rel=1e-12)
    summary = json.loads((out / 'summary.json').read_text())
    assert len(summary['groups']) == 2 * 4
    for grp in summary['groups']:
        d = grp['metrics']['J_itse_pose']
        assert grp['n'] == 6 and d['ci95'][0] <= d['mean'] <= d['ci95'][1]
        assert d['q05'] <= d['q50'] <= d['q95']
    assert summary['paired'] and all(0 <= p['fraction_a_lower'] <= 1 for p in summary['paired'])
    text = (out / 'STUDY.md').read_text()
    assert "The paper's claims" in text and 'θ_r + HPTC' in text
    figs = sorted(p.name for p in (out / 'figures').iterdir())
    assert 'box_J_itse_pose.png' in figs and 'J_vs_perturbation.v_amp.png' in figs
    assert 'heatmap_dynamics.k_v_strategy.horizon.png' in figs
    assert 'ETA' in proc.stderr  # the progress bar


def test_dask_cluster_gives_the_local_results(slow_spec, slow_local, cluster, tmp_path):
    address, _ = cluster
    out = tmp_path / 'dask'
    proc = diffbot('study', slow_spec, '--out', out, '--scheduler', address, '--no-figures')
    assert proc.returncode == 0, proc.stderr
    assert 'dask scheduler' in proc.stdout
    assert (out / 'samples.csv').read_bytes() == (slow_local / 'samples.csv').read_bytes()


def _wait_for_parts(out, n, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        parts = list((out / 'parts').glob('chunk_*.csv')) if (out / 'parts').exists() else []
        if len(parts) >= n:
            return len(parts)
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise TimeoutError('no chunk was written')


def test_resume_after_a_kill_gives_the_same_samples(slow_spec, slow_local, tmp_path):
    out = tmp_path / 'killed'
    proc = start('study', slow_spec, '--out', out, '--no-figures')
    done = _wait_for_parts(out, 2, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert done < 30 and not (out / 'samples.csv').exists()  # killed mid-way
    again = diffbot('study', slow_spec, '--out', out, '--no-figures')
    assert again.returncode == 2 and '--resume' in again.stderr  # it will not overwrite
    resumed = diffbot('study', slow_spec, '--out', out, '--resume', '--no-figures')
    assert resumed.returncode == 0, resumed.stderr
    assert (out / 'samples.csv').read_bytes() == (slow_local / 'samples.csv').read_bytes()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['timing']['resumed_chunks'] >= done


def test_a_killed_worker_is_replaced_and_the_study_completes(slow_spec, slow_local, cluster, tmp_path):
    address, client = cluster
    pids = client.run(os.getpid)
    out = tmp_path / 'worker_killed'
    proc = start('study', slow_spec, '--out', out, '--scheduler', address, '--no-figures')
    done = _wait_for_parts(out, 1, proc)
    victim = sorted(pids.values())[0]
    os.kill(victim, signal.SIGKILL)
    assert done < 30 and proc.poll() is None  # the worker died mid-study
    stdout, stderr = proc.communicate(timeout=240)
    assert proc.returncode == 0, stderr
    assert (out / 'samples.csv').read_bytes() == (slow_local / 'samples.csv').read_bytes()
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it
    assert victim not in client.run(os.getpid).values()


BAD = {
    'unknown parameter': ('vary: {plant.masss: {uniform: [0.9, 1.1]}}', "'vary.plant.masss'"),
    'bad distribution': ('vary: {plant.mass_scale: {gauss: [1, 0.1]}}', "'vary.plant.mass_scale'"),
    'out of range': ('vary: {plant.mass_scale: {uniform: [0.0, 1.1]}}', "'vary.plant.mass_scale.uniform'"),
    'samples < 1': ('samples: 0', "'samples'"),
    'unknown combo': ('combos: [{strategy: pursuit, controller: fosmc}]', "'combos[0].strategy'"),
    'unknown controller': ('combos: [{strategy: reference, controller: pid}]', "'combos[0].controller'"),
}


@pytest.mark.parametrize('case', BAD)
def test_bad_spec_exits_2_with_one_line_naming_the_key(tmp_path, case):
    line, key = BAD[case]
    good = {'base': f'base: {PAPER}', 'combos': 'combos: [{strategy: reference, controller: fosmc}]',
            'samples': 'samples: 3'}
    top = line.split(':', 1)[0]
    body = '\n'.join([v for k, v in good.items() if k != top] + [line]) + '\n'
    proc = diffbot('study', write(tmp_path, 'bad.yaml', body), '--out', tmp_path / 'o')
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and 'Traceback' not in proc.stderr, proc.stderr
    assert not (tmp_path / 'o').exists()
