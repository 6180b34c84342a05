"""``sqpnav replay FILE.mcap``: drive a planner offline from a ROS 2 recording.

``sqpnav.cli.main`` calls :func:`register_replay` on the top-level
subparsers. The handler reads the recording (:func:`sqpnav.ros.read.read_recording`),
runs the planner at every odometry stamp (:func:`sqpnav.ros.replay.replay_recording`)
and prints the commands it would send next to the recorded ``/cmd_vel``
(docs/ros2.md).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any

from sqpnav.cli.options import (
    ParagraphFormatter,
    fail,
    output_file,
    positive_float,
)
from sqpnav.errors import SqpnavError

__all__ = ["register_replay", "replay_command"]


def _goal(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"must be finite X,Y, got {text!r}")
    return x, y


def register_replay(subparsers: Any) -> argparse.ArgumentParser:
    """Add top-level ``replay`` (a planner driven by a recording's odometry and people)."""
    p = subparsers.add_parser(
        "replay",
        help="run a planner offline on a ROS 2 MCAP recording and compare with its /cmd_vel",
        formatter_class=ParagraphFormatter,
        description=(
            "Read a ROS 2 MCAP recording (from 'sqpnav bench crowd --record' or a robot)\n"
            "and run a planner at every /odom stamp: robot pose and velocity from\n"
            "nav_msgs/Odometry, people from the latest visualization_msgs/MarkerArray on\n"
            "--people-topic (namespace 'people' CYLINDERs; velocities from the\n"
            "'people_velocity' ARROWs, else finite differences), the goal from --goal, else\n"
            "the last pose of /plan, else /goal_pose. The people are predicted as the\n"
            "crowd benchmark's ground-truth sensing does. Robot radius, limits and step\n"
            "come from the recording's sqpnav metadata, else circle_crossing's robot and\n"
            "the median /odom period (override with --robot-radius, --v-max, --w-max, --dt).\n\n"
            "stdout: one line per step (time, the planner's v and w, the recorded ones,\n"
            "status) and the largest difference; --json: {file, planner, steps, compared,\n"
            "max_abs_difference, rows: [{time, command [vx, vy, wz], recorded, status}]}.\n\n"
            "Exit code: 0 done, 2 bad option or unreadable file."
        ),
    )
    p.add_argument("file", metavar="FILE.mcap", help="the recording")
    p.add_argument(
        "--planner",
        default=None,
        help="planner to run: sqp, deterministic, sampling, orca, straight "
        "(default: the recording's planner, else sqp)",
    )
    p.add_argument("--goal", type=_goal, default=None, metavar="X,Y", help="goal [m]")
    p.add_argument("--odom-topic", default="/odom", help="nav_msgs/Odometry topic (%(default)s)")
    p.add_argument(
        "--people-topic",
        default="/tracked_people",
        help="visualization_msgs/MarkerArray topic of the tracked people (%(default)s)",
    )
    p.add_argument("--cmd-topic", default="/cmd_vel", help="geometry_msgs/Twist (%(default)s)")
    p.add_argument("--plan-topic", default="/plan", help="nav_msgs/Path, goal (%(default)s)")
    for name, what in (
        ("--robot-radius", "robot radius [m]"),
        ("--v-max", "speed limit [m/s]"),
        ("--w-max", "turn-rate limit [rad/s]"),
        ("--dt", "control step [s]"),
    ):
        p.add_argument(name, type=positive_float, default=None, help=what + ", > 0")
    p.add_argument(
        "--json",
        dest="json_out",
        default=None,
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="write the comparison as JSON; '-' = stdout (the table goes to stderr)",
    )
    p.set_defaults(func=replay_command)
    return p


def replay_command(args: argparse.Namespace) -> int:
    """Handler of ``sqpnav replay``."""
    from sqpnav.cli.options import write_json

    prog = "sqpnav replay"
    try:
        from sqpnav.ros.read import read_recording
        from sqpnav.ros.replay import recording_scenario, replay_recording
    except ImportError as exc:
        return fail(prog, f"needs the mcap packages: pip install 'sqpnav[ros]' ({exc})")
    from sqpnav.sim.planners import make_policy

    if not os.path.isfile(args.file):
        return fail(prog, f"argument FILE.mcap: no such file: {args.file!r}")
    try:
        rec = read_recording(
            args.file,
            odom_topic=args.odom_topic,
            people_topic=args.people_topic,
            cmd_topic=args.cmd_topic,
            plan_topic=args.plan_topic,
        )
        scenario = recording_scenario(
            rec, robot_radius=args.robot_radius, v_max=args.v_max, w_max=args.w_max, dt=args.dt
        )
        planner = args.planner or str(rec.metadata.get("planner", "sqp"))
        from sqpnav.cli.sim import _planner_options  # the planner section of --config/--set

        policy = make_policy(planner, scenario, _planner_options(args).get(planner))
        result = replay_recording(rec, policy, scenario, goal=args.goal)
    except SqpnavError as exc:
        return fail(prog, str(exc))
    out = sys.stderr if args.json_out == "-" else sys.stdout
    print(f"{'t [s]':>8} {'v':>9} {'w':>9} {'rec v':>9} {'rec w':>9}  status", file=out)
    for t, c, r, s in zip(
        result.times, result.commands, result.recorded, result.statuses, strict=True
    ):
        rv = "-" if math.isnan(r[0]) else f"{r[0]:9.4f}"
        rw = "-" if math.isnan(r[2]) else f"{r[2]:9.4f}"
        print(f"{t:8.3f} {c[0]:9.4f} {c[2]:9.4f} {rv:>9} {rw:>9}  {s or '-'}", file=out)
    mad = result.max_abs_difference
    doc = result.to_dict()
    print(
        f"{planner}: {doc['steps']} steps, {doc['compared']} compared with {args.cmd_topic}; "
        f"largest |difference| " + ("-" if math.isnan(mad) else f"{mad:.3g}"),
        file=out,
    )
    if args.json_out:
        try:
            from sqpnav.cli.parameters import recorded_config

            config = recorded_config(args)
            planner_cfg = getattr(getattr(policy, "planner", None), "config", None)
            if planner_cfg is not None:
                from sqpnav.config_files import config_to_dict

                config["planner"] = config_to_dict(planner_cfg)
            write_json({"file": str(args.file), **doc, "config": config}, args.json_out)
        except OSError as exc:
            return fail(prog, f"cannot write the output: {exc}")
    return 0
