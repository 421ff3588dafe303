"""Typed, frozen parameter sets and the one loader of ROS params YAML files.

The files have the layout the nodes read with ``--ros-args --params-file``::

    /**:
      ros__parameters:
        robot: {L: 0.15, R: 0.03}
        fosmc: {gains: {interception: [13.17, 32.74]}}

Every key is checked against :data:`.spec.SPECS`: an unknown key, a wrong type or a
value out of range raises :class:`ConfigError` naming the key and the allowed range.
ROS's own QoS override parameters (:data:`ROS_SETTINGS`) are left to the nodes.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import sys
from pathlib import Path
from typing import Any, Mapping

import yaml

from diffbot_interception.core import config_types as ct
from diffbot_interception.core.config_gen import field_name
from diffbot_interception.core.config_types import SECTION_TYPES
from diffbot_interception.core.spec import SPEC_BY_NAME, SPECS, ParamSpec, defaults


class _RosYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader reading numbers as ROS's params parser does: ``1e-3`` is a float
    (YAML 1.1 wants a dot in it and would make it a string)."""


_ROS_FLOAT = re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$')
_RosYamlLoader.add_implicit_resolver('tag:yaml.org,2002:float', _ROS_FLOAT, list('-+0123456789'))


class _RosYamlDumper(yaml.SafeDumper):
    """PyYAML's safe dumper quoting the strings that :class:`_RosYamlLoader` (and ROS's
    params parser) would read as numbers (``'1e5'``), so a dumped file reads back equal."""


def _represent_str(dumper, value: str):
    style = "'" if _ROS_FLOAT.match(value) else None
    return dumper.represent_scalar('tag:yaml.org,2002:str', value, style=style)


_RosYamlDumper.add_representer(str, _represent_str)

class ConfigError(ValueError):
    """A parameter file or value that cannot be used; the message names the key."""


def _field(spec: ParamSpec) -> str:
    return field_name(spec.name)


SECTIONS = tuple(SECTION_TYPES)


@dataclasses.dataclass(frozen=True)
class Config:
    """All parameters of one run, one frozen dataclass per section (:mod:`.config_types`)."""

    robot: ct.RobotParams
    plant: ct.PlantParams
    scenario: ct.ScenarioParams
    path: ct.PathParams
    navigation: ct.NavigationParams
    strategy: ct.StrategyParams
    controller: ct.ControllerParams
    fosmc: ct.FosmcParams
    hptc: ct.HptcParams
    kanayama: ct.KanayamaParams
    rpp: ct.RppParams
    graceful: ct.GracefulParams
    mppi: ct.MppiParams
    limits: ct.LimitsParams
    dynamics: ct.DynamicsParams
    perturbation: ct.PerturbationParams
    sensing: ct.SensingParams
    metrics: ct.MetricsParams
    ros: ct.RosParams
    recorder: ct.RecorderParams

    def flat(self) -> dict[str, Any]:
        """``{dotted name: value}``, the inverse of :func:`config_from_flat`."""
        out = {}
        for spec in SPECS:
            value = getattr(getattr(self, spec.section), _field(spec))
            out[spec.name] = list(value) if spec.kind == 'float_array' else value
        return out

    def replace(self, **flat_overrides: Any) -> 'Config':
        """A copy with dotted-name overrides, validated like a file."""
        values = self.flat()
        values.update(flat_overrides)
        return config_from_flat(values)

    def update(self, flat_overrides: Mapping[str, Any]) -> 'Config':
        """:meth:`replace` for many small copies (studies): the same checks of each value
        and of the cross-key rules, but only the touched sections are rebuilt."""
        by_section: dict[str, dict[str, Any]] = {}
        for key, value in flat_overrides.items():
            spec = SPEC_BY_NAME.get(key)
            if spec is None:
                raise ConfigError(f'unknown parameter {key!r}; known sections: {", ".join(SECTIONS)}')
            by_section.setdefault(spec.section, {})[_field(spec)] = check_value(spec, value)
        out = dataclasses.replace(self, **{sec: dataclasses.replace(getattr(self, sec), **fields)
                                           for sec, fields in by_section.items()})
        if by_section.keys() & {'scenario', 'perturbation'}:
            _check_consistency({k: getattr(getattr(out, k.split('.')[0]), _field(SPEC_BY_NAME[k]))
                                for k in _CONSISTENCY_KEYS})
        return out


