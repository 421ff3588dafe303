"""Paper-style figures from plain arrays: synthetic runs, non-uniform time, no leaks."""
import json
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

from diffbot_interception.plots import RunSeries, series_from_sim, write_figures
from diffbot_interception.tools.results import format_table, read_metrics, write_metrics

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def synthetic_run(label, t, decay=3.0, spike=False, torque=True):
    """A robot converging onto a unit-speed circle of radius 4 [m]."""
    ref = np.column_stack([4 * np.cos(t / 4), 4 * np.sin(t / 4), t / 4 + math.pi / 2])
    err = np.exp(-decay * t)[:, None] * np.array([2.0, 2.0, -1.0])
    pose = ref - err
    cmd = np.column_stack([1 + err[:, 0], 0.25 + 3 * np.sin(20 * t) * np.exp(-t)])
    if spike:
        cmd[len(t) // 10, 1] = 500.0  # a singular spike the y-range must not follow
    tq = np.column_stack([np.sin(t), np.cos(t)]) if torque else None
    return RunSeries(label, t, pose, ref, err, cmd, tq)


def _spy_on_savefig(monkeypatch):
    """{file name: (y-limits of each axes, legend texts)} of every figure saved."""
    seen = {}
    save = Figure.savefig

    def spy(fig, fname, *args, **kwargs):
        texts = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
        seen[Path(fname).name] = ([ax.get_ylim() for ax in fig.axes], texts)
        return save(fig, fname, *args, **kwargs)
    monkeypatch.setattr(Figure, 'savefig', spy)
    return seen


def test_write_figures_uniform_and_nonuniform(tmp_path, monkeypatch):
    rng = np.random.default_rng(0)
    t_uniform = np.linspace(0.0, 6.0, 601)
    t_jitter = np.sort(np.concatenate([[0.0], rng.uniform(0.0, 5.0, 300)]))  # like a bag
    runs = [synthetic_run(r'$\theta_r$ + FOSMC', t_uniform, spike=True),
            synthetic_run('bag run', t_jitter, decay=1.5, torque=False)]
    seen = _spy_on_savefig(monkeypatch)
    before = plt.get_fignums()
    paths = write_figures(runs, tmp_path / 'figs', perturb_window=(3.0, 4.0), title='test',
                          eps_c=0.05)
    assert plt.get_fignums() == before
    assert [p.name for p in paths] == ['fig6_xy.png', 'fig7_posture_error.png',
                                       'fig8_posture_error_zoom.png',
                                       'fig9_velocity_commands.png', 'fig_torques.png']
    for p in paths:
        data = p.read_bytes()
        assert p.exists() and len(data) > 1000 and data.startswith(PNG_MAGIC)
    # Figure 9: the omega_c row (axes 2, 3) does not follow the 500 rad/s spike but covers
    # the rest of both runs' samples; the legend gives the spike's peak
    limits, legend = seen['fig9_velocity_commands.png']
    w = np.concatenate([np.delete(runs[0].cmd[:, 1], len(t_uniform) // 10), runs[1].cmd[:, 1]])
    for lo, hi in limits[2:]:
        assert hi < 10.0 and lo <= np.percentile(w, 1) and hi >= np.percentile(w, 99), (lo, hi)
    assert any('peak 500' in text for text in legend), legend
    v = np.concatenate([runs[0].cmd[:, 0], runs[1].cmd[:, 0]])  # no spike: the whole range
    for lo, hi in limits[:2]:
        assert lo <= v.min() and hi >= v.max() * 0.99, (lo, hi, v.min(), v.max())


def test_without_torques_or_window(tmp_path):
    runs = [synthetic_run('a', np.linspace(0, 2, 201), torque=False)]
    paths = write_figures(runs, tmp_path, perturb_window=None)
    assert len(paths) == 4 and all(p.exists() for p in paths)


def test_runseries_checks_shapes():
    t = np.linspace(0, 1, 11)
    with pytest.raises(ValueError, match='cmd'):
        RunSeries('x', t, np.zeros((11, 3)), np.zeros((11, 3)), np.zeros((11, 3)),
                  np.zeros((10, 2)))
    with pytest.raises(ValueError):
        write_figures([], '/tmp/unused')


def test_series_from_sim_shapes():
    class Fake:
        t = np.linspace(0, 1, 5)
        ref = np.ones((5, 5))
        state = np.zeros((2, 5, 5))
        err = np.zeros((2, 5, 3))
        cmd = np.zeros((2, 5, 2))
        torque = np.ones((2, 5, 2))

        @staticmethod
        def reference(i):  # the reference run i tracked (SimResult.reference)
            return Fake.ref
    s = series_from_sim(Fake, 1, 'run 1')
    assert s.pose.shape == (5, 3) and s.ref.shape == (5, 3) and s.torque.shape == (5, 2)
    assert np.isnan(s.torque[-1]).all() and (s.torque[:-1] == 1).all()


def test_metrics_roundtrip_and_table(tmp_path):
    run = {'strategy': 'interception', 'controller': 'fosmc', 'perturbed': np.bool_(True),
           'J_itse_own': np.float64(0.0588), 'J_itse_pose': math.nan, 'T_c': math.inf,
           'peak_error': {'during': {'x_e': 0.1, 'y_e': 0.2, 'theta_e': 0.3}},
           'control_effort': {'v_peak': np.float32(4.5), 'w_peak': 2.0},
           'guard_activations': np.int64(3), 'cmd': np.arange(3)}
    path = write_metrics(tmp_path / 'm' / 'metrics.json', [run], tool='test')
    raw = json.loads(path.read_text())
    assert raw['tool'] == 'test' and raw['runs'][0]['J_itse_pose'] is None
    assert raw['runs'][0]['T_c'] is None and raw['runs'][0]['cmd'] == [0, 1, 2]
    assert read_metrics(path)['runs'][0]['guard_activations'] == 3
    table = format_table(read_metrics(path)['runs'])
    row = table.splitlines()[2]
    assert row.startswith('interception') and '0.0588' in row and ' 3' in row and ' - ' in row
    assert len(format_table([{}], note=False).splitlines()) == 3
    assert '-' in format_table([{}], note=False).splitlines()[2]
