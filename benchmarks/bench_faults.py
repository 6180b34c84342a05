"""Fault-injection table: what each solver fault leads to in closed loops (issue 16).

Run::

    python benchmarks/bench_faults.py [--episodes 3] [--rate 0.3]
        [--solvers piqp,osqp,clarabel,proxqp] [--modes rti,sqp] [--faults all]
        [--json out.json] [--markdown out.md]

Every (fault class, backend, mode) runs ``--episodes`` circle-crossing episodes
(5 ORCA humans, CrowdNav's setting, the crowd benchmark's SQP policy) with the
planner's backend wrapped in :class:`~sqpnav.solvers.faults.FaultInjectingBackend`:
each QP solve is replaced by that fault with probability ``--rate``. Per plan
during which at least one fault was injected, the table counts what the
planner did: fell back (``fallback_*`` status), returned the plan of another
start than its first (warm start, or the goal rollout on an episode's first
step), or returned a verified plan of its first start (the fault hit a
later SQP iteration, or an alternative start that was not kept). ``valid`` is
the share of ALL commands that were finite float64 arrays of shape (2,) within
the bounds and the rate limits, ``undetected`` the number of corrupted
solutions that passed :meth:`QPResult.verify` (zero: none was ever used). A row
``none`` per backend and mode runs the same episodes without faults.
"""

from __future__ import annotations

import argparse
import json
import time
import zlib
from typing import Any

import numpy as np

from sqpnav.sim.adapters import sqp_policy
from sqpnav.sim.scenarios import get_scenario
from sqpnav.sim.world import run_episode
from sqpnav.solvers import available_solvers
from sqpnav.solvers.faults import FAULTS, FaultInjectingBackend
from sqpnav.solvers.tolerances import PRESETS
from sqpnav.solvers.verification import VERIFICATION_FACTOR

MODES = {"rti": 1, "sqp": 10}


class _Checked(FaultInjectingBackend):
    """Counts the corrupted results that would pass the planner's verification."""

    undetected = 0
    tolerance = 1e-4

    def solve(self, qp, warm=None):  # type: ignore[no-untyped-def]
        res = super().solve(qp, warm)
        if self.last_fault is not None:
            verify = getattr(res, "verify", None)
            if (
                callable(verify)
                and isinstance(res.z, np.ndarray)
                and verify(qp, self.tolerance) == ""
            ):
                type(self).undetected += 1
        return res


class _Recorder:
    """Wraps the policy's planner: checks every command and classifies faulted plans."""

    def __init__(self, planner: Any, backend: _Checked) -> None:
        self.planner, self.backend = planner, backend
        self.counts = dict.fromkeys(
            ("plans", "valid", "faulted", "fallback", "other_start", "verified"), 0
        )
        self.first = True
        cfg = planner.config
        self.lo = np.array([cfg.v_bounds[0], cfg.w_bounds[0]])
        self.hi = np.array([cfg.v_bounds[1], cfg.w_bounds[1]])
        self.rate = np.array(
            [
                cfg.a_max * cfg.dt if cfg.a_max is not None else np.inf,
                cfg.alpha_max * cfg.dt if cfg.alpha_max is not None else np.inf,
            ]
        )
        self.u_prev = np.zeros(2)

    @property
    def config(self) -> Any:
        return self.planner.config

    def reset(self) -> None:
        self.planner.reset()
        self.first = True
        self.u_prev = np.clip(np.zeros(2), self.lo, self.hi)

    def _valid(self, u: Any) -> bool:
        if not (isinstance(u, np.ndarray) and u.dtype == np.float64 and u.shape == (2,)):
            return False
        if not np.all(np.isfinite(u)) or np.any(u < self.lo) or np.any(u > self.hi):
            return False
        low, high = self.u_prev - self.rate, self.u_prev + self.rate
        miss = (low > self.hi) | (high < self.lo)
        return bool(np.all(miss | ((u >= low) & (u <= high))))

    def plan(self, state: Any, goal: Any, prediction: Any = None) -> Any:
        before = sum(self.backend.injected.values())
        res = self.planner.plan(state, goal, prediction)
        c = self.counts
        c["plans"] += 1
        c["valid"] += self._valid(res.control)
        if sum(self.backend.injected.values()) > before:
            c["faulted"] += 1
            first_start = "rollout" if self.first else "warm"
            if res.status.is_fallback:
                c["fallback"] += 1
            elif res.start != first_start:
                c["other_start"] += 1
            else:
                c["verified"] += 1
        self.first = False
        self.u_prev = np.asarray(res.control, dtype=np.float64)
        return res


