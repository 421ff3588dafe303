"""The package installs by the ecosystem's routes: colcon (ros2 run), pip (a venv), rosdep keys.

- a real `colcon build` (colcon from PyPI, as on a ROS 2 Jazzy install) gives the
  `lib/<pkg>/<exe>` layout, the ament index marker and share/, and the sourced install
  runs the way `ros2 run` finds it;
- `pip install .` alone into a fresh venv gives a working install (runtime dependencies
  from setup.py, ROS wheels included);
- requirements.txt pins the tested set inside setup.py's ranges, test-only packages stay
  in requirements-test.txt, and every module the package imports is declared, in
  setup.py for pip and in package.xml for rosdep (optional imports, inside
  ``try: ... except ImportError``, aside).
"""
import ast
import importlib.metadata as metadata
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

REPO = Path(__file__).resolve().parents[2]
PKG = 'diffbot_interception'
EXECUTABLES = ('bringup', 'diffbot', 'reference_node', 'error_transform_node', 'controller_node',
               'plant_node', 'recorder_node', 'mcap_replay', 'excite_node', 'foxglove_live',
               'follow_path_node')
SHARE_FILES = ('package.xml', 'config/paper_circle.yaml', 'config/foxglove/diffbot.json')
#: rosdep keys (ros/rosdistro rosdep/python.yaml) of the non-ROS Python modules we import;
#: None: no key exists, the package says so in an XML comment and pip installs it.
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'numba': 'python3-numba', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'mcap': None, 'distributed': None,
               'foxglove': None}
TEST_ROSDEP_KEYS = {'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
                    'psutil': 'python3-psutil', 'mcap_ros2': 'mcap-ros2-support',
                    'rosbags': 'python3-rosbags-pip'}
UNREACHABLE = ('NewConnectionError', 'Failed to establish a new connection', 'Network is unreachable',
               'Temporary failure in name resolution', 'ConnectTimeoutError', 'ProxyError')


def _copy_source(dest: Path) -> Path:
    shutil.copytree(REPO, dest, ignore=shutil.ignore_patterns(
        '.venv', 'runs', '.git', 'build', 'install', 'log', '*.egg-info', '__pycache__'))
    return dest


