"""Configuration files: every frozen config dataclass to and from YAML or TOML.

A *parameter file* is a mapping of sections, one per configuration object, in
the spirit of a ROS 2 / Nav2 parameter file (nested sections per
sub-config)::

    planner:            # PlannerConfig
      horizon: 25
      delta: 0.01
      weights:          # PlannerConfig.weights: CostWeights
        position: 1.0
      sqp:              # PlannerConfig.sqp: SQPSettings
        multistart: true
    sensing:            # sqpnav.sim.SensingConfig
      q_vel: 0.2

Everything here is generic over dataclasses: the keys are the field names
(read by introspection, so fields added later work unchanged), a field whose
type is a dataclass is a nested section, tuples are lists, ``None`` is YAML's
``null`` (TOML has no null: it is written and read as the string ``"none"``).
Values are checked by the dataclass's own constructor, so a file gets exactly
the validation the Python API gets; errors are one line naming the key::

    planner.delta: must be in (0, 0.5], got 0.7
    unknown key 'planner.dleta' (did you mean 'planner.delta'?)

Format by file suffix: ``.yaml`` / ``.yml`` (PyYAML) or ``.toml`` (``tomllib``
to read, ``tomli-w`` to write).
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar, Union

import numpy as np

from sqpnav.errors import ConfigError

__all__ = [
    "config_from_dict",
    "config_to_dict",
    "dump_parameters",
    "load_config",
    "load_parameters",
    "merge_parameters",
    "parse_set_options",
    "plain_data",
    "save_config",
]

T = TypeVar("T")

#: how ``None`` is spelled in TOML files (TOML has no null)
TOML_NONE = "none"
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_LEAD = re.compile(r"^([A-Za-z_][A-Za-z0-9_.]*)(\[[^\]]*\])?\s*:?\s*")


# ---------------------------------------------------------------- to plain data


def config_to_dict(config: Any) -> dict[str, Any]:
    """The plain-data form of a config dataclass instance (nested dicts, lists, numbers).

    Every field is written, nested dataclasses as nested dicts, tuples as
    lists, numpy scalars and arrays as Python numbers and lists.
    """
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise ConfigError(f"expected a config dataclass instance, got {config!r}")
    return {f.name: plain_data(getattr(config, f.name)) for f in dataclasses.fields(config)}


def plain_data(value: Any) -> Any:
    """``value`` as plain data: dataclasses as dicts, tuples as lists, numpy as Python numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return config_to_dict(value)
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [plain_data(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): plain_data(v) for k, v in value.items()}
    return value


# ---------------------------------------------------------------- from plain data


@typing.overload
def config_from_dict(config: type[T], data: Mapping[str, Any] | None, key: str = "") -> T: ...
@typing.overload
def config_from_dict(config: T, data: Mapping[str, Any] | None, key: str = "") -> T: ...
def config_from_dict(config: Any, data: Mapping[str, Any] | None, key: str = "") -> Any:
    """Build a config dataclass from a mapping of its fields (validated by its constructor).

    Parameters
    ----------
    config : dataclass type or instance
        A type: unspecified fields take their defaults. An instance: the
        mapping overrides its fields (``dataclasses.replace``), e.g. a
        registered scenario with a few fields changed.
    data : mapping or None
        Field name → value; nested dataclass fields take a nested mapping
        (which overrides the base instance's nested value field by field).
    key : str
        Where ``data`` sits in the file (``"planner"``), for error messages.

    Raises
    ------
    ConfigError
        One line naming the key: an unknown key (with the closest valid one),
        a section that is not a mapping, or the constructor's own check
        (``planner.delta: must be in (0, 0.5], got 0.7``).
    """
    cls: type[Any] = config if isinstance(config, type) else type(config)
    base = None if isinstance(config, type) else config
    if not dataclasses.is_dataclass(cls):
        raise ConfigError(f"{key or 'config'}: {cls.__name__} is not a config dataclass")
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{key or 'config'}: must be a mapping of keys to values, got {data!r}")
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = [k for k in data if k not in names]
    if unknown:
        raise ConfigError(_unknown_message(_join(key, str(unknown[0])), names, key))
    hints = _hints(cls)
    values: dict[str, Any] = {}
    for name, value in data.items():
        tp = hints.get(name, Any)
        sub = _join(key, name)
        nested = _dataclass_in(tp)
        if nested is not None and (value is None or isinstance(value, Mapping)):
            if value is None and _admits_none(tp):
                values[name] = None
                continue
            inner = getattr(base, name, None) if base is not None else None
            start = inner if dataclasses.is_dataclass(inner) else nested
            values[name] = config_from_dict(start, value, sub)
        else:
            values[name] = _coerce(tp, value)
    try:
        return dataclasses.replace(base, **values) if base is not None else cls(**values)
    except ConfigError as exc:
        raise ConfigError(_located(str(exc), key, names)) from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{key or cls.__name__}: {exc}") from None


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _unknown_message(full: str, names: Sequence[str], key: str) -> str:
    leaf = full.rsplit(".", 1)[-1]
    close = difflib.get_close_matches(leaf, names, n=1, cutoff=0.6)
    if close:
        return f"unknown key {full!r} (did you mean {_join(key, close[0])!r}?)"
    return f"unknown key {full!r}; valid keys: {', '.join(names)}"


