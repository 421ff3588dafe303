"""Generate, compile and install an interface package with the ROS wheels' rosidl toolchain.

The steps and file names are those of ``rosidl_generate_interfaces`` (rosidl_cmake) and of
the wheels' own message packages (e.g. nav_msgs): the generators are called through their
Python functions with the same argument files CMake writes, so neither CMake, ament_cmake
nor ``rosidl generate`` (whose entry points the wheels register twice) is needed.  Used by
build_nav2_msgs.py.
"""
from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
import os
import shutil
import subprocess
import sysconfig
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

PKG = 'nav2_msgs'
VERSION = '1.3.13'   # nav2_msgs/package.xml on Nav2's jazzy branch (see interfaces/nav2_msgs/UPSTREAM)
INTERFACES = ('action/FollowPath.action', 'msg/SpeedLimit.msg')
#: interface packages the definitions use, directly or through an action's generated types
DEPS = ('builtin_interfaces', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'action_msgs',
        'unique_identifier_msgs', 'service_msgs')
TYPESUPPORTS = ('rosidl_typesupport_fastrtps_c', 'rosidl_typesupport_introspection_c')
GENERATOR_MODULES = ('rosidl_adapter', 'rosidl_generator_type_description', 'rosidl_generator_c',
                     'rosidl_typesupport_c', 'rosidl_typesupport_fastrtps_c',
                     'rosidl_typesupport_introspection_c', 'rosidl_generator_py', 'numpy')
GENERATOR_DISTS = tuple('ros-' + m.replace('_', '-') for m in GENERATOR_MODULES[:-1]) + (
    'ros-rosidl-runtime-c', 'ros-rosidl-parser', 'ros-rosidl-pycommon', 'numpy')
DIST = 'ros_nav2_msgs'   # the dist-info pip sees (pip list / pip uninstall ros-nav2-msgs)

PACKAGE_XML = f"""<?xml version="1.0"?>
<package format="3">
  <name>{PKG}</name>
  <version>{VERSION}</version>
  <description>Part of Nav2's nav2_msgs ({', '.join(INTERFACES)}), generated from Nav2 Jazzy's
    definitions by diffbot_interception's interfaces/build_nav2_msgs.py</description>
  <maintainer email="none@example.com">diffbot_interception developers</maintainer>
  <license>Apache-2.0</license>
  {''.join(f'<depend>{d}</depend>' for d in DEPS)}
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
"""


class BuildError(RuntimeError):
    """A generator or the compiler failed: ``str()`` is one line saying which, ``detail``
    the tool's own last lines of output."""

    def __init__(self, summary: str, detail: str = ''):
        super().__init__(summary)
        self.detail = detail


def python_include() -> Path:
    return Path(sysconfig.get_paths()['include'])


# -- generation ------------------------------------------------------------------------------

def _args_file(gen: Path, name: str, **kwargs) -> str:
    path = gen / f'{name}__arguments.json'
    path.write_text(json.dumps(kwargs, indent=1))
    return str(path)


def _visibility(share: Path, generator: str, out: Path) -> None:
    text = (share / generator / 'resource' / f'{generator}__visibility_control.h.in').read_text()
    text = text.replace('@PROJECT_NAME@', PKG).replace('@PROJECT_NAME_UPPER@', PKG.upper())
    (out / 'msg').mkdir(parents=True, exist_ok=True)
    (out / 'msg' / f'{generator}__visibility_control.h').write_text(text)


#: generator module, its function, extra arguments after the argument file; slowest first
GENERATORS = (
    ('rosidl_generator_py', 'generate_py', (['rosidl_typesupport_c', *TYPESUPPORTS],)),
    ('rosidl_typesupport_fastrtps_c', 'generate_typesupport_fastrtps_c', ()),
    ('rosidl_generator_c', 'generate_c', ()),
    ('rosidl_typesupport_introspection_c', 'generate_c', ()),
    ('rosidl_typesupport_c', 'generate_c', (list(TYPESUPPORTS),)),
)
#: generators whose output includes a visibility header made from their template
VISIBILITY = ('rosidl_generator_c', 'rosidl_typesupport_fastrtps_c',
              'rosidl_typesupport_introspection_c')


