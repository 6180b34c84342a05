"""``--config FILE`` and ``--set KEY=VALUE`` on every ``sqpnav`` command.

A parameter file (YAML or TOML, see :mod:`sqpnav.config_files`) holds two
kinds of section:

* **configuration sections**, one per config dataclass a command builds:
  ``planner`` (:class:`~sqpnav.config.PlannerConfig`, with nested ``weights``
  and ``sqp``), ``sensing`` (:class:`~sqpnav.sim.SensingConfig`),
  ``scenario`` (fields of :class:`~sqpnav.sim.Scenario` applied to every
  scenario the command runs), ``guarantee``
  (:class:`~sqpnav.sim.guarantee.GuaranteeConfig`);
* **command sections**, the command's own options by their long name without
  dashes: ``demo: {max_steps: 150}``, ``bench: {crowd: {episodes: 100,
  planner: sqp}}``, ``render: {out: run.gif}``.

Precedence, lowest first: built-in defaults < the ``--config`` file <
``--set`` items (in order) < options given explicitly on the command line.
A command ignores the configuration sections it does not use; unknown
sections and keys, and bad values, stop it with one line naming the key
(exit code 2). Every JSON report records the configuration it ran with.
"""

from __future__ import annotations

import argparse
import difflib
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, TypeVar

from sqpnav.config_files import (
    config_from_dict,
    config_to_dict,
    load_parameters,
    merge_parameters,
    parse_set_options,
    plain_data,
)
from sqpnav.errors import ConfigError

__all__ = [
    "CONFIG_SECTIONS",
    "add_parameter_options",
    "config_section",
    "install_parameter_options",
    "recorded_config",
    "resolve_parameters",
]

T = TypeVar("T")

#: configuration sections a parameter file may hold (besides the command sections)
CONFIG_SECTIONS: dict[str, str] = {
    "planner": "sqpnav.config.PlannerConfig",
    "sensing": "sqpnav.sim.sensing.SensingConfig",
    "scenario": "sqpnav.sim.scenarios.Scenario",
    "guarantee": "sqpnav.sim.guarantee.GuaranteeConfig",
}

_OWN_DESTS = ("config_file", "set_items")