def run_case(solver: str, mode: str, fault: str | None, episodes: int, rate: float) -> dict:
    """One table row: ``episodes`` circle-crossing episodes with ``fault`` at ``rate``."""
    sc = get_scenario("circle_crossing")
    policy = sqp_policy(
        sc.dt, sc.robot_radius, sc.v_max, sc.w_max, solver=solver, max_iterations=MODES[mode]
    )
    planner = policy.planner
    backend = _Checked(
        planner.backend,
        fault if fault is not None else FAULTS,
        rate=rate if fault is not None else 0.0,
        seed=zlib.crc32(f"{solver}/{mode}/{fault}".encode()),
        time_limit=1e-3,
        hang_s=1e-3,
    )
    _Checked.undetected = 0
    backend.tolerance = VERIFICATION_FACTOR * PRESETS[planner.config.tolerance]
    planner.backend = backend
    rec = _Recorder(planner, backend)
    policy.planner = rec
    outcomes: dict[str, int] = {}
    t0 = time.process_time()
    for i in range(episodes):
        log = run_episode(sc, i, policy)
        key = str(getattr(log.outcome, "value", log.outcome))
        outcomes[key] = outcomes.get(key, 0) + 1
    c = rec.counts
    return {
        "fault": fault or "none",
        "solver": solver,
        "mode": mode,
        "injected": int(sum(backend.injected.values())),
        "solves": backend.solves,
        **c,
        "valid_share": c["valid"] / max(c["plans"], 1),
        "undetected": _Checked.undetected,
        "outcomes": outcomes,
        "cpu_s": time.process_time() - t0,
    }


def markdown(rows: list[dict], command: str) -> str:
    """The table of ``rows`` as Markdown (shares of the faulted plans)."""
    head = (
        f"`{command}`\n\n"
        "| fault | backend | mode | plans | faulted plans | fallback | other start "
        "| verified plan | valid commands | undetected |\n"
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for r in rows:
        f = max(r["faulted"], 1)
        lines.append(
            f"| {r['fault']} | {r['solver']} | {r['mode']} | {r['plans']} | {r['faulted']} "
            f"| {r['fallback'] / f:.0%} | {r['other_start'] / f:.0%} | {r['verified'] / f:.0%} "
            f"| {r['valid_share']:.1%} | {r['undetected']} |"
        )
    return head + "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--rate", type=float, default=0.3)
    ap.add_argument("--solvers", default="piqp,osqp,clarabel,proxqp")
    ap.add_argument("--modes", default="rti,sqp")
    ap.add_argument("--faults", default="all", help="comma-separated, or 'all'")
    ap.add_argument("--json", default=None)
    ap.add_argument("--markdown", default=None)
    args = ap.parse_args()
    solvers = [s for s in args.solvers.split(",") if s in available_solvers()]
    faults = list(FAULTS) if args.faults == "all" else args.faults.split(",")
    rows = []
    for fault in [None, *faults]:
        for solver in solvers:
            for mode in args.modes.split(","):
                row = run_case(solver, mode, fault, args.episodes, args.rate)
                rows.append(row)
                print(json.dumps({k: v for k, v in row.items() if k != "outcomes"}), flush=True)
    command = (
        f"python benchmarks/bench_faults.py --episodes {args.episodes} --rate {args.rate} "
        f"--solvers {','.join(solvers)} --modes {args.modes} --faults {args.faults}"
    )
    table = markdown(rows, command)
    print(table)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"command": command, "rows": rows}, fh, indent=1)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as fh:
            fh.write(table)


if __name__ == "__main__":
    main()
