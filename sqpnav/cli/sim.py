"""Command-line pieces for ``sqpnav bench crowd``, ``sqpnav bench guarantee`` and ``sqpnav render``.

``sqpnav.cli.main`` calls :func:`register_crowd` and :func:`register_guarantee`
on the ``bench`` sub-command's subparsers and :func:`register_render` on the
top-level subparsers; each sets ``func`` to a handler that takes the parsed
arguments and returns an exit code (0 ok, 1 a failed check, 2 bad arguments or
configuration). Option values are checked while parsing (see the option types
of :mod:`sqpnav.cli.options`); combinations that only the scenario can judge (e.g.
``--scenario corridor --humans 5``) are checked before the first episode runs.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import IO, Any

from sqpnav.cli.options import (
    MAX_COUNT,
    MAX_HORIZON,
    MAX_NOISE,
    MAX_PEOPLE,
    MAX_SEED,
    ParagraphFormatter,
    ProgressBar,
    console,
    fail,
    float_in,
    input_file,
    int_at_least,
    int_list,
    max_workers,
    output_file,
    risk_level,
    solver_name,
    write_json,
)
from sqpnav.cli.parameters import config_section, recorded_config
from sqpnav.config_files import config_from_dict, config_to_dict
from sqpnav.errors import ConfigError, SqpnavError
from sqpnav.models import model_names
from sqpnav.sim.planners import available_planners, parse_planners
from sqpnav.sim.scenarios import (
    HUMAN_MODELS,
    SCENARIOS,
    Scenario,
    get_scenario,
    replay_scenario,
    scenario_names,
)
from sqpnav.sim.sensing import SENSING_MODES, SensingConfig

__all__ = [
    "SUMMARY_FIELDS",
    "crowd_command",
    "guarantee_command",
    "markdown_table",
    "register_crowd",
    "register_guarantee",
    "register_render",
    "render_command",
]

#: Columns of the summary table (each metric also has a ``<name>_ci`` pair in the JSON).
SUMMARY_FIELDS = (
    "success",
    "collision",
    "timeout",
    "unavoidable",
    "avoidable_collision",
    "wall_collision",
    "nav_time",
    "path_length",
    "spl",
    "min_distance",
    "danger_frequency",
    "intrusion_time",
    "min_ttc",
    "min_wall_distance",
    "path_irregularity",
    "jerk",
    "plan_ms_median",
    "plan_ms_p95",
    "plan_ms_max",
    "solver_failures",
    "fallbacks",
)

_PLANNERS_HELP = (
    "planners: sqp (the chance-constrained SQP planner), deterministic (the same SQP "
    "with delta -> 0.5: mean-only avoidance), sampling (the sampling MPC baseline), orca "
    "(CrowdNav's holonomic ORCA robot), straight (straight to the goal, ignoring everyone)"
)

_METRICS_HELP = """\
Metrics per episode: outcome (success / collision / timeout), nav_time [s],
path_length [m], spl (success weighted by path length), min_distance [m]
(smallest surface clearance to a human, negative at a collision),
danger_frequency (share of steps with clearance < 0.2 m), intrusion_time [s]
(personal-space intrusion: time with clearance < 0.45 m), min_ttc [s] (smallest
time to collision with a person at current velocities, capped at 10 s),
wall_collision (ended in a wall collision), min_wall_distance [m] (smallest
clearance to the walls), path_irregularity [rad/m] (turning beyond the route's
per metre, docs/walls.md), jerk [m/s^3], plan_ms_median / _p95 / _max
[ms] (policy wall time per step), plan_cpu_ms_median / _p95 / _max [ms] (its
CPU time: the clock of the SQP policy's time budget, dt/2 by default),
solver_failures (steps whose planner status
was not solved), fallbacks."""


# ---------------------------------------------------------------- option types


def _scenario_list(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",")]
    known = scenario_names()
    if any(not s for s in names):
        raise argparse.ArgumentTypeError(
            f"must be comma-separated scenario names ({', '.join(known)}), got {text!r}"
        )
    bad = [s for s in names if s not in known]
    if bad:
        raise argparse.ArgumentTypeError(
            f"unknown scenario {', '.join(map(repr, bad))}; available: {', '.join(known)}"
        )
    return names


def _record_dir(text: str) -> str:
    """A directory MCAP recordings can be written to (created if missing)."""
    try:
        import mcap  # noqa: F401
    except ImportError:
        raise argparse.ArgumentTypeError(
            "needs the mcap package: pip install 'sqpnav[ros]'"
        ) from None
    path = Path(text)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot create directory {text!r}: {exc}") from None
    if not path.is_dir() or not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"must be a writable directory, got {text!r}")
    return str(path)


def _scenario_name(text: str) -> str:
    if "," in text:
        raise argparse.ArgumentTypeError(f"must be one scenario name, got {text!r}")
    return _scenario_list(text)[0]


def _planners(args: argparse.Namespace, single: bool = False) -> list[str]:
    """The planners of ``--planner`` (default: every available one), checked.

    Checked in the handler rather than while parsing, so that parsers built by
    other programs around :func:`register_crowd` get the exit status back.
    Raises :class:`SqpnavError` naming the option and the value.
    """
    if args.planner is None:
        planners = available_planners()
        if not planners:
            raise SqpnavError("no planner is available in this installation")
        return planners
    try:
        planners = parse_planners(str(args.planner))
    except ConfigError as exc:
        raise SqpnavError(f"argument --planner: {exc} (got {args.planner!r})") from None
    if single and len(planners) != 1:
        raise SqpnavError(f"argument --planner: must be one planner name, got {args.planner!r}")
    return planners


def _scenarios_help() -> str:
    return "; ".join(f"{n}: {SCENARIOS[n].description}" for n in scenario_names())


def _add_scenario_args(p: argparse.ArgumentParser, multi: bool) -> None:
    p.add_argument(
        "--scenario",
        default=None,
        type=_scenario_list if multi else _scenario_name,
        metavar="NAME[,NAME...]" if multi else "NAME",
        help=("scenarios, comma-separated" if multi else "scenario")
        + " (default: circle_crossing, or only the --replay-file): "
        + _scenarios_help(),
    )
    p.add_argument(
        "--replay-file",
        default=None,
        metavar="FILE",
        type=input_file,
        help="also run a replay scenario over this ETH/UCY-format file (lines 'frame "
        "pedestrian x y' in metres, 0.4 s per annotation step, frame ids per step inferred); "
        "see docs/recorded_people.md",
    )
    p.add_argument(
        "--humans",
        default=None,
        type=int_list(0, MAX_PEOPLE) if multi else int_at_least(0, MAX_PEOPLE),
        metavar="M[,M...]" if multi else "M",
        help=f"number of humans, 0..{MAX_PEOPLE}"
        + (", comma-separated for a density sweep (e.g. 5,10,20)" if multi else "")
        + "; default: the scenario's (5 for the crossings, 2 for corridor, which needs 2, "
        "4 for narrow_passage)",
    )
    p.add_argument(
        "--human-model",
        # replay needs recorded trajectories, which only the Python API can pass
        choices=tuple(m for m in HUMAN_MODELS if m != "replay"),
        default=None,
        help="override the scenario's crowd model (default: the scenario's; orca for all "
        "but corridor, which uses cv_noise; replayed trajectories: Python API only)",
    )
    p.add_argument(
        "--robot-model",
        choices=model_names(),
        default=None,
        help="the robot's kinematics, which the sqp and deterministic planners also plan "
        "with: crowdnav_unicycle (CrowdNav's unicycle: turn, then move; the default), "
        "unicycle (sqpnav's: move, then turn), arc_unicycle (the exact arc), holonomic "
        "(velocity inputs, speed limit v_max), unicycle_accel (acceleration inputs; v and "
        "omega are states) (default: the scenario's, crowdnav_unicycle; see docs/models.md)",
    )
    p.add_argument(
        "--visible",
        action="store_true",
        help="humans see and react to the robot (default: the scenario's; invisible, as "
        "in CrowdNav's test, except narrow_passage)",
    )
    p.add_argument(
        "--sensing",
        choices=SENSING_MODES,
        default="ground_truth",
        help="what the planners get: ground_truth (true human states) or tracker "
        "(noisy position detections through sqpnav.tracking's tracker) (default: %(default)s)",
    )
    p.add_argument(
        "--detection-std",
        type=float_in(0.0, MAX_NOISE),
        default=0.1,
        help=f"tracker sensing: detection noise per axis [m], in [0, {MAX_NOISE:g}] "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--detection-range",
        type=float_in(0.0, 1e6),
        default=None,
        help="people farther than this from the robot are not sensed [m], in [0, 1e6] "
        "(default: no limit)",
    )
    p.add_argument(
        "--miss-probability",
        type=float_in(0.0, 1.0),
        default=0.0,
        help="tracker sensing: chance that a person in range is missed in a step, in [0, 1) "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--q-pos",
        type=float_in(0.0, MAX_NOISE),
        default=0.05,
        help=f"position process noise of the prediction [m per step], in [0, {MAX_NOISE:g}] "
        "(default: %(default)s, sqpnav demo's)",
    )
    p.add_argument(
        "--q-vel",
        type=float_in(0.0, MAX_NOISE),
        default=0.2,
        help=f"velocity process noise of the prediction [m/s per step], in [0, {MAX_NOISE:g}] "
        "(default: %(default)s, sqpnav demo's)",
    )


# ---------------------------------------------------------------- bench crowd


def register_crowd(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``crowd`` (CrowdNav-compatible crowd benchmark) to ``sqpnav bench``'s subparsers."""
    p = subparsers.add_parser(
        "crowd",
        help="crowd navigation benchmark (CrowdNav-compatible protocol)",
        formatter_class=ParagraphFormatter,
        description=(
            "Run planners on crowd scenarios, every (scenario, humans, planner) on the same\n"
            "episodes, and report outcome rates and metrics with 95% confidence intervals\n"
            "(Wilson for rates, Student t for means).\n\n" + _METRICS_HELP + "\n\n"
            "stdout: a table per (planner, scenario, humans) with the rates and their CIs;\n"
            "the progress bar goes to stderr.\n\n"
            "--json: {summary: one row per (planner, scenario, humans) with planner,\n"
            "scenario, humans, episodes, total_steps, every metric above (rates for the\n"
            "outcomes; nav_time over successes) and its <metric>_ci [low, high];\n"
            "episodes: one row per episode (planner, scenario, humans, episode, seed, steps,\n"
            "has_status and the metrics); plan_ms, plan_cpu_ms: each episode's plan wall and\n"
            "CPU times [ms], aligned with episodes; config: {scenarios, planners, episodes,\n"
            "seed_offset, sensing, command, config_file, set, options, planner_configs\n"
            "(the full PlannerConfig of each SQP policy), budget_clock}}. Undefined numbers\n"
            "are null.\n"
            "The file is rewritten (atomically) as episodes finish and on Ctrl-C; rerunning\n"
            "the same command runs only the episodes it does not hold yet.\n\n"
            "--csv: the episode rows. --plot: bar charts of the rates and nav_time with CIs.\n\n"
            "Exit code: 0 done, 2 bad option, 130 interrupted (finished episodes kept)."
        ),
    )
    _add_scenario_args(p, multi=True)
    p.add_argument(
        "--episodes",
        type=int_at_least(1, MAX_COUNT),
        default=500,
        metavar="K",
        help=f"episodes per planner, scenario and number of humans, 1..{MAX_COUNT} "
        "(default: %(default)s, "
        "CrowdNav's test set)",
    )
    p.add_argument(
        "--planner",
        default=None,
        metavar="NAME[,NAME...]",
        help="comma-separated " + _PLANNERS_HELP + " (default: all available)",
    )
    p.add_argument(
        "--seed-offset",
        type=int_at_least(0, MAX_SEED),
        default=0,
        metavar="I",
        help=f"index of the first episode, 0..{MAX_SEED}: episode i uses seed seed_base + I + i "
        "(seed_base 1000 for the CrowdNav layouts, 0 for corridor) (default: %(default)s)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int_at_least(1, max_workers()),
        default=None,
        metavar="W",
        help=f"process-pool size, 1..{max_workers()} (4 per CPU) (default: the CPU count)",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on this Dask scheduler instead of a local pool, e.g. "
        "tcp://127.0.0.1:8786 (needs sqpnav[dask])",
    )
    p.add_argument(
        "--json",
        dest="json_out",
        default=None,
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="write summary, episodes and config as JSON; '-' = stdout (the table goes to stderr)",
    )
    p.add_argument(
        "--csv",
        dest="csv_out",
        default=None,
        metavar="PATH",
        type=output_file(),
        help="write the per-episode rows as CSV",
    )
    p.add_argument(
        "--markdown",
        dest="markdown_out",
        default=None,
        metavar="PATH",
        type=output_file(),
        help="write the summary table as Markdown (rates and time with their 95%% CIs, "
        "the wall and comfort metrics)",
    )
    p.add_argument(
        "--plot",
        dest="plot_out",
        default=None,
        metavar="PATH",
        type=output_file(needs="matplotlib", image=True),
        help="write a metrics bar chart (format from the suffix, e.g. .png; needs matplotlib)",
    )
    p.add_argument(
        "--record",
        dest="record_dir",
        default=None,
        metavar="DIR",
        type=_record_dir,
        help="also write every episode to DIR as a ROS 2 MCAP file "
        "(<planner>_<scenario>_h<M>_ep<index>.mcap: /odom, /cmd_vel, /tf, /plan, /local_plan, "
        "/tracked_people, /predicted_people, /map; see docs/ros2.md; needs sqpnav[ros])",
    )
    p.add_argument(
        "--budget-clock",
        choices=("cpu", "work"),
        default="cpu",
        help="clock of the SQP policies' time budget: cpu = the planning thread's CPU time; "
        "work = an estimate of each QP solve's work from its iterations and size, so the "
        "same seeds give the same episodes on any machine and under any load "
        "(see docs/crowd_benchmark.md) (default: %(default)s)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=crowd_command)
    return p


def _scenarios(args: argparse.Namespace, multi: bool) -> list[Scenario]:
    """The scenarios of ``--scenario`` × ``--humans`` with the overrides applied.

    Raises :class:`SqpnavError` naming the options when a combination is invalid.
    """
    replay_file = getattr(args, "replay_file", None)
    if args.scenario is None:
        names = [] if replay_file else ["circle_crossing"]
    else:
        names = args.scenario if isinstance(args.scenario, list) else [args.scenario]
    if isinstance(args.humans, str):  # a Namespace built by hand
        humans: list[int | None] = list(int_list(0)(args.humans))
    elif isinstance(args.humans, list):
        humans = list(args.humans)
    else:
        humans = [args.humans]
    out = []
    for name in names:
        for h in humans:
            over: dict[str, Any] = {}
            if h is not None:
                over["humans"] = h
            if args.human_model is not None:
                over["human_model"] = args.human_model
            if args.visible:
                over["robot_visible"] = True
            if getattr(args, "robot_model", None) is not None:
                over["robot_model"] = args.robot_model
            try:  # the file's scenario section, then the options
                data = {**_file_section(args, "scenario"), **over}
                out.append(config_from_dict(get_scenario(name), data, "scenario"))
            except ConfigError as exc:
                opts = f"--scenario {name}" + (f" --humans {h}" if h is not None else "")
                raise SqpnavError(f"{opts}: {exc}") from None
    if replay_file:
        try:
            sc = replay_scenario(replay_file)
            sc.generate(0)  # reads the file: a bad file fails here, naming the line
        except SqpnavError as exc:
            raise SqpnavError(f"--replay-file {replay_file}: {exc}") from None
        out.append(sc)
    if not multi and len(out) != 1:
        raise SqpnavError("give one of --scenario and --replay-file")
    return out


def _file_section(args: argparse.Namespace, name: str) -> dict[str, Any]:
    """Section ``name`` of the ``--config`` file and ``--set`` items (empty when absent)."""
    part = (getattr(args, "parameters", None) or {}).get(name)
    if part is None:
        return {}
    if not isinstance(part, dict):
        raise SqpnavError(f"{name}: must be a mapping of keys to values, got {part!r}")
    return part


def _sensing(args: argparse.Namespace) -> SensingConfig:
    """The sensing settings.

    Defaults < ``sensing`` section < --sensing/--q-pos/--q-vel,
    --detection-std/--detection-range/--miss-probability.
    """
    try:
        return config_section(
            args,
            "sensing",
            SensingConfig,
            {
                "mode": "sensing",
                "q_pos": "q_pos",
                "q_vel": "q_vel",
                "detection_std": "detection_std",
                "detection_range": "detection_range",
                "miss_probability": "miss_probability",
            },
        )
    except ConfigError as exc:
        raise SqpnavError(str(exc)) from None


def _planner_options(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """PlannerConfig overrides of the ``planner`` section for the sqp and deterministic policies.

    Checked as a whole :class:`~sqpnav.config.PlannerConfig` first (one-line
    error naming the key); only the fields the section sets are passed on, so
    that the policies keep the values they derive from the scenario (horizon,
    dt, radius, bounds). ``deterministic`` keeps its own ``delta``.
    """
    data = _file_section(args, "planner")
    if not data:
        return {}
    from sqpnav.config import PlannerConfig

    cfg = config_from_dict(PlannerConfig, data, "planner")
    over = {k: getattr(cfg, k) for k in data}
    return {"sqp": over, "deterministic": {k: v for k, v in over.items() if k != "delta"}}


def _planner_configs(
    planners: list[str], scenarios: list[Scenario], options: dict[str, dict[str, Any]]
) -> dict[str, Any]:
    """The full PlannerConfig each SQP-based policy runs with, per ``planner/scenario``."""
    from sqpnav.sim.planners import make_policy

    out: dict[str, Any] = {}
    for p in planners:
        if p not in ("sqp", "deterministic"):
            continue
        for sc in scenarios:
            policy = make_policy(p, sc, options.get(p))
            cfg = getattr(getattr(policy, "planner", None), "config", None)
            if cfg is not None:
                out[f"{p}/{sc.name}/{sc.humans}"] = config_to_dict(cfg)
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}" if abs(v) < 100 else f"{v:.1f}"
    return str(v)


_TABLE_COLUMNS = (
    ("planner", "planner"),
    ("scenario", "scenario"),
    ("humans", "M"),
    ("episodes", "eps"),
    ("success", "success"),
    ("collision", "collision"),
    ("timeout", "timeout"),
    ("unavoidable", "unavoid."),
    ("nav_time", "time (s)"),
    ("spl", "SPL"),
    ("min_distance", "dmin (m)"),
    ("danger_frequency", "danger"),
    ("plan_ms_median", "plan ms"),
    ("plan_ms_p95", "p95 ms"),
    ("solver_failures", "unsolved"),
    ("fallbacks", "fallback"),
)
_CI_COLUMNS = ("success", "collision", "timeout", "nav_time")


#: columns of the Markdown summary (``--markdown``): key, header, with the 95 % CI
_MARKDOWN_COLUMNS = (
    ("success", "success", True),
    ("collision", "collision", True),
    ("wall_collision", "wall coll.", False),
    ("timeout", "timeout", False),
    ("nav_time", "nav time [s]", True),
    ("spl", "SPL", False),
    ("min_distance", "min dist [m]", False),
    ("danger_frequency", "danger", False),
    ("intrusion_time", "intrusion [s]", True),
    ("min_ttc", "min TTC [s]", False),
    ("min_wall_distance", "min wall [m]", False),
    ("path_irregularity", "irregularity [rad/m]", False),
    ("plan_ms_median", "plan ms", False),
    ("plan_ms_p95", "p95 ms", False),
    ("plan_cpu_ms_p95", "p95 CPU ms", False),
)


def markdown_table(summary: list[dict[str, Any]]) -> str:
    """The summary rows as a Markdown table (one row per planner, scenario and humans)."""
    head = ["planner", "scenario", "M", "episodes"] + [h for _, h, _ in _MARKDOWN_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for row in summary:
        cells = [str(row["planner"]), f"`{row['scenario']}`", str(row["humans"])]
        cells.append(str(row.get("episodes", "")))
        for key, _, with_ci in _MARKDOWN_COLUMNS:
            text = _fmt(row.get(key))
            ci = row.get(f"{key}_ci")
            if with_ci and ci and ci[0] is not None:
                text += f" [{_fmt(ci[0])}, {_fmt(ci[1])}]"
            cells.append(text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _print_table(summary: list[dict[str, Any]], file: IO[str] | None = None) -> None:
    """The summary table on ``file`` (default: stdout)."""
    stream = sys.stdout if file is None else file

    def cell(s: dict[str, Any], key: str) -> str:
        text = _fmt(s.get(key))
        ci = s.get(f"{key}_ci")
        if key in _CI_COLUMNS and ci and ci[0] is not None:
            text += f"\n[{_fmt(ci[0])}, {_fmt(ci[1])}]"
        return text

    try:
        from rich.table import Table
    except ImportError:
        print("  ".join(label for _, label in _TABLE_COLUMNS), file=stream)
        for s in summary:
            print("  ".join(cell(s, k).replace("\n", " ") for k, _ in _TABLE_COLUMNS), file=stream)
        return
    table = Table(title="crowd benchmark (95% CI in brackets: Wilson for rates, t for time)")
    for key, label in _TABLE_COLUMNS:
        if key in ("planner", "scenario"):
            table.add_column(label, justify="left", no_wrap=True)
        else:
            table.add_column(label, justify="right")
    for s in summary:
        table.add_row(*(cell(s, k) for k, _ in _TABLE_COLUMNS))
    width = max(150, shutil.get_terminal_size((150, 24)).columns)
    console(file=stream, width=width).print(table)


#: the report fields that say which episodes a results file holds (resume needs them equal)
_RUN_FIELDS = (
    "scenarios",
    "planners",
    "episodes",
    "seed_offset",
    "sensing",
    "planner_configs",
    "budget_clock",
)
#: the value of a run field that reports written before it existed hold
_RUN_DEFAULTS = {"budget_clock": "cpu"}


def _episode_key(row: dict[str, Any]) -> tuple[Any, ...]:
    return (row["planner"], row["scenario"], row["humans"], row["episode"])


def _crowd_resume(path: str, run: dict[str, Any]) -> dict[tuple[Any, ...], dict[str, Any]]:
    """The episodes of an earlier run of the same command saved in ``path`` (by key).

    Raises :class:`SqpnavError` when ``path`` holds something else (not a report,
    or a report of other scenarios, planners, episodes or settings).
    """
    p = Path(path)
    if not p.exists() or os.path.realpath(p) == os.path.realpath(os.devnull):
        return {}
    if not p.is_file():
        raise SqpnavError(f"argument --json: {path!r} is not a regular file")
    try:
        report = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SqpnavError(f"argument --json: cannot resume from {path!r}: {exc}") from None
    if not isinstance(report, dict):
        raise SqpnavError(f"argument --json: {path!r} exists and is not a bench crowd report")
    episodes = report.get("episodes")
    config = report.get("config")
    if not isinstance(episodes, list) or not isinstance(config, dict):
        raise SqpnavError(f"argument --json: {path!r} exists and is not a bench crowd report")
    theirs = {k: config.get(k, _RUN_DEFAULTS.get(k)) for k in _RUN_FIELDS}
    ours = json.loads(json.dumps(_json_ready(run)))
    if theirs != ours:
        differ = [k for k in _RUN_FIELDS if theirs.get(k) != ours.get(k)]
        raise SqpnavError(
            f"argument --json: {path!r} holds a bench crowd run with other "
            f"{', '.join(differ)}; delete it or write to another file"
        )
    from sqpnav.sim.runner import restore_step_times

    rows: list[dict[str, Any]] = []
    for row in episodes:
        if not isinstance(row, dict) or any(k not in row for k in ("planner", "scenario")):
            raise SqpnavError(f"argument --json: {path!r} has malformed episode rows")
        # undefined numbers were saved as null: back to NaN for the summary
        rows.append({k: (float("nan") if v is None else v) for k, v in row.items()})
    restore_step_times(rows, report)
    return {_episode_key(r): r for r in rows}


def _json_ready(x: Any) -> Any:
    from sqpnav.cli.options import _finite_or_none

    return _finite_or_none(x)


def crowd_command(args: argparse.Namespace) -> int:
    """Handler of ``sqpnav bench crowd``: run, print the table, write the reports.

    With ``--json FILE`` the episodes are saved as they finish (atomically, at most
    every second, and once more on Ctrl-C), and a rerun of the same command resumes:
    the episodes already in FILE are not run again.
    """
    from sqpnav.sim.runner import (
        dask_executor,
        make_tasks,
        public_rows,
        run_sweep,
        step_times,
        summarize,
    )

    prog = "sqpnav bench crowd"
    json_file = args.json_out if args.json_out and args.json_out != "-" else None
    try:
        scenarios = _scenarios(args, multi=True)
        planners = _planners(args)
        if args.episodes < 1:  # a Namespace built by hand
            raise SqpnavError(f"--episodes must be >= 1, got {args.episodes}")
        if args.workers is not None and args.workers < 1:
            raise SqpnavError(f"--workers must be >= 1, got {args.workers}")
        sensing = _sensing(args)
        planner_options = _planner_options(args)
        budget_clock = getattr(args, "budget_clock", "cpu")
        if budget_clock != "cpu":  # the SQP-based policies' time budget on that clock
            for name in ("sqp", "deterministic"):
                planner_options[name] = {
                    **planner_options.get(name, {}),
                    "budget_clock": budget_clock,
                }
        record_dir = getattr(args, "record_dir", None)
        recorder = None
        if record_dir is not None:
            from sqpnav.ros.record import record_task

            recorder = record_task
        tasks = make_tasks(
            scenarios,
            planners,
            args.episodes,
            args.seed_offset,
            sensing,
            planner_options,
            record_dir=record_dir,
            recorder=recorder,
        )
        planner_configs = _planner_configs(planners, scenarios, planner_options)
        run = {
            "scenarios": [sc.to_dict() for sc in scenarios],
            "planners": planners,
            "episodes": args.episodes,
            "seed_offset": args.seed_offset,
            "sensing": sensing.to_dict(),
            "planner_configs": planner_configs,
            "budget_clock": budget_clock,
        }
        done = _crowd_resume(json_file, run) if json_file else {}
        order = {
            (t.planner, t.scenario.name, t.scenario.humans, t.index): i for i, t in enumerate(tasks)
        }
        todo = [t for t, key in zip(tasks, order, strict=True) if key not in done]

        def report_of(rows: list[dict[str, Any]]) -> dict[str, Any]:
            rows = sorted(rows, key=lambda r: order.get(_episode_key(r), len(order)))
            return {
                "summary": summarize(rows),
                "episodes": public_rows(rows),
                # per-episode plan times [ms], aligned with episodes (resume and summary)
                **step_times(rows),
                "config": {**run, **recorded_config(args), "record_dir": record_dir},
            }

        last = [time.monotonic()]

        def save(force: bool) -> None:
            if json_file and (force or time.monotonic() - last[0] >= 1.0):
                write_json(report_of(list(done.values())), json_file, indent=1)
                last[0] = time.monotonic()

        def on_rows(_idx: list[int], rows: list[dict[str, Any]]) -> None:
            for r in rows:
                done[_episode_key(r)] = r
            save(force=False)

        with contextlib.ExitStack() as stack:
            executor = None
            if args.scheduler:
                try:
                    executor = stack.enter_context(dask_executor(args.scheduler))
                except (OSError, ValueError, TypeError) as exc:
                    raise SqpnavError(
                        f"argument --scheduler: cannot connect to {args.scheduler!r}: {exc}"
                    ) from None
            workers = None if executor is not None else (args.workers or os.cpu_count() or 1)
            bar = stack.enter_context(
                ProgressBar(len(tasks), not args.no_progress and sys.stderr.isatty(), "episodes")
            )
            if len(todo) < len(tasks):
                bar.advance(len(tasks) - len(todo))
            try:
                run_sweep(
                    todo, executor=executor, workers=workers, progress=bar.advance, on_rows=on_rows
                )
            except KeyboardInterrupt:
                save(force=True)  # the finished episodes are kept; a rerun does the rest
                raise
    except SqpnavError as exc:
        return fail(prog, str(exc))
    except OSError as exc:
        return fail(prog, f"cannot write the output: {exc}")
    report = report_of(list(done.values()))
    summary = report["summary"]
    episodes = report["episodes"]
    _print_table(summary, sys.stderr if args.json_out == "-" else sys.stdout)
    try:
        if args.json_out:
            write_json(report, args.json_out, indent=1)
        if getattr(args, "markdown_out", None):
            Path(args.markdown_out).write_text(markdown_table(summary), encoding="utf-8")
        if args.csv_out:
            with open(args.csv_out, "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(episodes[0]))
                writer.writeheader()
                writer.writerows(episodes)
        if args.plot_out:
            from sqpnav.sim.render import plot_metrics

            plot_metrics(summary, args.plot_out)
    except (OSError, SqpnavError) as exc:
        return fail(prog, f"cannot write the output: {exc}")
    return 0


# ---------------------------------------------------------------- bench guarantee


def register_guarantee(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``guarantee`` (chance constraints vs humans that move as predicted) to ``bench``."""
    from sqpnav.sim.guarantee import GuaranteeConfig

    d = GuaranteeConfig()
    p = subparsers.add_parser(
        "guarantee",
        help="check the chance constraints against humans that move as predicted",
        formatter_class=ParagraphFormatter,
        description=(
            "Guarantee check: the chance constraints against the model they assume.\n\n"
            "Humans on CrowdNav's circle crossing (seeds 1000 + i) move exactly as the\n"
            "predictor assumes: constant velocity with per-step noise q_pos [m], q_vel\n"
            f"[m/s]; the robot (radius {d.robot_radius} m, humans {d.human_radius} m, "
            f"dt {d.dt} s, at most\n{d.max_steps} steps) senses their true states. "
            f"At every step that is a multiple of {d.check_every},\n"
            "each planned stage with a margin >= 0 is checked against --samples simulated\n"
            "futures of the crowd: the collision frequency\n"
            "must stay <= delta (mean over the constraints, and the 99.9% Clopper-Pearson\n"
            "lower bound of the worst one). Closed loop: the share of episodes with a\n"
            "collision is reported against delta_total = N * delta, the risk one plan\n"
            "spends on one person.\n\n"
            "stdout: the per-stage check, the closed-loop counts and PASS/FAIL; progress\n"
            "goes to stderr.\n\n"
            "--json: {config, checked, hits, mean_frequency, max_frequency,\n"
            "max_lower_bound, per_stage_frequency [N], episodes, collision_episodes,\n"
            "collision_rate, collision_rate_ci [low, high], success_episodes, delta,\n"
            "delta_total, unsolved_steps, steps, passed}.\n\n"
            "Exit code: 0 PASS, 1 FAIL, 2 bad option."
        ),
    )
    p.add_argument(
        "--episodes",
        type=int_at_least(1, MAX_COUNT),
        default=d.episodes,
        metavar="K",
        help=f"closed-loop episodes, 1..{MAX_COUNT} (default: %(default)s)",
    )
    p.add_argument(
        "--humans",
        type=int_at_least(1, MAX_PEOPLE),
        default=d.humans,
        metavar="M",
        help=f"humans per episode, 1..{MAX_PEOPLE} (default: %(default)s)",
    )
    p.add_argument(
        "--delta",
        type=risk_level,
        default=d.delta,
        help="collision probability allowed per constraint (stage and human), in (0, 0.5] "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--horizon",
        type=int_at_least(1, MAX_HORIZON),
        default=d.horizon,
        metavar="N",
        help=f"planning horizon in steps of {d.dt} s, 1..{MAX_HORIZON} (default: %(default)s)",
    )
    p.add_argument(
        "--q-pos",
        type=float_in(0.0, MAX_NOISE),
        default=d.q_pos,
        help="position noise of the humans and the prediction [m per step], in "
        f"[0, {MAX_NOISE:g}] "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--q-vel",
        type=float_in(0.0, MAX_NOISE),
        default=d.q_vel,
        help="velocity noise of the humans and the prediction [m/s per step], in "
        f"[0, {MAX_NOISE:g}] "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--samples",
        type=int_at_least(1, MAX_COUNT),
        default=d.samples,
        metavar="S",
        help=f"Monte Carlo futures per checked plan, 1..{MAX_COUNT} (default: %(default)s)",
    )
    p.add_argument(
        "--solver",
        default=d.solver,
        type=solver_name,
        help="QP solver of the planner (default: %(default)s)",
    )
    p.add_argument(
        "--seed-offset",
        type=int_at_least(0, MAX_SEED),
        default=d.seed_offset,
        metavar="I",
        help=f"index of the first episode, 0..{MAX_SEED}: episode i uses seed 1000 + I + i "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--json",
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="write the report as JSON; '-' = stdout (the text report goes to stderr)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=guarantee_command)
    return p


def guarantee_command(args: argparse.Namespace) -> int:
    """Handler of ``sqpnav bench guarantee``: 0 PASS, 1 FAIL, 2 bad configuration."""
    from sqpnav.sim.guarantee import GuaranteeConfig, run_guarantee_check

    prog = "sqpnav bench guarantee"
    names = ("episodes", "humans", "delta", "horizon", "q_pos", "q_vel", "samples", "solver")
    try:  # defaults < guarantee section < options
        cfg = config_section(
            args,
            "guarantee",
            GuaranteeConfig,
            {**{n: n for n in names}, "seed_offset": "seed_offset"},
        )
    except SqpnavError as exc:
        return fail(prog, str(exc))
    show = not args.no_progress and sys.stderr.isatty()

    def progress(i: int, n: int) -> None:
        if show:
            sys.stderr.write(f"\rguarantee check: episode {i}/{n}")
            if i == n:
                sys.stderr.write("\n")
            sys.stderr.flush()

    rep = run_guarantee_check(cfg, progress=progress)
    lo, hi = rep.collision_rate_ci
    text = (
        f"per-stage check: {rep.checked} constraints with margin >= 0, {cfg.samples} futures each\n"
        f"  collision frequency: mean {rep.mean_frequency:.5f}, worst {rep.max_frequency:.4f} "
        f"(99.9% lower bound {rep.max_lower_bound:.4f}) vs delta {rep.delta}\n"
        f"  per stage k=1..N: " + " ".join(f"{f:.4f}" for f in rep.per_stage_frequency) + "\n"
        f"closed loop: {rep.collision_episodes}/{rep.episodes} episodes with a collision "
        f"(rate {rep.collision_rate:.3f}, 95% CI [{lo:.3f}, {hi:.3f}]) vs delta_total "
        f"{rep.delta_total:.3f} per person per plan; {rep.success_episodes} reached the goal\n"
        f"result: {'PASS' if rep.passed else 'FAIL'}\n"
    )
    (sys.stderr if args.json == "-" else sys.stdout).write(text)
    if args.json:
        try:
            doc = rep.to_dict()
            doc["config"] = {**doc.get("config", {}), **recorded_config(args)}
            write_json(doc, args.json)
        except OSError as exc:
            return fail(prog, f"cannot write the output: {exc}")
    return 0 if rep.passed else 1


# ---------------------------------------------------------------- render


def register_render(subparsers: Any) -> argparse.ArgumentParser:
    """Add top-level ``render`` (episode animation, or metrics plot from a JSON report)."""
    p = subparsers.add_parser(
        "render",
        help="animate one episode (gif/mp4) or plot metrics from a bench crowd JSON",
        formatter_class=ParagraphFormatter,
        description=(
            "Run one episode of a scenario with one planner and write it as an animation\n"
            "(.gif with Pillow, .mp4 with ffmpeg): robot with heading, goal, numbered\n"
            "humans, walls, the robot's trail and, when the planner exposes them, its\n"
            "planned trajectory and the predicted 2-sigma ellipses. With --metrics, plot the rate\n"
            "and nav_time bar charts of a 'bench crowd --json' report instead (--out: any\n"
            "image format matplotlib writes). Needs matplotlib.\n\n"
            "Exit code: 0 written, 2 bad option."
        ),
    )
    _add_scenario_args(p, multi=False)
    p.add_argument(
        "--seed",
        "--seed-offset",
        dest="seed",
        type=int_at_least(0, MAX_SEED),
        default=0,
        metavar="I",
        help=f"episode index, 0..{MAX_SEED}: the episode bench crowd runs first with "
        "--seed-offset I "
        "(seed = seed_base + I; CrowdNav test case I for the crossings) (default: %(default)s)",
    )
    p.add_argument(
        "--planner",
        default="orca",
        help="one of the " + _PLANNERS_HELP + " (default: %(default)s)",
    )
    p.add_argument(
        "--out",
        default="episode.gif",
        metavar="PATH",
        type=output_file(needs="matplotlib"),
        help="output .gif or .mp4 (any image with --metrics) (default: %(default)s)",
    )
    p.add_argument(
        "--fps",
        type=int_at_least(1, 240),
        default=None,
        help="frames per second of the animation, 1..240 (default: real time, 1/dt)",
    )
    p.add_argument(
        "--metrics",
        default=None,
        metavar="JSON",
        type=input_file,
        help="plot this bench crowd JSON report instead of running an episode",
    )
    p.add_argument(
        "--mcap",
        default=None,
        metavar="FILE",
        help="animate this ROS 2 MCAP recording (bench crowd --record) instead of running an "
        "episode: /odom, /tracked_people, /local_plan, /predicted_people (needs sqpnav[ros])",
    )
    p.set_defaults(func=render_command)
    return p


def _crowd_summary(path: str) -> list[dict[str, Any]] | str:
    """The summary rows of a ``bench crowd`` JSON report, or an error message."""
    try:
        report = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        return f"cannot read {path!r}: {exc}"
    except json.JSONDecodeError as exc:
        return f"{path!r} is not a bench crowd JSON report (invalid JSON: {exc})"
    summary = report.get("summary") if isinstance(report, dict) else None
    keys = ("planner", "scenario", "humans")
    if (
        not isinstance(summary, list)
        or not summary
        or any(not isinstance(s, dict) or any(k not in s for k in keys) for s in summary)
    ):
        return (
            f"{path!r} is not a bench crowd JSON report "
            "(no summary rows with planner, scenario, humans)"
        )
    return summary


def _render_mcap(prog: str, args: argparse.Namespace) -> int:
    """``render --mcap FILE``: animate a recording from its topics."""
    from sqpnav.sim.render import render_episode

    try:
        from sqpnav.ros.read import read_recording, recording_to_log
    except ImportError as exc:
        return fail(
            prog, f"argument --mcap: needs the mcap packages: pip install 'sqpnav[ros]' ({exc})"
        )
    if not Path(args.mcap).is_file():
        return fail(prog, f"argument --mcap: no such file: {args.mcap!r}")
    try:
        rec = read_recording(args.mcap)
        log = recording_to_log(rec)
        meta = rec.metadata
        stages = [int(s) for s in meta.get("ellipse_stages", [])] or None
        what = (
            f"{meta.get('planner', '?')} on {meta.get('scenario', {}).get('name', '?')} "
            f"#{meta.get('episode', '?')}"
            if meta
            else Path(args.mcap).name
        )
        render_episode(
            log,
            args.out,
            fps=args.fps,
            title=f"{what} (from MCAP): {log.outcome} at {log.time:.2f} s",
            ellipse_stages=stages,
        )
    except (SqpnavError, OSError) as exc:
        return fail(prog, str(exc))
    print(f"wrote {args.out} from {args.mcap} ({log.steps} steps)")
    return 0


def render_command(args: argparse.Namespace) -> int:
    """Handler of ``sqpnav render``: animate an episode, or plot a JSON report's metrics."""
    from sqpnav.sim.planners import make_policy
    from sqpnav.sim.render import plot_metrics, render_episode
    from sqpnav.sim.world import run_episode

    prog = "sqpnav render"
    if args.metrics:
        summary = _crowd_summary(args.metrics)
        if isinstance(summary, str):
            return fail(prog, f"argument --metrics: {summary}")
        try:
            plot_metrics(summary, args.out)
        except (OSError, SqpnavError, ValueError) as exc:
            return fail(prog, f"cannot write {args.out!r}: {exc}")
        print(f"wrote {args.out}")
        return 0
    suffix = Path(args.out).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        return fail(prog, f"argument --out: must end in .gif or .mp4, got {args.out!r}")
    if suffix == ".mp4":
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            return fail(prog, "argument --out: .mp4 needs ffmpeg on PATH; use a .gif file")
    if getattr(args, "mcap", None):
        return _render_mcap(prog, args)
    try:
        (planner,) = _planners(args, single=True)
        (scenario,) = _scenarios(args, multi=False)
        policy = make_policy(planner, scenario, _planner_options(args).get(planner))
        log = run_episode(scenario, args.seed, policy, _sensing(args), record_decisions=True)
        render_episode(
            log,
            args.out,
            fps=args.fps,
            title=f"{args.planner} on {scenario.name} #{args.seed}: "
            f"{log.outcome} at {log.time:.2f} s",
        )
    except (SqpnavError, OSError) as exc:
        return fail(prog, str(exc))
    print(f"wrote {args.out} ({log.outcome} at {log.time:.2f} s)")
    return 0
