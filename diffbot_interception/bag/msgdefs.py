"""ROS 2 message definitions, read from the installed ``.msg`` files.

rosbag2's MCAP storage plugin stores, for every type, the *full text* of its
definition in the schema record (encoding ``ros2msg``): the root ``.msg`` file, then
for each dependency, recursively and once each, a line of 80 ``=``, a line
``MSG: pkg/Type`` and that file's text. This module builds exactly that text from the
``.msg`` files an ament index finds (``share/<pkg>/msg/<Type>.msg``), so the
definitions can never drift from the installed messages; nothing is hard-coded.

Dependencies are visited depth first in sorted order, as rosbag2's
``MessageDefinitionCache`` does (it keeps them in a ``std::set``).
"""
import functools
import importlib
import json
import os
import re
import sys

if not os.environ.get('AMENT_PREFIX_PATH'):
    # A venv with the ROS wheels installs its share/ under sys.prefix; a sourced ROS
    # install has AMENT_PREFIX_PATH set already (DESIGN.md section 5).
    os.environ['AMENT_PREFIX_PATH'] = sys.prefix

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory  # noqa: E402  (needs the variable above)

#: The line rosbag2 puts between two definitions (80 ``=``).
SEPARATOR = '=' * 80

#: Built-in field types of the ``.msg`` format (never a dependency).
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})

_TYPE_RE = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$')
_ARRAY_RE = re.compile(r'\[[^\]]*\]$')      # [] , [N] , [<=N]
_BOUND_RE = re.compile(r'<=\d+$')           # string<=N , wstring<=N


class DefinitionNotFoundError(LookupError):
    """No installed ``.msg`` file for a message type."""


def split_type(type_str):
    """Split a type name into package, interface kind and name.

    Parameters
    ----------
    type_str : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    tuple of str
        ``(pkg, kind, name)`` with ``kind`` defaulting to ``'msg'``.

    Raises
    ------
    ValueError
        If the name is not of either form.
    """
    match = _TYPE_RE.match(type_str.strip())
    if match is None:
        raise ValueError(f'not a ROS message type name: {type_str!r}')
    pkg, kind, name = match.groups()
    return pkg, kind or 'msg', name


def msg_file_path(type_str):
    """Return the installed ``.msg`` file of a type (``share/<pkg>/msg/<Type>.msg``)."""
    pkg, kind, name = split_type(type_str)
    try:
        share = get_package_share_directory(pkg)
    except (PackageNotFoundError, ValueError) as exc:
        raise DefinitionNotFoundError(f'package {pkg!r} of {type_str} is not installed'
                                      f' (AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH")})'
                                      ) from exc
    path = os.path.join(share, kind, name + '.msg')
    if not os.path.isfile(path):
        raise DefinitionNotFoundError(f'no definition file {path} for {type_str}')
    return path


@functools.lru_cache(maxsize=None)
def read_msg_text(type_str):
    """Return the text of the installed ``.msg`` file of a type, unchanged."""
    with open(msg_file_path(type_str), encoding='utf-8') as stream:
        return stream.read()


def field_type(line):
    """Return the base type of the field or constant declared on one ``.msg`` line.

    Parameters
    ----------
    line : str
        One line of a ``.msg`` file.

    Returns
    -------
    str or None
        The type with array and string bounds removed (``'geometry_msgs/Pose'``,
        ``'float64'``, ``'Header'``), or ``None`` for blank and comment lines.
    """
    stripped = line.strip()
    if not stripped or stripped.startswith('#'):
        return None
    token = stripped.split(None, 1)[0]
    token = _ARRAY_RE.sub('', token)
    return _BOUND_RE.sub('', token)


def parse_dependencies(text, package):
    """Return the message types a ``.msg`` text uses directly.

    Parameters
    ----------
    text : str
        The ``.msg`` file text.
    package : str
        Package of that file: a bare ``Type`` means ``package/Type``, except
        ``Header``, which means ``std_msgs/Header``.

    Returns
    -------
    list of str
        Sorted, unique ``pkg/Type`` names (no ``/msg/``).
    """
    deps = set()
    for line in text.splitlines():
        base = field_type(line)
        if base is None or base in PRIMITIVE_TYPES:
            continue
        if '/' in base:
            pkg, _, name = split_type(base)
        elif base == 'Header':
            pkg, name = 'std_msgs', 'Header'
        else:
            pkg, name = package, base
        deps.add(f'{pkg}/{name}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def full_definition(type_str):
    r"""Return the full ``ros2msg`` schema text of a type, as rosbag2 writes it.

    Parameters
    ----------
    type_str : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        Root text, then each dependency once: ``\\n`` + 80 ``=`` + ``\\nMSG: pkg/Type\\n``
        + its text, depth first in sorted order.
    """
    seen = set()

    def append(name, depth):
        if depth > 50:
            raise RecursionError(f'definition of {type_str} nests deeper than 50')
        text = read_msg_text(name)
        pkg = split_type(name)[0]
        parts = [text]
        for dep in parse_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                parts.append(f'\n{SEPARATOR}\nMSG: {dep}\n')
                parts.append(append(dep, depth + 1))
        return ''.join(parts)

    return append(type_str, 0)


@functools.lru_cache(maxsize=None)
def type_hash(type_str):
    """Return the RIHS01 type hash from the installed ``<Type>.json``, or ``''``."""
    path = msg_file_path(type_str)[:-len('.msg')] + '.json'
    pkg, kind, name = split_type(type_str)
    try:
        with open(path, encoding='utf-8') as stream:
            hashes = json.load(stream).get('type_hashes', [])
    except (OSError, ValueError):
        return ''
    wanted = f'{pkg}/{kind}/{name}'
    return next((h.get('hash_string', '') for h in hashes if h.get('type_name') == wanted), '')


@functools.lru_cache(maxsize=None)
def canonical_type(type_str):
    """Return the ``pkg/msg/Type`` form of a type name."""
    pkg, kind, name = split_type(type_str)
    return f'{pkg}/{kind}/{name}'


@functools.lru_cache(maxsize=None)
def message_class(type_str):
    """Return the Python class of a message type, by ``importlib`` (no rosidl_runtime_py)."""
    pkg, kind, name = split_type(type_str)
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError) as exc:
        raise DefinitionNotFoundError(f'cannot import message class {type_str}') from exc
