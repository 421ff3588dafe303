"""``make test``'s runner (diffbot_interception/testing/passes.py): what each pass runs."""
import os
import subprocess
import sys

from diffbot_interception.testing import passes


def test_the_two_passes_split_the_suite_by_the_serial_marker():
    cmds = passes.commands(3, ['-x'])
    serial, parallel = cmds['serial'], cmds['parallel']
    for argv in (serial, parallel):
        assert argv[:3] == [sys.executable, '-m', 'pytest'] and argv[-1] == 'test'
        assert '-x' in argv and passes.DURATIONS in argv
    assert serial[serial.index('-m', 3) + 1] == 'serial' and '-n' not in serial
    assert parallel[parallel.index('-m', 3) + 1] == 'not serial'
    assert parallel[parallel.index('-n') + 1] == '3' and 'loadgroup' in parallel


def test_the_parallel_pass_runs_at_the_lower_priority():
    """The niceness is applied in the child (and inherited by what it starts)."""
    out = subprocess.run([sys.executable, '-c', 'import os; print(os.nice(0))'],
                         preexec_fn=passes._lower(5), capture_output=True, text=True, check=True)
    assert int(out.stdout) == os.nice(0) + 5


def test_bad_options_are_refused(capsys):
    import pytest
    with pytest.raises(SystemExit) as exc:
        passes.main(['--nice', '25'])
    assert exc.value.code == 2 and '--nice' in capsys.readouterr().err


def test_one_after_another_runs_the_parallel_pass_first_and_reports_both(monkeypatch, capsys):
    ran = []
    monkeypatch.setattr(passes.subprocess, 'call', lambda argv: ran.append(argv) or len(ran) - 1)
    code = passes.one_after_another({'serial': ['s'], 'parallel': ['p']})
    assert ran == [['p'], ['s']] and code == 1  # the serial pass "failed" (exit 1)
    out = capsys.readouterr().out
    assert '== parallel pass: exit 0' in out and '== serial pass: exit 1' in out
    assert 'load average' in out
