"""ROS 2 message definitions (``.msg`` files shipped in ``sqpnav/ros/msg/``).

The definitions are the ROS 2 Jazzy interface files, unchanged (see
``sqpnav/ros/msg/SOURCES.md`` for their repositories, commits and licenses).
:func:`full_definition` concatenates a type's definition with those of every
type it uses, in the ``ros2msg`` schema encoding that ``ros2 bag`` writes into
MCAP files and that Foxglove reads: the root definition first, then for each
dependency (depth first, each once, names sorted at every level) a line of 80
``=``, a line ``MSG: pkg/Type`` and that type's text (docs/ros2.md).

:func:`parse_fields` reads the field list (names and types, constants left
out) from a definition, so tests can check that what the encoder writes
matches the declared structure.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

from sqpnav.errors import InputError

__all__ = [
    "DELIMITER",
    "PRIMITIVE_TYPES",
    "MessageField",
    "definition_text",
    "full_definition",
    "parse_fields",
    "short_type",
]

#: The line of 80 ``=`` that precedes every dependency section.
DELIMITER = "=" * 80

#: Built-in field types of the ROS 2 ``.msg`` format.
PRIMITIVE_TYPES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 "
    "string wstring".split()
)

# first word of a line (comment lines start with '#' and never match), optional array suffix
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_NAME = re.compile(r"^[a-zA-Z][a-zA-Z0-9_]*$")


def short_type(type_name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` → ``pkg/Type``.

    Raises :class:`~sqpnav.errors.InputError` for any other form.
    """
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) != 2 or not all(_NAME.match(p) for p in parts):
        raise InputError(f"type_name must look like 'pkg/msg/Type', got {type_name!r}")
    return "/".join(parts)


@cache
def definition_text(type_name: str) -> str:
    """The ``.msg`` text of one type (``pkg/msg/Type`` or ``pkg/Type``), as shipped.

    Raises :class:`~sqpnav.errors.InputError` when sqpnav does not ship the type.
    """
    pkg, name = short_type(type_name).split("/")
    res = resources.files("sqpnav.ros").joinpath("msg", pkg, f"{name}.msg")
    if not res.is_file():
        raise InputError(f"type_name: no ROS 2 definition shipped for {type_name!r}")
    return res.read_text(encoding="utf-8")


def _dependencies(text: str, package: str) -> list[str]:
    """Sorted non-primitive field types of ``text`` as ``pkg/Type``."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        t = match.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@cache
def full_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` with every dependency.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (e.g. ``nav_msgs/msg/Odometry``) or ``pkg/Type``.

    Returns
    -------
    str
        The text stored as the MCAP schema's data (schema encoding ``ros2msg``).
    """
    seen: set[str] = set()

    def expand(name: str) -> str:
        text = definition_text(name)
        for dep in _dependencies(text, name.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{DELIMITER}\nMSG: {dep}\n" + expand(dep)
        return text

    return expand(short_type(type_name))


@dataclass(frozen=True)
class MessageField:
    """One field of a message definition (``type_name`` is the ROS field type).

    Attributes
    ----------
    name : str
        Field name.
    type_name : str
        Element type: a primitive (``float64``) or ``pkg/Type``.
    array : int or None
        ``None`` for a scalar, ``-1`` for an unbounded sequence, ``n`` for a
        fixed array of ``n`` (bounded sequences ``[<=n]`` count as unbounded).
    """

    name: str
    type_name: str
    array: int | None = None


def parse_fields(text: str, package: str) -> list[MessageField]:
    """The fields of one ``.msg`` section, in order (constants and comments skipped).

    Parameters
    ----------
    text : str
        One type's definition (not the concatenated form).
    package : str
        The type's package, for relative field types (``UVCoordinate`` →
        ``visualization_msgs/UVCoordinate``).
    """
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split(None, 1)
        if len(words) < 2:
            raise InputError(f"definition line has no field name: {raw!r}")
        typ, rest = words
        name = rest.split()[0]
        if "=" in rest and (rest.split("=", 1)[0].strip() == name or "=" in name):
            continue  # a constant: TYPE NAME=VALUE
        array: int | None = None
        if "[" in typ:
            typ, dim = typ.split("[", 1)
            dim = dim.rstrip("]")
            array = int(dim) if dim.isdigit() else -1
        typ = typ.split("<=")[0]  # bounded string
        if typ not in PRIMITIVE_TYPES and "/" not in typ:
            typ = f"{package}/{typ}"
        out.append(MessageField(name, typ, array))
    return out