def _generate_one(module: str, func: str, args_file: str, extra: tuple) -> None:
    import importlib
    getattr(importlib.import_module(module), func)(args_file, *extra)


def _to_idl(source: Path, idl_dir: Path) -> list[Path]:
    from rosidl_adapter import convert_to_idl
    with contextlib.redirect_stdout(io.StringIO()):   # the adapter prints every file it reads
        return [convert_to_idl(source, PKG, Path(f), idl_dir).relative_to(idl_dir)
                for f in INTERFACES]


def generate(source: Path, gen: Path, prefix: Path, jobs: int = 1) -> None:
    """All generated sources of the package under ``gen``, one directory per generator (as
    rosidl_generate_interfaces lays them out); the generators run ``jobs`` at a time."""
    from rosidl_generator_type_description import generate_type_hash

    source, gen, share = source.resolve(), gen.resolve(), prefix.resolve() / 'share'
    idl_dir = gen / 'idl'
    rels = _to_idl(source, idl_dir)
    idl_tuples = [f'{idl_dir}:{rel.as_posix()}' for rel in rels]
    hashes = generate_type_hash(_args_file(
        gen, 'type_description', package_name=PKG, output_dir=str(gen / 'type_description'),
        idl_tuples=idl_tuples, include_paths=[f'{d}:{share / d}' for d in DEPS],
        template_dir=str(share / 'rosidl_generator_type_description' / 'resource'),
        target_dependencies=[]))
    by_stem = {Path(h).stem: h for h in hashes}
    common = dict(package_name=PKG, idl_tuples=idl_tuples, target_dependencies=[],
                  ros_interface_dependencies=[f'{d}:{p}' for d in DEPS
                                              for p in sorted((share / d).glob('*/*.idl'))],
                  type_description_tuples=[f'{r.as_posix()}:{by_stem[r.stem]}' for r in rels],
                  ros_interface_files=[str(source / f) for f in INTERFACES])
    calls = []
    for generator, func, extra in GENERATORS:
        out = gen / generator / PKG
        out.mkdir(parents=True, exist_ok=True)
        args = _args_file(gen, generator, output_dir=str(out),
                          template_dir=str(share / generator / 'resource'), **common)
        calls.append((generator, func, args, extra))
        if generator in VISIBILITY:
            _visibility(share, generator, out)
    # the templates (empy) are the slow part: one process per generator, forked
    with ProcessPoolExecutor(max_workers=max(1, jobs),
                             mp_context=multiprocessing.get_context('fork')) as pool:
        for done in [pool.submit(_generate_one, *call) for call in calls]:
            done.result()
    (gen / 'rosidl_generator_py' / PKG / '__init__.py').write_text('')


# -- compilation -----------------------------------------------------------------------------

