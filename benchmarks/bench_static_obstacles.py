"""Static-obstacle term: which rows per stage, and what the term costs (issue 11).

Two parts, both in one run:

``rows``: closed loops of the planner with a map and a :class:`~sqpnav.maps.RouteFollower`
on seeded scenes with walls (a wall with a door off the straight line, an L-shaped
corridor, rooms with random boxes), for every ``rows_per_stage`` K in ``--rows``
(K = 1 is the distance field's linearization at the nominal: the nearest cell only).
Per K: the share of plans whose *first QP step* (the QP's controls rolled out, before
the line search) enters the inflated obstacles, the share of returned plans with a
violated static margin, the smallest clearance of the executed motion, successes,
time to the goal, and the CPU time per plan.

``speed``: :func:`sqpnav.bench.plan.time_closed_loop` without and with the static map
(:func:`sqpnav.bench.plan.bench_map`), the RTI step among ``M`` people at horizon ``N``,
alternating in one run (``--repeats`` rounds of both); wall and CPU time per step and the
machine load. Two ratios, with / without: of the medians over all ``--steps`` plans (the
loop reaches its goal 7 m ahead in about 70-80 steps, so the plans at rest on the goal are
part of that median), and of the mean per step over the *travel window*, the steps before
the first of the two robots came within its radius of the goal (both are travelling there,
between the people and, with the map, the walls: the step the term is there for).

Run::

    python benchmarks/bench_static_obstacles.py [--episodes 20] [--rows 1,2,4,8]
        [--steps 60] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from sqpnav import Planner, PlannerConfig
from sqpnav.bench.plan import time_closed_loop
from sqpnav.config import StaticObstacleSettings
from sqpnav.maps import (
    NoRouteError,
    ObstacleCells,
    OccupancyGrid,
    RouteFollower,
    SignedDistanceField,
)
from sqpnav.models import Unicycle

R = 0.25  # robot radius [m]


def _door(rng: np.random.Generator) -> tuple[OccupancyGrid, np.ndarray, np.ndarray]:
    """A wall across y = 0 with one door of 0.9-1.4 m, off the straight line."""
    width = rng.uniform(0.9, 1.4)
    lo = rng.uniform(-4.0, 4.0 - width)
    walls = [[(-6, -0.1), (lo, -0.1), (lo, 0.1), (-6, 0.1)]]
    walls.append([(lo + width, -0.1), (6, -0.1), (6, 0.1), (lo + width, 0.1)])
    grid = OccupancyGrid.from_polygons(walls, 0.05, (-6, -5, 6, 5))
    start = np.array([rng.uniform(-4, 4), rng.uniform(-4, -2)])
    goal = np.array([rng.uniform(-4, 4), rng.uniform(2, 4)])
    return grid, start, goal


def _l_corridor(rng: np.random.Generator) -> tuple[OccupancyGrid, np.ndarray, np.ndarray]:
    """An L-shaped corridor of width 1.0-1.6 m."""
    w = rng.uniform(1.0, 1.6)
    occ_polys = [
        [(-1, -1), (8, -1), (8, 0), (-1, 0)],  # bottom wall
        [(-1, w), (8 - w, w), (8 - w, 9), (-1, 9)],  # inner block
        [(8, -1), (9, -1), (9, 9), (8, 9)],  # right wall
    ]
    grid = OccupancyGrid.from_polygons(occ_polys, 0.05, (-1, -1, 9, 9))
    start = np.array([0.5, w / 2])
    goal = np.array([8 - w / 2, 8.0])
    return grid, start, goal


def _boxes(rng: np.random.Generator) -> tuple[OccupancyGrid, np.ndarray, np.ndarray]:
    """An 8 m room with 4-8 random boxes; start and goal on opposite sides."""
    occ = np.zeros((160, 160), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for _ in range(int(rng.integers(4, 9))):
        i, j = rng.integers(20, 130, 2)
        a, b = rng.integers(4, 30, 2)
        occ[i : i + a, j : j + b] = True
    grid = OccupancyGrid.from_mask(occ, 0.05, (0.0, 0.0, 0.0))
    start = np.array([rng.uniform(0.6, 1.2), rng.uniform(0.6, 7.4)])
    goal = np.array([rng.uniform(6.8, 7.4), rng.uniform(0.6, 7.4)])
    return grid, start, goal


SCENES = {"door": _door, "l_corridor": _l_corridor, "boxes": _boxes}


def episode(scene: str, seed: int, rows: int, max_steps: int = 300) -> dict | None:
    """One closed loop (RTI) on ``scene``/``seed`` with ``rows`` half-spaces per stage."""
    rng = np.random.default_rng(seed)
    grid, start, goal = SCENES[scene](rng)
    sdf = SignedDistanceField.from_grid(grid)
    cells = ObstacleCells(sdf)
    if cells.clearance(start) < R + 0.1 or cells.clearance(goal) < R + 0.1:
        return None
    cfg = PlannerConfig(
        robot_radius=R,
        max_iterations=1,
        static_obstacles=StaticObstacleSettings(rows_per_stage=rows),
    )
    planner = Planner(cfg, static_map=cells)
    try:
        follower = RouteFollower(sdf, goal, clearance=R + 0.1, start=start, horizon=cfg.horizon)
    except NoRouteError:
        return None
    first_qp: list[np.ndarray] = []
    solve = planner.backend.solve

    def recording(qp, warm=None):
        res = solve(qp, warm)
        if res.z is not None:
            first_qp.append(qp.layout.split(res.z)[1].copy())
        return res

    planner.backend.solve = recording  # type: ignore[method-assign]
    model = Unicycle()
    d = goal - start
    x = np.array([*start, np.arctan2(d[1], d[0])])
    qp_bad = plan_bad = plans = 0
    worst = np.inf
    cpu = []
    reached = None
    for step in range(max_steps):
        ref, carrot = follower.reference(x[:2], cfg.dt)
        first_qp.clear()
        c0 = time.process_time()
        r = planner.plan(x, carrot, reference=ref)
        cpu.append((time.process_time() - c0) * 1e3)
        plans += 1
        if first_qp:
            qp_states = model.rollout(x, first_qp[0], cfg.dt)
            qp_bad += int(cells.clearance(qp_states[1:, :2]).min() < R - 1e-3)
        plan_bad += int(r.margins["static"].min() < -1e-3)
        x = model.step(x, r.control, cfg.dt)
        worst = min(worst, float(cells.clearance(x[:2])) - R)
        if np.hypot(*(x[:2] - goal)) < 0.3:
            reached = step + 1
            break
    return {
        "scene": scene,
        "seed": seed,
        "rows": rows,
        "plans": plans,
        "qp_step_in_obstacle": qp_bad,
        "plan_violated": plan_bad,
        "min_clearance": worst,
        "reached_steps": reached,
        "cpu_ms_median": float(np.median(cpu)),
        "replans": follower.replans,
    }


def rows_study(rows: list[int], episodes: int) -> list[dict]:
    """Per (scene, K): the sums and rates over ``episodes`` seeds."""
    out = []
    for scene in SCENES:
        for k in rows:
            eps = [e for s in range(episodes) if (e := episode(scene, s, k)) is not None]
            plans = sum(e["plans"] for e in eps)
            times = [e["reached_steps"] * 0.1 for e in eps if e["reached_steps"] is not None]
            out.append(
                {
                    "scene": scene,
                    "rows_per_stage": k,
                    "episodes": len(eps),
                    "plans": plans,
                    "qp_step_in_obstacle_rate": sum(e["qp_step_in_obstacle"] for e in eps) / plans,
                    "plan_violated_rate": sum(e["plan_violated"] for e in eps) / plans,
                    "min_clearance": min(e["min_clearance"] for e in eps),
                    "success": len(times) / len(eps),
                    "time_to_goal_s": float(np.mean(times)) if times else float("nan"),
                    "cpu_ms_median": float(np.median([e["cpu_ms_median"] for e in eps])),
                    "replans": sum(e["replans"] for e in eps),
                }
            )
            print(json.dumps(out[-1]), flush=True)
    return out


def speed_ab(horizon: int, obstacles: int, steps: int, repeats: int) -> dict:
    """The RTI step without and with the static map, alternating ``repeats`` rounds.

    Per round and arm: the median wall and CPU time over all ``steps`` plans [ms],
    the arrival step, and the mean CPU and wall time per step [ms] over the round's
    travel window (the steps before the first of the two arms arrived); the ratios
    (with / without) per round: of those, of the travel window's median CPU time,
    and of the mean CPU time over the travel steps where both arms solved one QP (no
    multistart: the RTI step itself; the multistart runs where the people and the
    walls together leave no plan meeting every constraint, a different situation from
    the one without walls); and their medians over the rounds.
    """
    c0, t0 = time.process_time(), time.perf_counter()
    rounds = []
    for r in range(repeats):
        runs = {}
        for with_map in (False, True):  # alternating: the same load for both
            out = time_closed_loop(
                horizon, obstacles, steps, 1, solver="piqp", static_map=with_map, per_step=True
            )
            runs[with_map] = out
        a, b = runs[False], runs[True]
        window = min(x["arrival_step"] or steps for x in (a, b))
        ca, cb = (np.array(x["per_step"]["cpu_ms"][:window]) for x in (a, b))
        wa, wb = (np.array(x["per_step"]["plan_ms"][:window]) for x in (a, b))
        qa, qb = (np.array(x["per_step"]["qps"][:window]) for x in (a, b))
        one = (qa == 1) & (qb == 1)  # steps where both arms solved one QP (no multistart)
        row = {
            "round": r + 1,
            "arrival_step": [a["arrival_step"], b["arrival_step"]],
            "travel_window": window,
            "median_cpu_ms": [a["plan_cpu_ms"], b["plan_cpu_ms"]],
            "median_wall_ms": [a["plan_ms"], b["plan_ms"]],
            "travel_mean_cpu_ms": [float(ca.mean()), float(cb.mean())],
            "travel_mean_wall_ms": [float(wa.mean()), float(wb.mean())],
            "median_cpu_ratio": b["plan_cpu_ms"] / a["plan_cpu_ms"],
            "median_wall_ratio": b["plan_ms"] / a["plan_ms"],
            "travel_cpu_ratio": float(cb.mean() / ca.mean()),
            "travel_wall_ratio": float(wb.mean() / wa.mean()),
            "travel_median_cpu_ratio": float(np.median(cb) / np.median(ca)),
            "travel_qps_per_step": [float(qa.mean()), float(qb.mean())],
            "one_qp_steps": int(one.sum()),
            "one_qp_cpu_ratio": float(cb[one].mean() / ca[one].mean()) if one.any() else None,
            "load": os.getloadavg()[0],
        }
        rounds.append(row)
        print(
            f"round {r + 1}: arrival {a['arrival_step']} / {b['arrival_step']}; all {steps} steps, "
            f"median CPU {a['plan_cpu_ms']:.2f} -> {b['plan_cpu_ms']:.2f} ms "
            f"({row['median_cpu_ratio']:.2f}x, wall {row['median_wall_ratio']:.2f}x); "
            f"travel window 0..{window - 1}, mean CPU {ca.mean():.2f} -> {cb.mean():.2f} ms "
            f"({row['travel_cpu_ratio']:.2f}x, wall {row['travel_wall_ratio']:.2f}x), median CPU "
            f"{row['travel_median_cpu_ratio']:.2f}x, QPs per step "
            f"{qa.mean():.2f} -> {qb.mean():.2f}; "
            f"the {row['one_qp_steps']} steps with one QP in both: mean CPU "
            f"{row['one_qp_cpu_ratio']:.2f}x; load {row['load']:.2f}",
            flush=True,
        )
    keys = (
        "median_cpu_ratio",
        "median_wall_ratio",
        "travel_cpu_ratio",
        "travel_wall_ratio",
        "travel_median_cpu_ratio",
        "one_qp_cpu_ratio",
    )
    summary = {
        key: float(np.median([x[key] for x in rounds if x[key] is not None])) for key in keys
    }
    med = [summary[k] for k in keys]
    print(
        f"RTI N={horizon} M={obstacles}, with / without the map, median of {repeats} rounds: "
        f"all steps {med[0]:.2f}x CPU ({med[1]:.2f}x wall); travel window mean "
        f"{med[2]:.2f}x CPU ({med[3]:.2f}x wall), median {med[4]:.2f}x CPU; one-QP steps "
        f"{med[5]:.2f}x CPU",
        flush=True,
    )
    return {
        "rounds": rounds,
        **summary,
        "run_cpu_s": time.process_time() - c0,
        "run_wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--rows", default="1,2,4,8")
    ap.add_argument("--steps", type=int, default=60, help="closed-loop steps of the speed A/B")
    ap.add_argument("--repeats", type=int, default=5, help="alternating A/B runs")
    ap.add_argument("--horizon", type=int, default=25)
    ap.add_argument("--obstacles", type=int, default=10)
    ap.add_argument("--skip-rows", action="store_true")
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    doc: dict = {"load_before": os.getloadavg()}
    if not args.skip_rows:
        doc["rows"] = rows_study([int(k) for k in args.rows.split(",")], args.episodes)
    if not args.skip_speed:
        doc["speed"] = speed_ab(args.horizon, args.obstacles, args.steps, args.repeats)
    doc["load_after"] = os.getloadavg()
    print("load", doc["load_before"], "->", doc["load_after"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(doc, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