def add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config FILE`` and ``--set KEY=VALUE`` (repeatable) to one command's parser."""
    group = parser.add_argument_group(
        "parameters",
        "defaults < --config file < --set items < explicit options (see docs/config.md)",
    )
    group.add_argument(
        "--config",
        dest="config_file",
        metavar="FILE",
        default=None,  # read (and checked) before the command runs
        help="YAML (.yaml/.yml) or TOML (.toml) parameter file: sections planner, sensing, "
        "scenario, guarantee and the command's own options (e.g. bench: {crowd: {episodes: 50}})",
    )
    group.add_argument(
        "--set",
        dest="set_items",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="set one parameter, dotted key, YAML value (e.g. planner.delta=0.02, "
        "sensing.mode=tracker); repeatable, applied after --config",
    )


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[tuple[list[str], Any]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield [name], sub
                for path, inner in _subparsers(sub):
                    yield [name, *path], inner


def _commands(parser: argparse.ArgumentParser) -> dict[tuple[str, ...], argparse.ArgumentParser]:
    """The leaf commands (parsers with a handler) by command path (``("bench", "crowd")``)."""
    out: dict[tuple[str, ...], argparse.ArgumentParser] = {}
    for path, sub in _subparsers(parser):
        has_sub = any(isinstance(a, argparse._SubParsersAction) for a in sub._actions)
        if not has_sub and "func" in sub._defaults:
            out[tuple(path)] = sub
    return out


def install_parameter_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config`` and ``--set`` to every leaf command of ``parser`` that lacks them."""
    for sub in _commands(parser).values():
        if not any(a.dest == "config_file" for a in sub._actions):
            add_parameter_options(sub)


def _option_key(action: argparse.Action) -> str:
    longs = [s for s in action.option_strings if s.startswith("--")]
    name = longs[0][2:] if longs else action.dest
    return name.replace("-", "_")


def _explicit_dests(parser: argparse.ArgumentParser, argv: Sequence[str]) -> set[str]:
    """Destinations given explicitly in ``argv`` (parsed again with every default suppressed)."""
    saved: list[tuple[argparse.Action, Any]] = []
    parsers = [parser] + [sub for _, sub in _subparsers(parser)]
    positional = {}
    for p in parsers:
        for action in p._actions:
            if not action.option_strings:  # positionals: given when not at their default
                positional[action.dest] = action.default
                continue
            saved.append((action, action.default))
            action.default = argparse.SUPPRESS
    try:
        ns, _ = parser.parse_known_args(list(argv))
    finally:
        for action, default in saved:
            action.default = default
    dests = {a.dest for p in parsers for a in p._actions if a.option_strings}
    given = {k for k in vars(ns) if k in dests}
    return given | {k for k, d in positional.items() if hasattr(ns, k) and getattr(ns, k) != d}


def _command_path(args: argparse.Namespace) -> tuple[str, ...]:
    path = [args.command] if getattr(args, "command", None) else []
    if getattr(args, "bench_command", None):
        path.append(args.bench_command)
    return tuple(path)


def _convert_one(action: argparse.Action, value: Any, key: str) -> Any:
    if isinstance(value, list | tuple):
        text = ",".join(str(v) for v in value)
    elif isinstance(value, bool):
        text = "true" if value else "false"
    else:
        text = str(value)
    result: Any = text
    if action.type is not None and callable(action.type):
        try:
            result = action.type(text)
        except (argparse.ArgumentTypeError, ValueError, TypeError) as exc:
            raise ConfigError(f"{key}: {exc}") from None
    if action.choices is not None and result not in action.choices:
        choices = ", ".join(map(str, action.choices))
        raise ConfigError(f"{key}: must be one of {choices}, got {value!r}")
    return result


def _option_value(action: argparse.Action, value: Any, key: str) -> Any:
    """A command-section value converted and checked as the option would be."""
    if action.nargs == 0:  # store_true / store_false / store_const
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        return action.const if value else action.default
    if value is None:
        if action.default is None:
            return None
        raise ConfigError(f"{key}: must be set to a value, got null")
    if isinstance(action, argparse._AppendAction | argparse._ExtendAction):
        items = list(value) if isinstance(value, list | tuple) else [value]
        out: list[Any] = []
        for item in items:
            conv = _convert_one(action, item, key)
            if isinstance(action, argparse._ExtendAction) and isinstance(conv, list):
                out.extend(conv)
            else:
                out.append(conv)
        return out
    return _convert_one(action, value, key)


def resolve_parameters(
    parser: argparse.ArgumentParser, args: argparse.Namespace, argv: Sequence[str]
) -> None:
    """Read ``--config`` and ``--set`` into ``args``; apply the command section to the options.

    Sets ``args.parameters`` (the merged mapping of sections),
    ``args.explicit_options`` (destinations given on the command line) and
    ``args.resolved_config`` (filled by :func:`config_section`). Options named
    in the command section take the file's value unless given explicitly.
    Raises :class:`ConfigError` naming the key.
    """
    doc: dict[str, Any] = {}
    path = getattr(args, "config_file", None)
    if path:
        doc = load_parameters(path)
    merge_parameters(doc, parse_set_options(getattr(args, "set_items", None) or []), "--set")
    commands = _commands(parser)
    roots = sorted({p[0] for p in commands} | set(CONFIG_SECTIONS))
    for name in doc:
        if name not in roots:
            close = difflib.get_close_matches(str(name), roots, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; valid sections: {roots}"
            raise ConfigError(f"unknown section {name!r}{hint}")
    explicit = _explicit_dests(parser, argv)
    args.parameters = doc
    args.explicit_options = explicit
    args.resolved_config = {}
    cmd = _command_path(args)
    sub = commands.get(cmd)
    if sub is None:
        return
    section: Any = doc
    for part in cmd:
        section = section.get(part, {}) if isinstance(section, Mapping) else None
        if section is None:
            break
    key = ".".join(cmd)
    if section is None or not isinstance(section, Mapping):
        raise ConfigError(f"{key}: must be a mapping of options to values, got {section!r}")
    options = {
        _option_key(a): a
        for a in sub._actions
        if a.dest not in (*_OWN_DESTS, "help") and not isinstance(a, argparse._HelpAction)
    }
    for name, value in section.items():
        action = options.get(str(name))
        if action is None:
            close = difflib.get_close_matches(str(name), list(options), n=1, cutoff=0.6)
            hint = (
                f" (did you mean '{key}.{close[0]}'?)"
                if close
                else f"; valid keys: {', '.join(sorted(options))}"
            )
            raise ConfigError(f"unknown key '{key}.{name}'{hint}")
        converted = _option_value(action, value, f"{key}.{name}")  # checked even if overridden
        if action.dest not in explicit:
            setattr(args, action.dest, converted)


OptionMap = Mapping[str, str | tuple[str, Callable[[Any], Any]]]


@typing.overload
def config_section(
    args: argparse.Namespace, section: str, base: type[T], options: OptionMap | None = None
) -> T: ...
@typing.overload
def config_section(
    args: argparse.Namespace, section: str, base: T, options: OptionMap | None = None
) -> T: ...
def config_section(
    args: argparse.Namespace,
    section: str,
    base: Any,
    options: OptionMap | None = None,
) -> Any:
    """The config dataclass of ``section``: base < option defaults < file/--set < explicit options.

    ``options`` maps field names (dotted for nested fields, ``"sqp.line_search"``)
    to the ``args`` destinations of the options that set them, or to
    ``(destination, convert)`` when the option's value needs converting to
    the field's (``("no_prune", lambda v: not v)``); an option's
    default counts only where the file does not set the field, an option given
    explicitly always wins. ``None`` option values are left out. The result is
    recorded in ``args.resolved_config[section]``.
    """
    params = getattr(args, "parameters", None) or {}
    explicit = getattr(args, "explicit_options", None)
    data: dict[str, Any] = {}
    low: dict[str, Any] = {}
    high: dict[str, Any] = {}
    for field_path, spec in (options or {}).items():
        dest, convert = (spec, None) if isinstance(spec, str) else spec
        value = getattr(args, dest, None)
        if value is None:
            continue
        if convert is not None:
            value = convert(value)
        target = high if explicit is None or dest in explicit else low
        merge_parameters(target, _nested(field_path, value))
    merge_parameters(data, low)
    file_part = params.get(section)
    if file_part is not None and not isinstance(file_part, Mapping):
        raise ConfigError(f"{section}: must be a mapping of keys to values, got {file_part!r}")
    merge_parameters(data, _copy(file_part or {}))
    merge_parameters(data, high)
    result = config_from_dict(base, data, section)
    for field_path, spec in (options or {}).items():  # the options now show what ran
        if isinstance(spec, str):
            shown: Any = result
            for part in field_path.split("."):
                shown = getattr(shown, part)
            setattr(args, spec, shown)
    if not hasattr(args, "resolved_config"):
        args.resolved_config = {}
    args.resolved_config[section] = config_to_dict(result)
    return result


def _nested(path: str, value: Any) -> dict[str, Any]:
    out: Any = value
    for part in reversed(path.split(".")):
        out = {part: out}
    return dict(out)


def _copy(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _copy(v) if isinstance(v, Mapping) else v for k, v in data.items()}


def recorded_config(args: argparse.Namespace) -> dict[str, Any]:
    """The configuration a command ran with, for its reports.

    ``{"command": "bench crowd", "options": {every option's final value},
    "config_file": path or None, "set": [...], <section>: {every field}, ...}``.
    """
    skip = {"func", "argv", "parameters", "explicit_options", "resolved_config", *_OWN_DESTS}
    skip |= {"command", "bench_command"}
    options = {k: plain_data(v) for k, v in sorted(vars(args).items()) if k not in skip}
    options = {k: v for k, v in options.items() if not callable(v)}
    return {
        "command": " ".join(["sqpnav", *_command_path(args)]),
        "config_file": getattr(args, "config_file", None),
        "set": list(getattr(args, "set_items", None) or []),
        "options": options,
        **getattr(args, "resolved_config", {}),
    }