def check_value(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` coerced to the spec's type, or raise ConfigError."""
    where = f'parameter {spec.name!r}'
    if spec.kind == 'float':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{where} must be a number, got {value!r}; allowed {spec.range_text()}')
        value = float(value)
        if math.isnan(value):
            if spec.allow_nan:
                return value
            raise ConfigError(f'{where} is NaN; allowed {spec.range_text()}')
        _check_range(spec, value, where)
        return value
    if spec.kind == 'float_array':
        if not isinstance(value, (list, tuple)) or len(value) != spec.length:
            raise ConfigError(f'{where} must be a list of {spec.length} numbers, got {value!r}')
        items = tuple(check_value(dataclasses.replace(spec, kind='float'), v) for v in value)
        return items
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(f'{where} must be true or false, got {value!r}')
        return value
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{where} must be an integer, got {value!r}')
        _check_range(spec, value, where)
        return value
    if not isinstance(value, str):
        raise ConfigError(f'{where} must be a string, got {value!r}')
    if spec.choices and value not in spec.choices:
        raise ConfigError(f'{where} is {value!r}; allowed {spec.range_text()}')
    return value


def _check_range(spec: ParamSpec, value: float, where: str) -> None:
    if not math.isfinite(value) or (spec.lo is not None and value < spec.lo) or (
            spec.hi is not None and value > spec.hi):
        raise ConfigError(f'{where} = {value!r} is out of range; allowed {spec.range_text()}')


_CONSISTENCY_KEYS = ('scenario.dt_control', 'scenario.dt_plant', 'scenario.duration',
                     'scenario.trajectory', 'scenario.w_d', 'scenario.v_d', 'scenario.lag_slow',
                     'scenario.lag_stop', 'perturbation.t_start', 'perturbation.t_end')


def _check_consistency(flat: Mapping[str, Any]) -> None:
    dt_c, dt_p = flat['scenario.dt_control'], flat['scenario.dt_plant']
    ratio = dt_c / dt_p
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError(f"parameter 'scenario.dt_control' = {dt_c} must be a whole multiple "
                          f"of 'scenario.dt_plant' = {dt_p}")
    if flat['scenario.duration'] < dt_c:
        raise ConfigError("parameter 'scenario.duration' must be at least 'scenario.dt_control'")
    if flat['scenario.trajectory'] == 'figure_eight' and flat['scenario.w_d'] == 0.0:
        raise ConfigError("parameter 'scenario.w_d' must not be 0 for the figure_eight "
                          "trajectory (it is its frequency); allowed: [-50, 0) or (0, 50]")
    if flat['scenario.trajectory'] == 'path' and flat['scenario.v_d'] == 0.0:
        raise ConfigError("parameter 'scenario.v_d' must not be 0 for the path trajectory (it is "
                          "the cruise speed; negative drives the path backwards); allowed: "
                          "[-50, 0) or (0, 50]")
    if flat['perturbation.t_end'] < flat['perturbation.t_start']:
        raise ConfigError("parameter 'perturbation.t_end' must not be before 'perturbation.t_start'")
    if 0.0 < flat['scenario.lag_slow'] >= flat['scenario.lag_stop']:
        raise ConfigError(f"parameter 'scenario.lag_stop' = {flat['scenario.lag_stop']} must be more than "
                          f"'scenario.lag_slow' = {flat['scenario.lag_slow']} (the reference slows "
                          "from lag_slow and waits at lag_stop); allowed: (lag_slow, 100]")


def config_from_flat(values: Mapping[str, Any]) -> Config:
    """Build a :class:`Config` from ``{dotted name: value}`` over the defaults."""
    flat = defaults()
    for key, value in values.items():
        spec = SPEC_BY_NAME.get(key)
        if spec is None:
            raise ConfigError(f'unknown parameter {key!r}; known sections: {", ".join(SECTIONS)}')
        flat[key] = check_value(spec, value)
    flat = {k: (tuple(v) if SPEC_BY_NAME[k].kind == 'float_array' else v) for k, v in flat.items()}
    _check_consistency(flat)
    sections = {}
    for name, cls in SECTION_TYPES.items():
        kwargs = {_field(s): flat[s.name] for s in SPECS if s.section == name}
        sections[name] = cls(**kwargs)
    return Config(**sections)


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested ``{a: {b: 1}}`` to ``{'a.b': 1}``; lists are leaves."""
    out = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _ros_parameters(doc: Any, path: str) -> dict[str, Any]:
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ConfigError(f'{path}: expected a mapping of node names to ros__parameters')
    merged: dict[str, Any] = {}
    for node, body in doc.items():
        if not isinstance(body, Mapping) or set(body) != {'ros__parameters'}:
            raise ConfigError(f"{path}: entry {node!r} must hold exactly 'ros__parameters'")
        params = body['ros__parameters'] or {}
        if not isinstance(params, Mapping):
            raise ConfigError(f"{path}: {node}.ros__parameters must be a mapping")
        merged.update(flatten(params))
    return merged


#: ROS middleware settings a params file may hold beside ours (rclpy's QoS overrides,
#: ``qos_overrides./odom.subscription.reliability``): the loader leaves them to the nodes
ROS_SETTINGS = ('qos_overrides.',)


def ros_settings(flat: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``flat`` that are ROS middleware settings (:data:`ROS_SETTINGS`)."""
    return {k: v for k, v in flat.items() if k.startswith(ROS_SETTINGS)}


def read_params(path: str | Path) -> dict[str, Any]:
    """The ``{dotted name: value}`` a ROS params YAML file sets, not yet checked.

    Raises :class:`ConfigError` if the file cannot be read or is not a params file.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f'cannot read config {path}: {exc.strerror}') from None
    try:
        doc = yaml.load(text, Loader=_RosYamlLoader)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML: {str(exc).splitlines()[0]}') from None
    return _ros_parameters(doc, str(path))


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None, *,
                file_params: Mapping[str, Any] | None = None) -> Config:
    """Read a ROS params YAML file (``/**: ros__parameters:``) into a :class:`Config`.

    ``overrides`` are ``{dotted name: value}`` applied over the file (see
    :meth:`Config.replace`).  A relative ``path.file`` is made absolute: from the file,
    beside the file; from ``overrides``, in the working directory.  ``file_params``: what
    :func:`read_params` already read from ``path`` (the file is then not read again).
    Raises :class:`ConfigError`.
    """
    flat: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        flat = dict(read_params(path) if file_params is None else file_params)
        _resolve_path_file(flat, path.parent)
    given = dict(overrides or {})
    _resolve_path_file(given, Path.cwd())
    flat.update(given)
    return config_from_flat({k: v for k, v in flat.items() if not k.startswith(ROS_SETTINGS)})


def _resolve_path_file(flat: dict, base: Path) -> None:
    """A relative ``path.file`` in a config file names a file beside that config file."""
    value = flat.get('path.file')
    if not (isinstance(value, str) and value):
        return
    try:
        if not Path(value).expanduser().is_absolute():
            flat['path.file'] = str((base / value).resolve())
    except (ValueError, OSError) as exc:  # e.g. an embedded NUL byte
        raise ConfigError(f"parameter 'path.file' = {value!r} is not a usable file path: "
                          f'{exc}') from None


def parse_overrides(items) -> dict[str, Any]:
    """``['KEY=VALUE', ...]`` (``--set`` of bringup and ``diffbot simulate``) as
    ``{dotted name: value}``, each VALUE read as YAML (``2.0``, ``true``, ``[1, 2]``, text).

    Raises ConfigError for an item without ``=``; names and values are checked by the loader.
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ConfigError(f'--set expects KEY=VALUE, got {item!r}')
        try:
            out[key] = yaml.load(value, Loader=_RosYamlLoader) if value else ''
        except yaml.YAMLError:
            out[key] = value
    return out


def dump_config(cfg: Config, path: str | Path, node: str = '/**',
                extra: Mapping[str, Any] | None = None) -> None:
    """Write ``cfg`` as a ROS params YAML file that :func:`load_config` and nodes read.

    ``extra``: further ``{dotted name: value}`` for the nodes (see :data:`ROS_SETTINGS`).
    """
    tree: dict[str, Any] = {}
    for name, value in {**cfg.flat(), **(extra or {})}.items():
        parts = name.split('.')
        cursor = tree
        for part in parts[:-1]:
            cursor = cursor.setdefault(part, {})
        cursor[parts[-1]] = value
    Path(path).write_text(yaml.dump({node: {'ros__parameters': tree}}, Dumper=_RosYamlDumper,
                                   sort_keys=False))


PACKAGE = 'diffbot_interception'


def config_dirs() -> list[Path]:
    """Where the package's config files live: the source tree, then each install prefix.

    A colcon install puts them in ``<prefix>/share/diffbot_interception/config`` of a prefix
    on ``AMENT_PREFIX_PATH`` (what ament_index looks up); ``pip install`` in
    ``<venv>/share/diffbot_interception/config``.
    """
    dirs = [Path(__file__).resolve().parents[2] / 'config']
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in prefixes + [sys.prefix]:
        dirs.append(Path(prefix) / 'share' / PACKAGE / 'config')
    return dirs


def default_config_path(name: str = 'paper_circle.yaml') -> Path:
    """``config/<name>`` (default: the paper scenario) from the first of :func:`config_dirs`
    that holds it; the source-tree path if none does (so the error names a real place)."""
    dirs = config_dirs()
    return next((d / name for d in dirs if (d / name).is_file()), dirs[0] / name)