def _located(message: str, key: str, names: Sequence[str]) -> str:
    """``"<key>.<field>: <rest>"`` from a constructor message that starts with a field name."""
    match = _LEAD.match(message)
    if match:
        token = match.group(1)
        field_name = token.rsplit(".", 1)[-1]
        if field_name in names:
            index = match.group(2) or ""
            rest = message[match.end() :]
            return f"{_join(key, field_name)}{index}: {rest}"
    return f"{key}: {message}" if key else message


def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # unresolvable annotation: no coercion, the constructor still checks
        return {}


def _union_args(tp: Any) -> tuple[Any, ...] | None:
    origin = typing.get_origin(tp)
    if origin is Union or (sys.version_info >= (3, 10) and origin is types.UnionType):
        return typing.get_args(tp)
    return None


def _admits_none(tp: Any) -> bool:
    args = _union_args(tp)
    return tp is Any or tp is type(None) or (args is not None and type(None) in args)


def _dataclass_in(tp: Any) -> type | None:
    args = _union_args(tp)
    for t in args if args is not None else (tp,):
        if isinstance(t, type) and dataclasses.is_dataclass(t):
            return t
    return None


def _coerce(tp: Any, value: Any) -> Any:
    """Bring plain file data to the field's annotated type where that is unambiguous.

    Lists become tuples for tuple fields; numeric strings (PyYAML reads ``1e-4``
    as a string) become floats for float fields (integers are left to the
    constructors, which take them); ``"none"`` becomes
    ``None`` for optional fields. Anything else is passed on unchanged for the
    constructor to judge.
    """
    args = _union_args(tp)
    if args is not None:
        if value is None or (
            type(None) in args and isinstance(value, str) and value.lower() in ("none", "null")
        ):
            return None
        others = [a for a in args if a is not type(None)]
        return _coerce(others[0], value) if len(others) == 1 else value
    origin = typing.get_origin(tp)
    if origin is tuple and isinstance(value, list | tuple):
        items = typing.get_args(tp)
        if len(items) == 2 and items[1] is Ellipsis:
            return tuple(_coerce(items[0], v) for v in value)
        if len(items) == len(value):
            return tuple(_coerce(t, v) for t, v in zip(items, value, strict=True))
        return tuple(value)
    if tp is float:
        if isinstance(value, str) and _NUMBER.match(value.strip()):
            return float(value)
    if tp is int and isinstance(value, str) and re.fullmatch(r"[+-]?\d+", value.strip()):
        return int(value)
    return value


# ---------------------------------------------------------------- files


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".toml":
        return "toml"
    raise ConfigError(f"config file {str(path)!r}: unknown format; use .yaml, .yml or .toml")


def load_parameters(path: str | Path) -> dict[str, Any]:
    """Read a YAML or TOML parameter file into a mapping of sections (by suffix).

    An empty YAML file is an empty mapping. Raises :class:`ConfigError` with
    the file name when it cannot be read, does not parse, or is not a mapping.
    """
    p = Path(path)
    fmt = _format(p)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config file {str(p)!r}: cannot read it: {exc}") from None
    if fmt == "yaml":
        import yaml

        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            first = " ".join(str(exc).split())
            raise ConfigError(f"config file {str(p)!r}: invalid YAML: {first}") from None
        doc = {} if doc is None else doc
    else:
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # pragma: no cover - Python 3.10
            import tomli as tomllib
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"config file {str(p)!r}: invalid TOML: {exc}") from None
    if not isinstance(doc, dict):
        raise ConfigError(
            f"config file {str(p)!r}: must be a mapping of sections, got {type(doc).__name__}"
        )
    return doc


