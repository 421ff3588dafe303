"""config/real_robot.yaml: what it promises (issue 10 item 5), checked offline.

Its gains must be what our own ``diffbot tune`` finds with the command in its header
(a real subprocess of the CLI), and they must work at its 50 Hz within its limits.
"""
import math
import re
import shlex
import subprocess
import sys

import numpy as np
import pytest

from diffbot_interception.core.metrics import run_metrics
from diffbot_interception.core.params import load_config
from diffbot_interception.core.simulate import simulate


@pytest.fixture(scope='module')
def profile(repo_root):
    return repo_root / 'config' / 'real_robot.yaml'


def test_profile_is_realtime_50_hz_small_circle_with_limits(profile):
    cfg = load_config(profile)
    assert cfg.ros.mode == 'realtime' and cfg.scenario.dt_control == pytest.approx(0.02)
    assert cfg.scenario.trajectory == 'circle' and cfg.scenario.v_d == pytest.approx(0.3)
    assert cfg.scenario.v_d / cfg.scenario.w_d == pytest.approx(0.5)  # a 1 m circle
    lim = cfg.limits
    assert (lim.v_max, lim.w_max, lim.a_max, lim.alpha_max) == (0.5, 2.0, 1.0, 4.0)


def _sim(cfg):
    s = simulate(cfg)
    m = run_metrics(s.t, s.err[0], s.theta_e_pose[0], s.cmd[0], cfg, s.guard_activations[0])
    return s, m


def test_profile_gains_track_within_the_limits_and_the_papers_do_not(profile, paper_yaml):
    cfg = load_config(profile)
    s, m = _sim(cfg)
    assert m['T_c'] is not None and m['T_c'] < 3.0, m['T_c']
    assert np.abs(s.cmd[0, :, 0]).max() <= 0.5 + 1e-12 and np.abs(s.cmd[0, :, 1]).max() <= 2.0 + 1e-12
    assert np.abs(np.diff(s.cmd[0, :, 0])).max() <= 1.0 * 0.02 + 1e-12
    paper = load_config(paper_yaml).fosmc.gains_interception
    _, pm = _sim(cfg.replace(**{'fosmc.gains.interception': list(paper), 'strategy.horizon': 0.3}))
    assert not math.isfinite(pm['J_itse_own']) or pm['J_itse_own'] > 100 * m['J_itse_own']


def test_profile_gains_are_what_diffbot_tune_gives(profile, tmp_path, repo_root):
    text = profile.read_text()
    command = ' '.join(line.lstrip('#').strip().rstrip('\\').strip() for line in
                       text.split('diffbot tune', 1)[1].splitlines()[:2])
    args = shlex.split(command)
    out = tmp_path / 'tuned.yaml'
    proc = subprocess.run([sys.executable, '-m', 'diffbot_interception.tools.cli', 'tune', *args,
                           '--out', str(out)], capture_output=True, text=True, timeout=300,
                          cwd=repo_root)
    assert proc.returncode == 0, proc.stderr
    tuned, ours = load_config(out), load_config(profile)
    _, m_tuned = _sim(tuned)
    _, m_ours = _sim(ours)
    assert m_ours['J_itse_own'] == pytest.approx(m_tuned['J_itse_own'], rel=1e-3)
    header = re.search(r'J_ITSE ([0-9.]+)', text)
    assert header and float(header.group(1)) == pytest.approx(m_ours['J_itse_own'], abs=5e-5)
