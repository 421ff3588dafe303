"""The recorder against real disks and bag splitting in the lockstep graph.

Full disk: two recorders beside a bringup graph, each writing into a 1 MiB tmpfs of
its own: one with no free-space floor runs the disk full (ENOSPC), one stops at its
floor. The graph must finish every step; the first bag reads back after
``diffbot bag-repair``, the second without. Splitting: bringup with
``--set recorder.max_bag_size`` gives a bag of several complete files that the report
reads as one. Bags are read with mcap_ros2. Domain IDs 75-79 belong to this file.
"""
import json
import re
import subprocess
import sys

import pytest
import yaml
from mcap_ros2.reader import read_ros2_messages
from test_recorder_graph import recorder_args, stop

from diffbot_interception.bag.reader import has_summary
from diffbot_interception.bag.space import free_bytes
from diffbot_interception.core.metrics import run_metrics
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate
from diffbot_interception.testing.rosgraph import next_domain, node_log, run_bringup
from diffbot_interception.tools.bag_metrics import report_bag


def odom_steps(files):
    """Control steps (stamp / 1 ms) of the /odom messages of MCAP files, in file order."""
    steps = []
    for path in files:
        for m in read_ros2_messages(str(path), topics=['/odom']):
            stamp = m.ros_msg.header.stamp
            steps.append(round((stamp.sec * 10**9 + stamp.nanosec) / 1e6))
    return steps


def consecutive(steps):
    """Steps 0, 1, 2, ... in order, each at least once (the plant may re-send one)."""
    return steps == sorted(steps) and sorted(set(steps)) == list(range(len(set(steps))))


def metadata(bag):
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_full_disk_and_free_space_floor_leave_the_lockstep_graph_running(spawn, tmpfs, tmp_path):
    domain = next_domain()
    full, floor = tmpfs('1m'), tmpfs('1m')
    uncompressed = 'recorder.compression:=none'  # ~2 MB per simulated second: fills 1 MiB
    rec_full = spawn('rec_full', recorder_args(full / 'bag', uncompressed,
                                               'recorder.min_free_space:=0'), domain)
    rec_floor = spawn('rec_floor', recorder_args(floor / 'bag', uncompressed,
                                                 'recorder.min_free_space:=600000'), domain)
    out = tmp_path / 'run'
    # as processes: the composed graph steps at ~2,300/s, faster than a recorder in another
    # process can keep up with beyond the publishers' 100-message history (lockstep waits
    # for the controller, not for recorders), so standalone recorders miss steps there
    proc = run_bringup(out, '--processes', '--no-record', '--duration', '1.5', '--set',
                       'ros.wait_for_subscribers=2', domain=domain)  # the plant waits for both
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert 'wheel_states=1500' in node_log(out, 'plant').read_text()  # every step ran
    assert rec_full.poll() is None and rec_floor.poll() is None, 'a recorder died'
    assert stop(rec_full) == 0 and stop(rec_floor) == 0

    log = rec_full.log_path.read_text()
    assert log.count('cannot write bag') == 1 and 'No space left on device' in log, log
    assert 'Traceback' not in log
    rep = subprocess.run([sys.executable, '-m', 'diffbot_interception.tools.cli', 'bag-repair',
                          str(full / 'bag')], capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0, rep.stderr
    steps = odom_steps([full / 'bag' / 'bag_0.mcap'])  # a re-sent step repeats its odom
    assert 100 < len(steps) < 1500 and consecutive(steps), 'a step is missing'
    total = sum(1 for _ in read_ros2_messages(str(full / 'bag' / 'bag_0.mcap')))
    assert metadata(full / 'bag')['message_count'] == total
    runs = report_bag(full / 'bag', load_config(out / 'params.yaml'), tmp_path / 'report',
                      figures=False)
    assert any(w.startswith('the bag ends') for w in runs[0]['warnings']), runs[0]['warnings']

    log = rec_floor.log_path.read_text()
    assert log.count('recording stopped') == 1 and 'recorder.min_free_space' in log, log
    path = floor / 'bag' / 'bag_0.mcap'
    assert has_summary(str(path)) and (floor / 'bag' / 'metadata.yaml').exists()  # no repair
    steps = odom_steps([path])
    assert 50 < len(steps) < 1500 and consecutive(steps)
    assert free_bytes(floor) > 500_000


def test_bringup_splits_the_bag_and_the_report_reads_it_whole(tmp_path):
    domain = next_domain()
    out = tmp_path / 'run'
    proc = run_bringup(out, '--duration', '1', '--strategy', 'reference', '--set',
                       'recorder.max_bag_size=100000', domain=domain)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    bag = out / 'bag'
    info = metadata(bag)
    files = info['relative_file_paths']
    assert len(files) >= 3 and files == [f'bag_{i}.mcap' for i in range(len(files))]
    assert [f['path'] for f in info['files']] == files
    assert all(has_summary(str(bag / f)) for f in files)  # each file a complete MCAP
    cfg = load_config(out / 'params.yaml')
    assert cfg.recorder.max_bag_size == 100000
    sim = simulate(cfg)
    steps = odom_steps([bag / f for f in files])
    published = re.search(r'odom=(\d+)', node_log(out, 'plant').read_text())
    assert len(steps) == int(published.group(1)), 'a message lost or doubled by a split'
    assert consecutive(steps) and len(set(steps)) == len(sim.t)
    offline = run_metrics(sim.t, sim.err[0], sim.theta_e_pose[0], sim.cmd[0], cfg,
                          sim.guard_activations[0])
    graph = json.loads((out / 'metrics.json').read_text())['runs'][0]
    for key in ('J_itse_own', 'J_itse_pose', 'T_c'):
        assert graph[key] == pytest.approx(offline[key], rel=1e-9, abs=1e-12), key
    assert graph['warnings'] == []  # the bag covers the whole scenario
