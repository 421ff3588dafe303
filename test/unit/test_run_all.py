"""benchmarks/run_all.py: which modules make bench runs (a script without run() is left out,
said in one line, instead of an error entry among the figures)."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / 'benchmarks'))
import run_all  # noqa: E402


def test_has_run_reads_the_top_level_only(tmp_path):
    with_run = tmp_path / 'bench_a.py'
    with_run.write_text('def run():\n    return []\n')
    nested = tmp_path / 'bench_b.py'
    nested.write_text('class X:\n    def run(self):\n        pass\n\ndef main():\n    pass\n')
    assert run_all.has_run(with_run) and not run_all.has_run(nested)
    # the repository's own: the scripts with inputs of their own have no run()
    assert not run_all.has_run(ROOT / 'benchmarks' / 'bench_horizon_bound.py')
    assert run_all.has_run(ROOT / 'benchmarks' / 'bench_simulator.py')


def test_only_a_script_says_so_and_writes_no_error_entry(tmp_path):
    out = tmp_path / 'bench.json'
    proc = subprocess.run([sys.executable, str(ROOT / 'benchmarks' / 'run_all.py'), '--only',
                           'bench_skid_model', '--out', str(out)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'bench_skid_model.py: a script without run()' in proc.stdout

    names = [e['name'] for e in json.loads(out.read_text())]
    assert names == ['run_all.wall'], names
