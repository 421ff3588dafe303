"""Build a wire-compatible `nav2_msgs` (FollowPath, SpeedLimit) into a venv, when it has none.

Run with the venv's python (``make`` does, at install time): ``.venv/bin/python
interfaces/build_nav2_msgs.py``.  Nav2's own package wins: when ``nav2_msgs`` with FollowPath
and SpeedLimit imports already (a sourced ROS 2 install with Nav2), nothing is built.
Otherwise the verbatim Nav2 Jazzy definitions in ``interfaces/nav2_msgs/`` go through the
ROS wheels' own rosidl generators (the same Python functions ``rosidl_generate_interfaces``
calls: adapter, type description (RIHS01 hashes), C, typesupports c / fastrtps_c /
introspection_c, Python) and gcc/g++, and are installed like the wheels' message packages:
the Python package in site-packages, the libraries in ``<venv>/lib`` (on the library path
of every venv python through ``ros_wheels_bootstrapper``; the modules carry an rpath to it
as well), definitions and ament index entries in ``<venv>/share``.

Incremental: a stamp holds a digest of the definitions, this script, the generators'
versions and the interpreter; when it matches and every installed file is there, the run
ends at once.  Where the toolchain is missing (no gcc/g++, no Python headers, no
generators) it prints one line naming what is missing and exits 0: the install goes on and
the FollowPath action is off (``diffbot_interception.nav2_interfaces`` says why).
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.metadata as metadata
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import nav2_msgs_codegen as codegen  # noqa: E402  (beside this file)

REPO = Path(__file__).resolve().parents[1]
SOURCE = REPO / 'interfaces' / 'nav2_msgs'
PKG = 'nav2_msgs'
STAMP_NAME = '.diffbot_built'   # in <prefix>/share/nav2_msgs: digest, then installed files


def say(text: str) -> None:
    print(f'nav2_msgs: {text}', flush=True)


def system_nav2_msgs(prefix: Path) -> str | None:
    """Where an importable nav2_msgs with both interfaces lives, unless it is the one built
    into ``prefix`` (by this script)."""
    code = ('import nav2_msgs, nav2_msgs.action as a, nav2_msgs.msg as m\n'
            'a.FollowPath, m.SpeedLimit\nprint(nav2_msgs.__file__)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    if out.returncode != 0:
        return None
    where = Path(out.stdout.strip().splitlines()[-1]).resolve()
    return None if where.is_relative_to(prefix.resolve()) else str(where.parent)


def digest() -> str:
    """What the build depends on: definitions, generator code, versions, interpreter."""
    h = hashlib.sha256()
    for path in sorted(SOURCE.rglob('*')) + [Path(__file__), Path(codegen.__file__)]:
        if path.is_file():
            h.update(path.name.encode() + b'\0' + path.read_bytes())
    for dist in codegen.GENERATOR_DISTS:
        try:
            h.update(f'{dist}={metadata.version(dist)}'.encode())
        except metadata.PackageNotFoundError:
            h.update(f'{dist}=none'.encode())
    h.update(sys.version.encode() + sys.prefix.encode())
    return h.hexdigest()


def up_to_date(prefix: Path, want: str) -> bool:
    stamp = prefix / 'share' / PKG / STAMP_NAME
    if not stamp.is_file():
        return False
    lines = stamp.read_text().splitlines()
    return bool(lines) and lines[0] == want and all((prefix / p).exists() for p in lines[1:])


def missing_toolchain() -> str | None:
    """Why this machine cannot build the interfaces, or None."""
    for tool in ('gcc', 'g++'):
        if shutil.which(tool) is None:
            return f'{tool} not found on PATH'
    if not (codegen.python_include() / 'Python.h').is_file():
        return f'Python.h not found in {codegen.python_include()} (install python3-dev)'
    for mod in codegen.GENERATOR_MODULES:
        try:
            __import__(mod)
        except ImportError as exc:
            return f'the ROS wheels\' {mod} does not import ({exc})'
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--build-dir', type=Path, default=REPO / 'build' / PKG,
                    help='scratch directory for generated code and objects (default: %(default)s)')
    ap.add_argument('--force', action='store_true', help='rebuild even when up to date')
    args = ap.parse_args(argv)
    prefix = Path(sys.prefix).resolve()   # the venv whose python runs this
    t0 = time.monotonic()
    want = digest()
    if not args.force and up_to_date(prefix, want):
        say('up to date')
        return 0
    other = system_nav2_msgs(prefix)
    if other:
        say(f'using the installed one in {other}')
        return 0
    why = missing_toolchain()
    if why:
        say(f'not built: {why}; the FollowPath action is off')
        return 0
    try:
        installed = codegen.build_and_install(SOURCE, args.build_dir, prefix)
    except codegen.BuildError as exc:
        say(f'not built: {exc}; the FollowPath action is off')
        if exc.detail:
            print('  ' + exc.detail.replace('\n', '\n  '), flush=True)
        return 0
    stamp = prefix / 'share' / PKG / STAMP_NAME
    stamp.write_text('\n'.join([want] + [str(p) for p in installed]) + '\n')
    say(f'built and installed into {prefix} in {time.monotonic() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