def dump_parameters(doc: Mapping[str, Any], path: str | Path) -> None:
    """Write a mapping of sections as YAML or TOML (by suffix).

    In TOML, ``None`` values are written as the string ``"none"`` (read back
    as ``None`` for optional fields).
    """
    p = Path(path)
    fmt = _format(p)
    plain = plain_data(dict(doc))
    if fmt == "yaml":
        import yaml

        text = yaml.safe_dump(plain, sort_keys=False, default_flow_style=None)
    else:
        import tomli_w

        text = tomli_w.dumps(_toml_safe(plain))
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"config file {str(p)!r}: cannot write it: {exc}") from None


def _toml_safe(value: Any) -> Any:
    if value is None:
        return TOML_NONE
    if isinstance(value, dict):
        return {k: _toml_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_toml_safe(v) for v in value]
    return value


def save_config(config: Any, path: str | Path, section: str | None = None) -> None:
    """Write a config dataclass to a YAML or TOML file, under ``section`` when given.

    ``save_config(PlannerConfig(), "planner.yaml", "planner")`` writes
    ``planner: {horizon: 25, ...}``; :func:`load_config` with the same section
    reads an equal config back.
    """
    doc = config_to_dict(config)
    dump_parameters({section: doc} if section else doc, path)


@typing.overload
def load_config(
    config: type[T], path: str | Path, section: str | None = None, strict: bool = True
) -> T: ...
@typing.overload
def load_config(
    config: T, path: str | Path, section: str | None = None, strict: bool = True
) -> T: ...
def load_config(
    config: Any, path: str | Path, section: str | None = None, strict: bool = True
) -> Any:
    """Read a config dataclass from a YAML or TOML file.

    Parameters
    ----------
    config : dataclass type or instance
        The type to build, or a base instance whose fields the file overrides.
    path : str or Path
    section : str, optional
        Dotted key of the section holding the fields (``"planner"``,
        ``"controller_server.ros__parameters.FollowPath"``); default: the
        whole file.
    strict : bool
        With a ``section``, a file without it is an error (``False``: the defaults).

    Raises
    ------
    ConfigError
        Naming the file and the key on bad input.
    """
    doc = load_parameters(path)
    data: Any = doc
    where = ""
    for part in section.split(".") if section else ():
        where = _join(where, part)
        if not isinstance(data, Mapping) or part not in data:
            if strict:
                raise ConfigError(f"config file {str(path)!r}: no section {where!r}")
            data = {}
            break
        data = data[part]
    try:
        return config_from_dict(config, data, section or "")
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


# ---------------------------------------------------------------- --set and merging


def parse_set_options(items: Sequence[str]) -> dict[str, Any]:
    """``["planner.delta=0.02", "sensing.mode=tracker"]`` → nested mapping of sections.

    The key is dotted (sections, then the field); the value is parsed as YAML
    (``0.02`` a number, ``true`` a flag, ``null`` None, ``[0, 1.2]`` a list,
    anything else a string). Raises :class:`ConfigError` for an item without
    ``=`` or with an empty key part.
    """
    import yaml

    doc: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        parts = key.split(".")
        if not sep or not key or any(not p for p in parts):
            raise ConfigError(f"--set: expected KEY=VALUE with a dotted KEY, got {item!r}")
        try:
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            value = text
        merge_parameters(doc, _nest(parts, value), where="--set")
    return doc


def _nest(parts: Sequence[str], value: Any) -> dict[str, Any]:
    out: Any = value
    for p in reversed(parts):
        out = {p: out}
    return typing.cast(dict[str, Any], out)


def merge_parameters(
    into: dict[str, Any], update: Mapping[str, Any], where: str = ""
) -> dict[str, Any]:
    """Merge ``update`` into ``into`` in place, section by section (later wins); returns ``into``.

    Nested mappings merge key by key; any other value replaces. Raises
    :class:`ConfigError` when a mapping would replace a plain value's key
    path or the reverse (``planner=3`` then ``planner.delta=0.1``).
    """
    for k, v in update.items():
        if isinstance(v, Mapping):
            cur = into.get(k)
            if cur is None:
                into[k] = {}
            elif not isinstance(cur, dict):
                raise ConfigError(
                    f"{where + ': ' if where else ''}{k!r} is a value, not a section, got {cur!r}"
                )
            merge_parameters(into[k], v, where)
        else:
            into[k] = v
    return into
