"""Crowd navigation benchmark (CrowdNav-compatible protocol).

Same options as ``sqpnav bench crowd`` (this script builds that sub-command
from :func:`sqpnav.cli.sim.register_crowd`, so it works without the console
script), plus ``--check-crowdnav``: after the run, compare the ``orca`` rows
with CrowdNav's published ORCA baseline on circle crossing with 5 invisible
humans (success 0.43, collision 0.57, navigation time 10.86 s; tolerance
±0.05 on rates, ±0.5 s on time) and exit 1 if they do not match.

Examples
--------
Reproduce CrowdNav's ORCA baseline (500 test cases, seeds 1000..1499)::

    python benchmarks/bench_crowd.py --scenario circle_crossing --humans 5 \\
        --episodes 500 --planner orca --workers 2 --json orca.json --check-crowdnav

Density sweep::

    python benchmarks/bench_crowd.py --scenario square_crossing --humans 5,10,20 \\
        --episodes 100 --planner sampling,orca,straight --workers 2 --json density.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from sqpnav.cli.sim import register_crowd

CROWDNAV_ORCA = {"success": 0.43, "collision": 0.57, "nav_time": 10.86}
RATE_TOL, TIME_TOL = 0.05, 0.5


def check_crowdnav(summary: list[dict]) -> bool:
    """True when the ORCA circle-crossing (5 humans) row matches CrowdNav's published numbers."""
    ok = True
    rows = [
        s
        for s in summary
        if s["planner"] == "orca" and s["scenario"] == "circle_crossing" and s["humans"] == 5
    ]
    if not rows:
        print(
            "check-crowdnav: no orca / circle_crossing / 5-human row in this run", file=sys.stderr
        )
        return False
    s = rows[0]
    for key, ref in CROWDNAV_ORCA.items():
        tol = TIME_TOL if key == "nav_time" else RATE_TOL
        got = s[key]
        good = got is not None and abs(got - ref) <= tol
        ok &= good
        print(
            f"check-crowdnav: {key:9s} measured {got:.3f}  published {ref:.2f}  "
            f"(±{tol})  {'ok' if good else 'MISMATCH'}"
        )
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench_crowd.py")
    sub = parser.add_subparsers(dest="cmd")
    crowd = register_crowd(sub)
    crowd.add_argument(
        "--check-crowdnav",
        action="store_true",
        help="compare the orca row with CrowdNav's published ORCA baseline",
    )
    args = parser.parse_args(["crowd", *(sys.argv[1:] if argv is None else argv)])
    tmp = None
    if args.check_crowdnav and not args.json_out:
        tmp = tempfile.NamedTemporaryFile(suffix=".json", delete=False)
        args.json_out = tmp.name
    code = args.func(args)
    if code != 0 or not args.check_crowdnav:
        return code
    summary = json.loads(Path(args.json_out).read_text())["summary"]
    if tmp is not None:
        Path(tmp.name).unlink(missing_ok=True)
    return 0 if check_crowdnav(summary) else 1


if __name__ == "__main__":
    sys.exit(main())