def _units(gen: Path) -> list[dict]:
    """The shared objects to build, in link order: name, sources, libraries, rpath, where."""
    g = lambda d, pat: sorted((gen / d / PKG).glob(pat))  # noqa: E731
    dep = lambda suffix: [f'{d}__{suffix}' for d in DEPS]  # noqa: E731
    lib = lambda suffix: f'{PKG}__{suffix}'  # noqa: E731
    units = [
        dict(name=f'lib{lib("rosidl_generator_c")}.so', where='lib',
             sources=g('rosidl_generator_c', '*/detail/*.c'),
             libs=['rosidl_runtime_c', 'rcutils', *dep('rosidl_generator_c')],
             define='ROSIDL_GENERATOR_C_BUILDING_DLL_' + PKG),
        dict(name=f'lib{lib("rosidl_typesupport_introspection_c")}.so', where='lib',
             sources=g('rosidl_typesupport_introspection_c', '*/detail/*.c'),
             libs=[lib('rosidl_generator_c'), 'rosidl_typesupport_introspection_c',
                   'rosidl_runtime_c', 'rcutils', *dep('rosidl_typesupport_introspection_c'),
                   *dep('rosidl_generator_c')],
             define='ROSIDL_TYPESUPPORT_INTROSPECTION_C_BUILDING_DLL_' + PKG),
        dict(name=f'lib{lib("rosidl_typesupport_fastrtps_c")}.so', where='lib',
             sources=g('rosidl_typesupport_fastrtps_c', '*/detail/*.cpp'),
             libs=[lib('rosidl_generator_c'), 'rosidl_typesupport_fastrtps_c',
                   'rosidl_typesupport_fastrtps_cpp', 'rosidl_dynamic_typesupport', 'rmw',
                   'fastcdr', 'rosidl_runtime_c', 'rcutils',
                   *dep('rosidl_typesupport_fastrtps_c'), *dep('rosidl_generator_c')],
             define='ROSIDL_TYPESUPPORT_FASTRTPS_C_BUILDING_DLL_' + PKG),
        dict(name=f'lib{lib("rosidl_typesupport_c")}.so', where='lib',
             sources=g('rosidl_typesupport_c', '*/*.cpp'),
             libs=[lib('rosidl_generator_c'), 'rosidl_typesupport_c', 'rosidl_runtime_c',
                   'rcpputils', 'rcutils', *dep('rosidl_typesupport_c')],
             define='ROSIDL_GENERATOR_C_BUILDING_DLL_' + PKG),
        dict(name=f'lib{lib("rosidl_generator_py")}.so', where='lib',
             sources=g('rosidl_generator_py', '*/_*_s.c'),
             libs=[lib('rosidl_generator_c'), lib('rosidl_typesupport_c'), 'rosidl_runtime_c',
                   'rcutils', *dep('rosidl_generator_py'), *dep('rosidl_generator_c')],
             define=None),
    ]
    for ts in ('rosidl_typesupport_c', *TYPESUPPORTS):
        units.append(dict(
            name=f'{PKG}_s__{ts}.so', where='py', sources=g('rosidl_generator_py', f'_*_s.ep.{ts}.c'),
            libs=[lib('rosidl_generator_py'), lib(ts), lib('rosidl_typesupport_c'),
                  lib('rosidl_generator_c'), 'rosidl_runtime_c', 'rosidl_typesupport_c', 'rcutils',
                  *dep('rosidl_generator_py'), *dep(ts), *dep('rosidl_generator_c')],
            define=None))
    return units


def _includes(gen: Path, prefix: Path) -> list[str]:
    import numpy
    inc = prefix / 'include'
    dirs = [gen / d for d in ('rosidl_generator_c', 'rosidl_typesupport_c',
                              'rosidl_typesupport_fastrtps_c', 'rosidl_typesupport_introspection_c',
                              'rosidl_generator_py')]
    dirs += [inc] + sorted(p for p in inc.iterdir() if p.is_dir())
    dirs += [python_include(), Path(numpy.get_include())]
    return [f'-I{d}' for d in dirs]


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-15:]
        raise BuildError(f'{cmd[0]} failed on {Path(cmd[-1]).name}', '\n'.join(tail))


def compile_all(gen: Path, obj: Path, prefix: Path, jobs: int) -> dict[str, Path]:
    """Compile every unit (sources in parallel, then links in dependency order)."""
    units, includes = _units(gen), _includes(gen, prefix)
    obj.mkdir(parents=True, exist_ok=True)
    jobs_list = []
    for unit in units:
        unit['objects'] = []
        for src in unit['sources']:
            o = obj / (src.relative_to(gen).as_posix().replace('/', '__') + '.o')
            unit['objects'].append(o)
            compiler = 'g++' if src.suffix == '.cpp' else 'gcc'
            std = ['-std=c++17'] if compiler == 'g++' else ['-std=c11']
            define = [f'-D{unit["define"]}'] if unit['define'] else []
            jobs_list.append([compiler, *std, '-O0', '-fPIC', '-w', *define, *includes,
                              '-c', '-o', str(o), str(src)])
    if not all(u['sources'] for u in units):
        raise BuildError('a generator produced no sources: ' +
                         ', '.join(u['name'] for u in units if not u['sources']))
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(_run, jobs_list))
    built = {}
    for unit in units:
        rpath = '$ORIGIN' if unit['where'] == 'lib' else '$ORIGIN/../../..'
        out = obj / unit['name']
        linker = 'g++' if any(s.suffix == '.cpp' for s in unit['sources']) else 'gcc'
        # Python's C API resolves from the interpreter: only the other libraries link closed
        closed = ['-Wl,--no-undefined'] if unit['where'] == 'lib' and 'py' not in unit['name'] else []
        _run([linker, '-shared', f'-Wl,-rpath,{rpath}', *closed, f'-L{obj}', f'-L{prefix / "lib"}',
              *map(str, unit['objects']), *[f'-l{x}' for x in unit['libs']], '-o', str(out)])
        built[unit['name']] = out
    return built


