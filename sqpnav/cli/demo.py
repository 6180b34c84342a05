"""``sqpnav demo``: two pedestrians crossing the robot's path (see :mod:`sqpnav.demo`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any, TextIO

from sqpnav.cli.options import (
    MAX_COUNT,
    MAX_HORIZON,
    MAX_NOISE,
    ParagraphFormatter,
    fail,
    float_in,
    int_at_least,
    output_file,
    risk_level,
    solver_name,
    write_json,
)
from sqpnav.cli.parameters import config_section, recorded_config

__all__ = ["add_demo"]

#: PlannerConfig fields set by demo options (field -> option destination)
_PLANNER_OPTIONS = {
    "solver": "solver",
    "solver_mode": "solver_mode",
    "delta": "delta",
    "horizon": "horizon",
    "max_iterations": "max_iterations",
}

# ---------------------------------------------------------------- demo


def _demo(args: argparse.Namespace) -> int:
    from sqpnav.config import PlannerConfig
    from sqpnav.demo import plot_demo, run_demo

    cfg = config_section(args, "planner", PlannerConfig, _PLANNER_OPTIONS)
    out: TextIO | None = None if args.quiet or args.json == "-" else sys.stdout
    if out is not None:
        out.write(
            f"sqpnav demo: 2 crossing pedestrians, solver={cfg.solver}, "
            f"N={cfg.horizon}, dt={cfg.dt}, delta={cfg.delta}\n"
        )
    result = run_demo(cfg, max_steps=args.max_steps, q_pos=args.q_pos, q_vel=args.q_vel, out=out)
    summary = result.summary()
    if out is not None:
        out.write("\nsummary\n")
        for key, val in summary.items():
            out.write(f"  {key:>16}: {val}\n")
    try:
        if args.plot:
            plot_demo(result, args.plot)
            if out is not None:
                out.write(f"  plot written to {args.plot}\n")
        if args.json:
            write_json({**summary, "config": recorded_config(args)}, args.json)
    except (OSError, ImportError) as exc:
        return fail("sqpnav demo", f"cannot write the output: {exc}")
    return 0 if result.reached and result.collisions == 0 else 1


def add_demo(sub: Any) -> None:
    """Add the ``demo`` subcommand to the top-level subparsers (sets ``func``)."""
    demo = sub.add_parser(
        "demo",
        help="run the demo scenario (two pedestrians crossing) in closed loop",
        formatter_class=ParagraphFormatter,
        description=(
            "Robot (unicycle, radius 0.25 m) at the origin facing +x, goal (6, 0); two\n"
            "pedestrians (radius 0.35 m) cross its path at 0.6 and 0.7 m/s.\n"
            "Each 0.1 s step the planner gets their true positions and velocities with the\n"
            "demo's track covariance, predicts them with a constant-velocity model, plans\n"
            "one chance-constrained trajectory and applies its first control. The run ends\n"
            "within 0.1 m of the goal or after --max-steps steps.\n"
            "\n"
            "stdout: one line per step (t [s], v [m/s], w [rad/s], clearance to the nearest\n"
            "pedestrian [m], smallest chance-constraint margin [m], planning time [ms],\n"
            "planner status), then a summary.\n\n"
            "--json: {reached (bool), steps, time_s [s], collisions (steps with negative\n"
            "clearance), min_clearance_m [m], median_plan_ms, max_plan_ms [ms], statuses\n"
            "('status: count, ...'), config (options and planner: the configuration\n"
            "the run used)}.\n\n"
            "--plot: PNG of the robot's and pedestrians' paths, the plan every 1 s and the\n"
            "first prediction's 2-sigma ellipses.\n"
            "\n"
            "Exit code: 0 goal reached without collision, 1 not reached or a collision,\n"
            "2 bad option."
        ),
    )
    demo.add_argument(
        "--solver",
        default="piqp",
        type=solver_name,
        help="QP solver: piqp, clarabel, osqp, proxqp or another installed sparse "
        "qpsolvers solver (default: %(default)s)",
    )
    demo.add_argument(
        "--solver-mode",
        default="auto",
        choices=("auto", "session", "oneshot"),
        help="session: a persistent, warm-started solver workspace; oneshot: a fresh "
        "qpsolvers call per QP; auto: a session where the solver has one "
        "(default: %(default)s)",
    )
    demo.add_argument(
        "--delta",
        type=risk_level,
        default=0.01,
        help="collision probability allowed per constraint (stage and pedestrian), "
        "in (0, 0.5] (default: %(default)s)",
    )
    demo.add_argument(
        "--horizon",
        type=int_at_least(1, MAX_HORIZON),
        default=25,
        help=f"planning horizon N in steps of 0.1 s, 1..{MAX_HORIZON} (default: %(default)s "
        "= 2.5 s)",
    )
    demo.add_argument(
        "--max-iterations",
        type=int_at_least(1, 1000),
        default=10,
        help="SQP iterations per step, 1..1000, 1 = real-time iteration (default: %(default)s)",
    )
    demo.add_argument(
        "--max-steps",
        type=int_at_least(1, MAX_COUNT),
        default=200,
        help=f"closed-loop steps of 0.1 s at most, 1..{MAX_COUNT} (default: %(default)s = 20 s)",
    )
    demo.add_argument(
        "--q-pos",
        type=float_in(0.0, MAX_NOISE),
        default=0.05,
        help=f"position process noise of the prediction [m per step], in [0, {MAX_NOISE:g}] "
        "(default: %(default)s)",
    )
    demo.add_argument(
        "--q-vel",
        type=float_in(0.0, MAX_NOISE),
        default=0.05,
        help=f"velocity process noise of the prediction [m/s per step], in [0, {MAX_NOISE:g}] "
        "(default: "
        "%(default)s; the default 0.2 makes far stages infeasible: the planner then "
        "reports constraints_violated)",
    )
    demo.add_argument(
        "--plot",
        metavar="PATH",
        type=output_file(needs="matplotlib", image=True),
        help="write a PNG of the run (needs matplotlib)",
    )
    demo.add_argument(
        "--json",
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="write the summary as JSON; '-' = stdout (implies --quiet)",
    )
    demo.add_argument("--quiet", action="store_true", help="no per-step lines and no summary")
    demo.set_defaults(func=_demo)
