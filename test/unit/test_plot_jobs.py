"""plot_jobs.save_figures: two processes write the very files one writes; a child's failure is
an error naming its figures; another thread running means a serial draw (no fork)."""
import threading

import numpy as np
import pytest

from diffbot_interception import plot_jobs
from diffbot_interception.plots import RunSeries, write_figures


@pytest.fixture
def forking(monkeypatch):
    """Fork although the suite runs a thread of its own (a server that draws nothing)."""
    monkeypatch.setattr(plot_jobs.threading, 'active_count', lambda: 1)
    forks = []
    real = plot_jobs.os.fork

    def fork():
        forks.append(1)
        return real()
    monkeypatch.setattr(plot_jobs.os, 'fork', fork)
    return forks


def _makers(fail=None):
    from matplotlib.figure import Figure

    def figure(k):
        def make():
            if k == fail:
                raise ValueError(f'figure {k} cannot be drawn')
            fig = Figure(figsize=(2, 2))
            fig.add_subplot().plot(np.arange(10) ** (k % 3 + 1))
            return fig
        return make
    return {f'f{k}.png': figure(k) for k in range(5)}


def test_two_jobs_write_the_files_one_job_writes(tmp_path, forking):
    one, two = tmp_path / 'one', tmp_path / 'two'
    one.mkdir()
    two.mkdir()
    serial = plot_jobs.save_figures(_makers(), one, 60, jobs=1)
    forked = plot_jobs.save_figures(_makers(), two, 60, jobs=2)
    assert forking == [1]
    assert [p.name for p in serial] == [p.name for p in forked] == [f'f{k}.png' for k in range(5)]
    for a, b in zip(serial, forked):
        assert a.read_bytes() == b.read_bytes()


def test_write_figures_in_two_processes_equals_serial(tmp_path, forking):
    t = np.linspace(0.0, 10.0, 501)
    run = RunSeries('run', t, np.c_[np.cos(t), np.sin(t), t], np.c_[np.cos(t), np.sin(t), t + 0.1],
                    np.c_[0.1 * np.exp(-t), 0.05 * np.exp(-t), 0.01 * t], np.c_[t, -t],
                    np.c_[np.sin(t), np.cos(t)])
    serial = write_figures([run], tmp_path / 'a', (3.0, 4.0), 'x', jobs=1)
    forked = write_figures([run], tmp_path / 'b', (3.0, 4.0), 'x', jobs=2)
    assert len(serial) == 5 and forking == [1]
    assert [p.read_bytes() for p in serial] == [p.read_bytes() for p in forked]


def test_a_figure_the_child_cannot_draw_is_an_error_naming_it(tmp_path, forking):
    with pytest.raises(RuntimeError, match='f1.png, f3.png'):
        plot_jobs.save_figures(_makers(fail=3), tmp_path, 60, jobs=2)
    assert {p.name for p in tmp_path.iterdir()} >= {'f0.png', 'f2.png', 'f4.png'}


def test_another_thread_running_means_a_serial_draw(tmp_path, monkeypatch):
    stop = threading.Event()  # the suite may run a thread already: one more, to be sure
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not plot_jobs.can_fork()
        monkeypatch.setattr(plot_jobs.os, 'fork', lambda: pytest.fail('forked beside a thread'))
        paths = plot_jobs.save_figures(_makers(), tmp_path, 60, jobs=2)
        assert all(p.exists() for p in paths)
    finally:
        stop.set()
        other.join()