# -- installation ----------------------------------------------------------------------------

def _put(src: Path, dest: Path, installed: list[Path], prefix: Path) -> None:
    """Copy beside, then rename over: a process that has the old file mapped keeps it."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + '.tmp')
    shutil.copy2(src, tmp)
    os.replace(tmp, dest)
    installed.append(dest.relative_to(prefix))


def _write(text: str, dest: Path, installed: list[Path], prefix: Path) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(text)
    installed.append(dest.relative_to(prefix))


def install(source: Path, gen: Path, built: dict[str, Path], prefix: Path) -> list[Path]:
    """Lay the package out as the wheels' message packages are; the installed paths."""
    site = Path(sysconfig.get_paths(vars={'base': str(prefix), 'platbase': str(prefix)})['purelib'])
    old = site / PKG
    if old.is_dir():
        shutil.rmtree(old)
    done: list[Path] = []
    py = gen / 'rosidl_generator_py' / PKG
    for f in sorted(py.rglob('*.py')):
        _put(f, site / PKG / f.relative_to(py), done, prefix)
    for name, path in built.items():
        _put(path, (prefix / 'lib' if name.startswith('lib') else site / PKG) / name, done, prefix)
    share = prefix / 'share' / PKG
    for f in sorted(source.rglob('*')):
        if f.is_file():
            _put(f, share / f.relative_to(source), done, prefix)
    for sub in ('idl', 'type_description'):
        for f in sorted((gen / sub).rglob('*')):
            if f.is_file():
                _put(f, share / f.relative_to(gen / sub), done, prefix)
    _write(PACKAGE_XML, share / 'package.xml', done, prefix)
    index = prefix / 'share' / 'ament_index' / 'resource_index'
    _write('', index / 'packages' / PKG, done, prefix)
    entries = [e for f in INTERFACES for e in (str(Path(f).with_suffix('.idl')), f)]
    _write('\n'.join(entries), index / 'rosidl_interfaces' / PKG, done, prefix)
    return done + _dist_info(site, prefix, done)


def _dist_info(site: Path, prefix: Path, files: list[Path]) -> list[Path]:
    """A dist-info, so pip lists the package and `pip uninstall ros-nav2-msgs` removes it."""
    info = site / f'{DIST}-{VERSION}.dist-info'
    if info.exists():
        shutil.rmtree(info)
    info.mkdir()
    (info / 'METADATA').write_text(
        f'Metadata-Version: 2.1\nName: {DIST.replace("_", "-")}\nVersion: {VERSION}\n'
        'Summary: nav2_msgs FollowPath and SpeedLimit, generated from Nav2 Jazzy\'s definitions '
        'by diffbot_interception\'s interfaces/build_nav2_msgs.py\nLicense: Apache-2.0\n')
    (info / 'INSTALLER').write_text('diffbot_interception-build_nav2_msgs\n')
    (info / 'top_level.txt').write_text(PKG + '\n')
    own = [info / n for n in ('METADATA', 'INSTALLER', 'top_level.txt', 'RECORD')]
    rel = lambda p: os.path.relpath(prefix / p if not p.is_absolute() else p, site)  # noqa: E731
    (info / 'RECORD').write_text(''.join(f'{rel(p)},,\n' for p in [*files, *own]))
    return [p.relative_to(prefix) for p in own]


def build_and_install(source: Path, build: Path, prefix: Path) -> list[Path]:
    """Generate and compile in ``build`` (cleared first), then install; the installed paths."""
    if build.exists():
        shutil.rmtree(build)
    gen = build / 'gen'
    gen.mkdir(parents=True)
    try:
        generate(source, gen, prefix, jobs=os.cpu_count() or 1)
    except Exception as exc:   # a generator's own error, with its message
        first = (str(exc).strip().splitlines() or [''])[0]
        raise BuildError(f'code generation failed ({type(exc).__name__}: {first})') from exc
    built = compile_all(gen, build / 'obj', prefix, jobs=os.cpu_count() or 1)
    return install(source, gen, built, prefix)