def _clean_env(**extra) -> dict:
    """The environment without anything that points at this checkout or its venv."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'VIRTUAL_ENV')}
    return dict(env, **extra)


def _run(args, **kw):
    return subprocess.run(args, capture_output=True, text=True, timeout=kw.pop('timeout', 120),
                          stdin=subprocess.DEVNULL, **kw)


# -- colcon ----------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def colcon_ws(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    _copy_source(ws / 'src' / PKG)
    env = _clean_env(COLCON_HOME=str(ws / 'colcon_home'))
    proc = _run([sys.executable, '-m', 'colcon', '--log-base', 'log', 'build', '--base-paths',
                 'src', '--build-base', 'build', '--install-base', 'install'], cwd=ws, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert f'Finished <<< {PKG}' in proc.stdout
    # what `source install/setup.sh` gives a shell (and so `ros2 run`)
    sourced = _run(['sh', '-c', '. ./install/setup.sh && env -0'], cwd=ws, env=env)
    assert sourced.returncode == 0, sourced.stderr
    env = dict(line.split('=', 1) for line in sourced.stdout.split('\0') if '=' in line)
    return ws / 'install' / PKG, env


def test_colcon_build_gives_the_ros2_run_layout(colcon_ws):
    prefix, _ = colcon_ws
    for exe in EXECUTABLES:
        assert os.access(prefix / 'lib' / PKG / exe, os.X_OK), exe
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).exists()
    for name in SHARE_FILES:
        assert (prefix / 'share' / PKG / name).exists(), name


def test_sourced_colcon_install_runs_as_ros2_run_finds_it(colcon_ws, tmp_path):
    prefix, env = colcon_ws
    code = ('from ament_index_python.packages import get_package_prefix\n'
            'import diffbot_interception\n'
            'from diffbot_interception.core.params import default_config_path as default_config\n'
            f'print(get_package_prefix("{PKG}"), diffbot_interception.__file__, default_config())')
    out = _run([sys.executable, '-c', code], cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    found, module, config = out.stdout.split()
    assert Path(found) == prefix and Path(module).is_relative_to(prefix)
    assert Path(config) == prefix / 'share' / PKG / 'config' / 'paper_circle.yaml'
    for exe, text in (('bringup', '--no-plant'), ('diffbot', 'simulate')):
        run = _run([str(Path(found) / 'lib' / PKG / exe), '--help'], cwd=tmp_path, env=env)
        assert run.returncode == 0 and text in run.stdout, run.stderr


# -- pip install . ---------------------------------------------------------------------------

@pytest.fixture(scope='module')
def pip_venv(tmp_path_factory):
    """`pip install <source>` into a fresh venv, nothing else: what a pip user does."""
    root = tmp_path_factory.mktemp('pip_install')
    src = _copy_source(root / 'src')
    venv = root / 'venv'
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', str(venv)], check=True)
    proc = _run([sys.executable, '-m', 'pip', '--python', str(venv / 'bin' / 'python'), 'install',
                 '-q', '--disable-pip-version-check', str(src)], env=_clean_env(), timeout=600)
    if proc.returncode != 0 and any(s in proc.stderr for s in UNREACHABLE):
        pytest.skip(f'the package registry is unreachable: {proc.stderr.strip().splitlines()[-1]}')
    assert proc.returncode == 0, proc.stderr[-3000:]
    return venv


def test_pip_install_gives_working_executables(pip_venv, tmp_path):
    for exe in EXECUTABLES:
        assert os.access(pip_venv / 'bin' / exe, os.X_OK), exe
    for exe, text in (('bringup', '--no-plant'), ('diffbot', 'simulate')):
        run = _run([str(pip_venv / 'bin' / exe), '--help'], cwd=tmp_path, env=_clean_env())
        assert run.returncode == 0 and text in run.stdout, run.stderr
    config = pip_venv / 'share' / PKG / 'config' / 'paper_circle.yaml'
    # numba's cache is keyed by the source files' paths, so a fresh install would compile every
    # kernel again (50 s here): the installed files run as plain Python instead (numba's own
    # switch; numba is still imported). The compiled kernels are tested from the editable
    # install, against these same functions, by test_core_contract.
    sim = _run([str(pip_venv / 'bin' / 'diffbot'), 'simulate', '--config', str(config),
                '--strategy', 'interception', '--controller', 'fosmc', '--duration', '0.2',
                '--no-figures', '--out', str(tmp_path / 'sim')], cwd=tmp_path,
               env=_clean_env(NUMBA_DISABLE_JIT='1'), timeout=300)
    assert sim.returncode == 0, sim.stderr[-3000:]
    assert (tmp_path / 'sim' / 'metrics.json').exists()


def test_pip_install_imports_every_module_and_ships_share(pip_venv, tmp_path):
    code = ('import importlib, pkgutil, diffbot_interception as p\n'
            'for m in pkgutil.walk_packages(p.__path__, p.__name__ + "."):\n'
            '    importlib.import_module(m.name)\n'
            'print(p.__file__)')
    out = _run([str(pip_venv / 'bin' / 'python'), '-c', code], cwd=tmp_path, env=_clean_env())
    assert out.returncode == 0, out.stderr[-3000:]
    assert Path(out.stdout.strip()).is_relative_to(pip_venv), 'imported from outside the venv'
    for name in SHARE_FILES:
        assert (pip_venv / 'share' / PKG / name).exists(), name
    assert (pip_venv / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).exists()


def test_pip_installed_bringup_finds_its_default_config(pip_venv, tmp_path):
    code = 'from diffbot_interception.core.params import default_config_path as f; print(f())'
    out = _run([str(pip_venv / 'bin' / 'python'), '-c', code], cwd=tmp_path, env=_clean_env())
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()) == pip_venv / 'share' / PKG / 'config' / 'paper_circle.yaml'


def test_pip_install_e_puts_the_executables_on_the_venv_path():
    bindir = Path(sys.executable).parent
    for exe in EXECUTABLES:
        assert (bindir / exe).exists(), f'{exe} is not in {bindir}: run make (pip install -e .)'
    out = _run([str(bindir / 'bringup'), '--help'], timeout=60)
    assert out.returncode == 0 and '--no-plant' in out.stdout


# -- declared dependencies -------------------------------------------------------------------

def _install_requires():
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == 'INSTALL_REQUIRES':
            return [Requirement(r) for r in ast.literal_eval(node.value)]
    raise AssertionError('setup.py has no INSTALL_REQUIRES')


def _pins(name):
    lines = (REPO / name).read_text().splitlines()
    reqs = [Requirement(line.split('#')[0]) for line in lines if line.split('#')[0].strip()]
    assert all(len(r.specifier) == 1 and next(iter(r.specifier)).operator == '==' for r in reqs)
    return {canonicalize_name(r.name): r for r in reqs}


def _closure(reqs):
    """Canonical names of the distributions ``reqs`` pull in, installed here, with extras."""
    seen, todo = set(), [(r, '') for r in reqs]
    while todo:
        req, extra = todo.pop()
        if req.marker and not req.marker.evaluate({'extra': extra}):
            continue
        name = canonicalize_name(req.name)
        if name in seen:
            continue
        seen.add(name)
        for sub in metadata.requires(req.name) or []:
            todo += [(Requirement(sub), e) for e in (req.extras or {''})]
    return seen


def test_requirements_pin_the_tested_set_inside_setup_py_ranges():
    declared, runtime, test = _install_requires(), _pins('requirements.txt'), _pins('requirements-test.txt')
    assert not set(runtime) & set(test), 'a package is pinned as runtime and as test-only'
    for req in declared:
        pin = runtime.get(canonicalize_name(req.name))
        assert pin is not None, f'{req.name}: in setup.py, not pinned in requirements.txt'
        assert pin.extras == req.extras and req.specifier.contains(next(iter(pin.specifier)).version), \
            f'requirements.txt pins {pin}, outside setup.py {req}'
    pulled = _closure(declared)
    for name in runtime:
        assert name in pulled, f'{name} is pinned in requirements.txt but no runtime dependency needs it'
    assert not set(test) & pulled, f'test-only packages in the runtime set: {set(test) & pulled}'


def _optional_imports(tree):
    """Import nodes inside ``try: ... except ImportError`` (optional by construction)."""
    optional = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                isinstance(h.type, ast.Name) and h.type.id in ('ImportError', 'ModuleNotFoundError')
                for h in node.handlers):
            optional |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return optional


#: test code inside the package: the graph harness, not shipped (setup.py), test-only imports
HARNESS = f'{PKG}/testing'


def _sources(d):
    """The .py files under ``d``; the package's without the harness."""
    paths = (REPO / d).rglob('*.py')
    if d == PKG:
        return [p for p in paths if not p.is_relative_to(REPO / HARNESS)]
    return list(paths)


