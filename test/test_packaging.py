"""Both install layouts: colcon's `setup.py install` (ros2 run) and pip's wheel (venv PATH)."""
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ('bringup', 'diffbot', 'reference_node', 'error_transform_node', 'controller_node',
               'plant_node', 'recorder_node', 'mcap_replay', 'excite_node')


def test_colcon_style_install_gives_the_ros2_run_layout(tmp_path):
    src = tmp_path / 'src'
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns('.venv', 'runs', '.git', 'build',
                                                            '*.egg-info', '__pycache__'))
    (tmp_path / 'build').mkdir()
    prefix = tmp_path / 'install'
    proc = subprocess.run(
        [sys.executable, 'setup.py', '-q', 'egg_info', '--egg-base', str(tmp_path / 'build'),
         'build', '--build-base', str(tmp_path / 'build'), 'install', '--prefix', str(prefix),
         '--record', str(tmp_path / 'record.txt'), '--single-version-externally-managed'],
        cwd=src, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for exe in EXECUTABLES:
        assert (prefix / 'lib' / 'diffbot_interception' / exe).exists(), exe
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'diffbot_interception').exists()
    assert (prefix / 'share' / 'diffbot_interception' / 'config' / 'paper_circle.yaml').exists()
    assert (prefix / 'share' / 'diffbot_interception' / 'package.xml').exists()


def test_pip_install_puts_the_executables_on_the_venv_path():
    bindir = Path(sys.executable).parent
    for exe in EXECUTABLES:
        assert (bindir / exe).exists(), f'{exe} is not in {bindir}: run make (pip install -e .)'
    out = subprocess.run([str(bindir / 'bringup'), '--help'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and '--no-plant' in out.stdout
