"""The floor of the plan / solver ratio: the QPs of the loop replayed with the least Python.

``bench_overhead_cpu.py`` measures ``plan()`` against the solver inside the closed loop
of ``sqpnav bench plan`` (RTI, N = 25, M = 10, PIQP, goal 7 m ahead). This benchmark
says how much of issue 13's 1.3 any Python planner has left around that solver:

1. it runs the same loop once and records every SQP run of every plan (its arguments:
   the state, the nominal controls, the constrained obstacles, the reference, the goal,
   the previous control, the heading target) and every QP handed to the solver;
2. it replays them, in order, through a new PIQP session of the planner's settings, at
   growing levels of work per QP, each timed with ``time.thread_time`` (CPU) and
   ``time.perf_counter`` (wall) against PIQP's own ``update`` + ``solve`` calls:

   - ``bare``: ``update`` with the recorded values, ``solve``, ``x`` read as a float64
     array: nothing else (what any planner must do);
   - ``fill``: the QP's values made again from the recorded linearization point (the
     rollout, the chance rows' half-spaces, ``QPBuilder.build``, term by term), then
     ``bare``;
   - ``fused``: the same values from the compiled pass of the default configuration
     (the rollout, ``QPBuilder.default_fill``), then ``bare``;
   - ``minimal``: ``fused``, ``bare``, and what no planner that checks its solutions
     and globalizes its steps can leave out, each in one compiled call: the
     verification of ``z`` (``checked_objective``) and the line search's merit of the
     nominal and the full step (``sqp.merit`` of the pair), then the Armijo test;
   - ``session``: ``fused``, then the planner's solver session
     (``PiqpSession.solve``: its checks of the QP, the update arguments, the
     conversion of the solution and the multipliers);
   - ``verified``: ``fill`` + the session behind ``GuardedBackend`` (the verification of
     every solution, the multipliers' checks);
   - ``sqp``: the whole SQP run (``run_sqp``: rollout, half-spaces, build, guarded
     solve, the line search's merit evaluations, the outcome);
   - ``plan``: ``Planner.plan`` in the closed loop itself (``bench_overhead_cpu.run``:
     the request, obstacle selection, starts, result, limits on top of ``sqp``).

Each level prints the medians of ``total / PIQP`` per QP (CPU and wall), over all QPs
and over the travelling steps (before the robot reached its goal), the medians of the
total and of PIQP's own CPU [ms], and the load average::

    python benchmarks/bench_overhead_floor.py --steps 200 --rounds 3

The levels alternate within each round, so that all of them see the same machine.
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import piqp

import sqpnav.planner.solve as planner_solve
import sqpnav.solvers.piqp_ as piqp_session
from sqpnav.bench import plan as bench
from sqpnav.config import PlannerConfig
from sqpnav.models import Unicycle
from sqpnav.planner import Planner
from sqpnav.planner.solve import GuardedBackend, verification_tolerance
from sqpnav.qp.builder import StepData
from sqpnav.solvers.piqp_ import PiqpSession
from sqpnav.solvers.verification import checked_objective
from sqpnav.sqp import merit, run_sqp

LEVELS = ("bare", "fill", "fused", "minimal", "session", "verified", "sqp", "plan")


def loop_config() -> PlannerConfig:
    """The planner configuration of the loop (``bench_overhead_cpu.run``'s, RTI)."""
    return PlannerConfig().replace(
        horizon=25, dt=0.1, max_iterations=1, max_obstacles=10, time_budget_ms=None
    )


@dataclass
class Recording:
    """The SQP runs and QPs of one closed loop.

    Attributes
    ----------
    runs : list of tuple
        Per SQP run: ``(step, args, kwargs)`` of :func:`sqpnav.sqp.run_sqp` (deep copies;
        the backend and the budget left out).
    qps : list of QuadraticProgram
        Every QP handed to the solver session, in order (deep copies).
    solutions : list of ndarray
        The session's solution ``z`` (n,) of each QP (``None`` when none).
    travel_steps : int
        Steps before the robot reached its goal.
    """

    runs: list[tuple[int, tuple[Any, ...], dict[str, Any]]] = field(default_factory=list)
    qps: list[Any] = field(default_factory=list)
    solutions: list[np.ndarray | None] = field(default_factory=list)
    travel_steps: int = 0


def record(steps: int, cfg: PlannerConfig | None = None, people: int = 10) -> Recording:
    """Run the loop of ``bench_overhead_cpu`` for ``steps`` steps; record its SQP runs and QPs."""
    cfg = loop_config() if cfg is None else cfg
    planner = Planner(cfg)
    out = Recording()
    step = 0
    session = planner.backend
    solve = session.solve

    def recorded_solve(qp, warm=None):  # type: ignore[no-untyped-def]
        out.qps.append(copy.deepcopy(qp))
        res = solve(qp, warm)
        out.solutions.append(None if res.z is None else res.z.copy())
        return res

    def recorded_run(*args, **kwargs):  # type: ignore[no-untyped-def]
        # run_sqp(x0, U, cons, ref, goal, u_prev, model, dt, builder, backend, settings,
        #         max_iterations, warm, budget, heading=)
        # the model and the builder are the planner's own (not copies: the session skips
        # re-sending the builder's shared P and bounds, as in the loop)
        kept = copy.deepcopy(args[:6]) + args[6:9] + (None,) + copy.deepcopy(args[10:13]) + (None,)
        out.runs.append((step, kept, copy.deepcopy(kwargs)))
        return run_sqp(*args, **kwargs)

    session.solve = recorded_solve  # type: ignore[method-assign]
    planner_solve.run_sqp = recorded_run  # type: ignore[assignment]
    try:
        crowd = bench.crossing_crowd(people, seed=0)
        x, model = np.zeros(3), Unicycle()
        out.travel_steps = steps
        for step in range(steps):
            res = planner.plan(x, (7.0, 0.0), bench._prediction(crowd, cfg.horizon))
            x = model.step(x, res.control, cfg.dt)
            if out.travel_steps == steps and np.hypot(x[0] - 7.0, x[1]) <= cfg.robot_radius:
                out.travel_steps = step + 1
            crowd[:, :2] += cfg.dt * crowd[:, 2:]
    finally:
        planner_solve.run_sqp = run_sqp
        del session.solve
    return out


class _TimedPiqp(piqp.SparseSolver):  # type: ignore[misc]
    """PIQP's solver with the CPU and wall time of its ``update`` and ``solve`` calls summed."""

    cpu = 0.0
    wall = 0.0

    def update(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        w0, c0 = time.perf_counter(), time.thread_time()
        out = super().update(*args, **kwargs)
        _TimedPiqp.cpu += time.thread_time() - c0
        _TimedPiqp.wall += time.perf_counter() - w0
        return out

    def solve(self):  # type: ignore[no-untyped-def]
        w0, c0 = time.perf_counter(), time.thread_time()
        out = super().solve()
        _TimedPiqp.cpu += time.thread_time() - c0
        _TimedPiqp.wall += time.perf_counter() - w0
        return out


class _TimedModule:
    """``piqp`` as the session sees it, with the timed solver class."""

    def __getattr__(self, name: str) -> object:
        return _TimedPiqp if name == "SparseSolver" else getattr(piqp, name)


class BareReplay:
    """``update`` + ``solve`` + ``x`` of recorded QPs, with the session's settings and refresh.

    The first QP sets the workspace up (as the session's first solve does); every
    ``refresh_every``-th update recomputes the scaling, as
    :class:`~sqpnav.solvers.piqp_.PiqpSession` does, so the replay solves exactly the
    session's sequence of QPs.
    """

    def __init__(self, session: PiqpSession) -> None:
        self.options = session.options
        self.refresh_every = session.refresh_every
        self.solver: Any = None
        self.updates = 0

    def solve(self, qp: Any) -> np.ndarray:
        """The solution ``z`` (n,) of ``qp``."""
        if self.solver is None:
            solver = _TimedPiqp()
            for key, val in self.options.items():
                setattr(solver.settings, key, val)
            solver.settings.verbose = False
            solver.setup(*(piqp_session.writeable(v) for v in piqp_session._data(qp)))
            self.solver = solver
        else:
            self.updates += 1
            refresh = self.updates % self.refresh_every == 0
            if refresh:
                self.solver.settings.preconditioner_reuse_on_update = False
            self.solver.update(c=qp.q, A=qp.A, b=qp.b, G=qp.C, h_l=qp.c_lower, h_u=qp.c_upper)
            if refresh:
                self.solver.settings.preconditioner_reuse_on_update = True
        self.solver.solve()
        return np.array(self.solver.result.x, dtype=np.float64)


def _fill(args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
    """The QP of a recorded RTI run made again from its linearization point."""
    x0, U, cons, ref, goal, u_prev, model, dt, builder = args[:9]
    settings = args[10]
    X = model.rollout(x0, U, dt)
    normals, offsets = cons.halfspaces(X[1:, :2], x0[:2])
    return builder.build(
        StepData(
            x0,
            X,
            U,
            normals,
            offsets + settings.constraint_backoff,
            ref,
            goal,
            u_prev,
            kwargs["heading"],
            cons,
        )
    )


def _fused(args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
    """:func:`_fill` from the compiled pass of the default configuration."""
    x0, U, cons, ref, goal, u_prev, model, dt, builder = args[:9]
    fill = builder.default_fill
    if fill is None:
        raise ValueError("the recorded builder has no compiled fill (numba missing?)")
    X = model.rollout(x0, U, dt)
    return fill.build(
        x0, X, U, cons, args[10].constraint_backoff, ref, goal, u_prev, kwargs["heading"]
    )


def _minimal(args: tuple[Any, ...], kwargs: dict[str, Any], bare: BareReplay, tol: float) -> Any:
    """One RTI step with the least Python (fill, solve, verify, merit pair, Armijo).

    Returns the solution ``z`` (``None`` when it failed the verification) and whether
    the full step passed the Armijo test.
    """
    x0, U, cons, ref, goal, u_prev, model, dt, builder = args[:9]
    settings = args[10]
    qp = _fused(args, kwargs)
    z = bare.solve(qp)
    why, value = checked_objective(qp, z, tol)
    if why:
        return None, False
    layout = builder.layout
    cs = layout.control_slice
    pair = np.empty((2, *U.shape))
    pair[0] = U
    pair[1] = z[cs].reshape(U.shape)
    phi, _, _, _ = merit(
        x0, pair, cons, ref, goal, u_prev, model, dt, builder.weights, builder.objective,
        heading=kwargs["heading"],
    )  # fmt: skip
    accepted = phi[1] <= phi[0] - settings.armijo * max(phi[0] - value, 0.0)
    return z, bool(accepted)


def replay(rec: Recording, level: str, cfg: PlannerConfig | None = None) -> dict[str, np.ndarray]:
    """Replay ``rec`` at ``level`` (not ``plan``): per QP, total and PIQP CPU/wall [s], and ``z``.

    The workspace's setup (the first QP) is solved before the timed calls and left out.
    """
    cfg = loop_config() if cfg is None else cfg
    runs = rec.runs
    tot_c, tot_w, own_c, own_w, zs = [], [], [], [], []
    template = Planner(cfg).backend
    tol = verification_tolerance(cfg)
    if level == "bare":
        bare = BareReplay(template)
        items: list[Any] = rec.qps
    elif level in ("fill", "fused", "minimal"):
        bare = BareReplay(template)
        items = runs
    else:
        session = PiqpSession()
        session.options = dict(template.options)
        session.refresh_every = template.refresh_every
        guard = GuardedBackend(session, verification_tolerance(cfg))
        items = runs
    piqp_session.piqp = _TimedModule()  # type: ignore[assignment]
    try:
        for i, item in enumerate(items):
            _TimedPiqp.cpu = _TimedPiqp.wall = 0.0
            w0, c0 = time.perf_counter(), time.thread_time()
            if level == "bare":
                z: Any = bare.solve(item)
            elif level == "fill":
                z = bare.solve(_fill(item[1], item[2]))
            elif level == "fused":
                z = bare.solve(_fused(item[1], item[2]))
            elif level == "minimal":
                z = _minimal(item[1], item[2], bare, tol)[0]
            elif level == "session":
                z = session.solve(_fused(item[1], item[2])).z
            elif level == "verified":
                z = guard.solve(_fused(item[1], item[2])).z
            elif level == "sqp":
                args = (*item[1][:9], guard, *item[1][10:])
                out = run_sqp(*args, **item[2])
                z = None if out.qp_result is None else out.qp_result.z
            else:
                raise ValueError(f"level must be one of {LEVELS[:-1]}, got {level!r}")
            c1, w1 = time.thread_time(), time.perf_counter()
            if i == 0:
                continue  # the setup
            tot_c.append(c1 - c0)
            tot_w.append(w1 - w0)
            own_c.append(_TimedPiqp.cpu)
            own_w.append(_TimedPiqp.wall)
            zs.append(z)
    finally:
        piqp_session.piqp = piqp
    return {
        "cpu": np.array(tot_c),
        "wall": np.array(tot_w),
        "piqp_cpu": np.array(own_c),
        "piqp_wall": np.array(own_w),
        "z": zs,  # type: ignore[dict-item]
    }


def summary(
    total_cpu: np.ndarray,
    piqp_cpu: np.ndarray,
    total_wall: np.ndarray,
    piqp_wall: np.ndarray,
    travelling: np.ndarray,
) -> dict[str, float]:
    """Medians of the per-QP ratios total / PIQP (CPU, wall), over all and the travelling QPs.

    ``travelling`` is a boolean mask of the QPs of the steps before arrival. Times in
    [s] per QP; the medians of the totals are returned in [ms].
    """
    t = np.asarray(travelling, dtype=bool)
    rc = total_cpu / np.maximum(piqp_cpu, 1e-9)
    rw = total_wall / np.maximum(piqp_wall, 1e-9)
    return {
        "cpu_ratio": float(np.median(rc)),
        "wall_ratio": float(np.median(rw)),
        "travel_cpu_ratio": float(np.median(rc[t])),
        "travel_wall_ratio": float(np.median(rw[t])),
        "total_cpu_ms": float(np.median(total_cpu)) * 1e3,
        "piqp_cpu_ms": float(np.median(piqp_cpu)) * 1e3,
        "travel_total_cpu_ms": float(np.median(total_cpu[t])) * 1e3,
        "travel_piqp_cpu_ms": float(np.median(piqp_cpu[t])) * 1e3,
    }


def travelling_mask(rec: Recording, level: str) -> np.ndarray:
    """Which replayed QPs (setup left out) belong to steps before the robot's arrival."""
    if level == "bare":  # one QP per run in the RTI loop: the run's step
        steps = [s for s, _, _ in rec.runs]
        if len(steps) != len(rec.qps):
            raise ValueError("the bare replay's steps need one QP per SQP run (RTI)")
    else:
        steps = [s for s, _, _ in rec.runs]
    return np.array(steps[1:]) < rec.travel_steps


def main(argv: list[str] | None = None) -> None:
    """Command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200, help="closed-loop steps, 10..100000")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of all levels, 1..20")
    ap.add_argument(
        "--levels", default=",".join(LEVELS), help=f"comma-separated subset of {','.join(LEVELS)}"
    )
    a = ap.parse_args(argv)
    if not 10 <= a.steps <= 100_000 or not 1 <= a.rounds <= 20:
        ap.error("--steps must be in 10..100000 and --rounds in 1..20")
    levels = [s for s in a.levels.split(",") if s]
    if not levels or any(s not in LEVELS for s in levels):
        ap.error(f"--levels must be a subset of {','.join(LEVELS)}, got {a.levels!r}")
    rec = record(a.steps)
    runs_per_step = len(rec.runs) / a.steps
    print(
        f"recorded {len(rec.runs)} SQP runs, {len(rec.qps)} QPs over {a.steps} steps "
        f"({runs_per_step:.2f} runs per step), travelling steps {rec.travel_steps}"
    )
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_overhead_cpu import run as loop_run

    for r in range(a.rounds):
        for level in levels:
            load = os.getloadavg()[0]
            if level == "plan":
                out = loop_run(a.steps, 1, False)
                print(
                    f"round {r + 1} plan load {load:.2f} cpu_ratio {out['ratio_to_piqp']:.3f} "
                    f"travel_cpu_ratio {out['travel_ratio_to_piqp']:.3f} "
                    f"total_cpu_ms {out['plan_cpu_ms']:.3f} piqp_cpu_ms {out['piqp_cpu_ms']:.3f} "
                    f"plan_wall_ms {out['plan_wall_ms']:.3f}"
                )
                continue
            res = replay(rec, level)
            s = summary(
                res["cpu"],
                res["piqp_cpu"],
                res["wall"],
                res["piqp_wall"],
                travelling_mask(rec, level),
            )
            print(
                f"round {r + 1} {level} load {load:.2f} "
                + " ".join(f"{k} {v:.3f}" for k, v in s.items())
            )


if __name__ == "__main__":
    main()