def _third_party_imports(*dirs):
    """Top-level modules imported (not optionally) by the .py files under ``dirs``."""
    local = {p.stem for d in dirs for p in _sources(d)} | {PKG}
    found = set()
    for d in dirs:
        for path in _sources(d):
            tree = ast.parse(path.read_text())
            optional = _optional_imports(tree)
            for node in ast.walk(tree):
                if id(node) in optional:
                    continue
                if isinstance(node, ast.Import):
                    found |= {a.name.split('.')[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    found.add(node.module.split('.')[0])
    return found - set(sys.stdlib_module_names) - local - {'__future__'}


def _package_xml():
    text = (REPO / 'package.xml').read_text()
    root = ET.fromstring(text)
    deps = lambda tag: {e.text.strip() for e in root.iter(tag)}  # noqa: E731
    return text, deps('exec_depend') | deps('depend'), deps('test_depend') | deps('depend')


def _is_ros_package(module):
    return (Path(sys.prefix) / 'share' / module / 'package.xml').exists()


def test_every_imported_module_is_a_declared_dependency():
    text, exec_deps, test_deps = _package_xml()
    provided = {m: {canonicalize_name(d) for d in ds}
                for m, ds in metadata.packages_distributions().items()}
    runtime_dists = _closure(_install_requires())
    test_dists = _closure(list(_pins('requirements-test.txt').values()))
    for module in sorted(_third_party_imports(PKG)):
        assert provided.get(module, set()) & runtime_dists, f'{module}: no install_requires provides it'
        key = module if _is_ros_package(module) else ROSDEP_KEYS.get(module, f'<no key for {module}>')
        if key is None:
            assert f'pip: {module} ' in text, f'{module}: package.xml must say it comes from pip'
        else:
            assert key in exec_deps, f'{module}: package.xml lacks <exec_depend>{key}</exec_depend>'
    for module in sorted(_third_party_imports('test', 'benchmarks', HARNESS)
                         - _third_party_imports(PKG)):
        if provided.get(module, set()) & runtime_dists:
            continue  # e.g. rclpy, numpy used directly by tests
        assert provided.get(module, set()) & test_dists, f'{module}: not in requirements-test.txt'
        assert TEST_ROSDEP_KEYS.get(module) in test_deps, f'{module}: package.xml lacks a test_depend'
