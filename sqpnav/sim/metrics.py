"""Per-episode metrics and their aggregation with 95 % confidence intervals.

Per episode (:func:`episode_metrics`):

- ``outcome``: ``success`` / ``collision`` / ``timeout``;
- ``collision_kind``: ``appeared`` / ``at_rest`` / ``from_behind`` /
  ``avoidable`` for a collision with a person (see
  :func:`sqpnav.sim.world.collision_kind`), ``wall`` for one with a wall,
  else ``None``; ``unavoidable``: a collision of the first three kinds
  (:data:`sqpnav.sim.world.UNAVOIDABLE_KINDS`), ``avoidable_collision``: of the fourth,
  ``wall_collision``: of the fourth (``collision = unavoidable +
  avoidable_collision + wall_collision``);
- ``nav_time`` [s]: episode time (reported over successes only when aggregated);
- ``path_length`` [m]: sum of the robot's step lengths;
- ``spl``: success weighted by path length, ``S · ℓ / max(p, ℓ)`` with ``ℓ``
  the straight-line start–goal distance and ``p`` the path length;
- ``min_distance`` [m]: minimum surface clearance to the humans (CrowdNav's
  swept ``closest_dist``; negative at a collision);
- ``danger_frequency``: share of steps with clearance < 0.2 m
  (CrowdNav's discomfort distance);
- ``intrusion_time`` [s]: personal-space intrusion time, the time with
  surface clearance to the nearest person < 0.45 m (``PERSONAL_SPACE``; the
  steps with a swept clearance below it, times ``dt``);
- ``min_ttc`` [s]: minimum time to collision with any person over the
  episode, at the current velocities of both (``EpisodeLog.ttc``, see
  :func:`sqpnav.sim.world.time_to_collision`), capped at ``TTC_CAP`` = 10 s
  (no one on a collision course within 10 s, or no people);
- ``wall_collision``: the episode ended in a collision with a wall;
  ``min_wall_distance`` [m]: minimum swept surface clearance to the walls
  (``inf`` without walls; negative at a wall collision);
- ``path_irregularity`` [rad/m]: unnecessary turning per metre of path.
  The turning of a polyline from heading ``θ₀`` is ``|wrap(φ₁ − θ₀)| +
  Σ_k |wrap(φ_{k+1} − φ_k)|`` over the directions ``φ_k`` of its segments
  (segments shorter than 1 mm are skipped); the irregularity is ``max(0,
  turning(path) − turning(route)) / path_length`` with ``route`` the robot's
  global route on the map (``EpisodeLog.route``; the start–goal segment
  without a map): zero for a robot that turns exactly as much as its route
  needs (after Guzzi et al. 2013, "unnecessary turning per unit path length");
- ``jerk`` [m/s³]: mean norm of the third finite difference of the
  robot's positions (``Δ²v/dt²`` of the per-step velocities);
- ``plan_ms_median``, ``plan_ms_p95``, ``plan_ms_max`` [ms]: wall time of
  the policy per step; ``plan_cpu_ms_median``, ``plan_cpu_ms_p95``,
  ``plan_cpu_ms_max`` [ms]: its CPU time (the planning thread's), the clock
  of the crowd policy's time budget, comparable with the budget on a loaded
  machine;
- ``solver_failures``: steps whose planner status was present and neither
  ``"solved"`` nor ``"deadline"`` (a safe plan cut short by the time budget);
  ``fallbacks``: steps flagged as fallback;
- ``collider_present_time`` [s]: for a collision, how long the person nearest
  to the robot at the colliding step had been present in the episode before
  it (recorded people enter and leave; a person who appears next to the robot
  could not be seen in time: the tracker confirms a track after 3 detections),
  else ``None``.

Aggregation (:func:`aggregate`): rates with Wilson score intervals, means
with Student-t intervals (``mean ± t_{0.975, n−1} s/√n``); planner times are
pooled over all steps of all episodes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from scipy import stats

from sqpnav._validation import FloatArray
from sqpnav.sim.world import UNAVOIDABLE_KINDS, EpisodeLog

__all__ = [
    "DANGER_DISTANCE",
    "PERSONAL_SPACE",
    "TTC_CAP",
    "aggregate",
    "episode_metrics",
    "mean_ci",
    "path_turning",
    "wilson_interval",
]

DANGER_DISTANCE = 0.2  # [m]
PERSONAL_SPACE = 0.45  # [m]
TTC_CAP = 10.0  # [s]
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion.

    ``(p̂ + z²/2n ± z·sqrt(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)``; ``(nan, nan)``
    for ``n = 0``.
    """
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(
    values: Sequence[float] | FloatArray, level: float = 0.95
) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval ``(mean, low, high)``.

    Non-finite values are dropped; ``nan`` bounds with fewer than two values.
    """
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    m = float(np.mean(x))
    if n < 2:
        return (m, math.nan, math.nan)
    se = float(np.std(x, ddof=1)) / math.sqrt(n)
    t = float(stats.t.ppf(0.5 + level / 2, n - 1))
    return (m, m - t * se, m + t * se)


def path_turning(points: FloatArray, heading: float, min_step: float = 1e-3) -> float:
    """Total absolute turning [rad] along a polyline (K, 2) [m] starting at ``heading`` [rad].

    ``|wrap(φ₁ − θ₀)| + Σ_k |wrap(φ_{k+1} − φ_k)|`` over the directions ``φ_k`` of
    the segments longer than ``min_step`` [m] (``wrap`` to [−π, π)).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    d = np.diff(p, axis=0)
    d = d[np.hypot(d[:, 0], d[:, 1]) > min_step]
    if d.shape[0] == 0:
        return 0.0
    phi = np.concatenate([[heading], np.arctan2(d[:, 1], d[:, 0])])
    turn = (np.diff(phi) + math.pi) % (2.0 * math.pi) - math.pi
    return float(np.sum(np.abs(turn)))


def episode_metrics(log: EpisodeLog) -> dict[str, Any]:
    """The per-episode metrics of ``log`` (see the module docstring)."""
    pos = log.robot_states[:, :2]
    steps = np.diff(pos, axis=0)
    path = float(np.sum(np.hypot(steps[:, 0], steps[:, 1]))) if steps.size else 0.0
    ell = float(np.hypot(*(log.goal - log.start[:2])))
    success = log.outcome == "success"
    spl = (ell / max(path, ell) if ell > 0 else 1.0) if success else 0.0
    c = log.clearances
    finite = c[np.isfinite(c)]
    n_steps = max(len(c), 1)
    vel = log.robot_velocities
    if vel.shape[0] >= 3:
        jerk_vec = np.diff(vel, n=2, axis=0) / (log.dt**2)
        jerk = float(np.mean(np.hypot(jerk_vec[:, 0], jerk_vec[:, 1])))
    else:
        jerk = 0.0
    # "deadline": a plan cut short by the time budget that meets every chance constraint
    failures = sum(1 for s in log.statuses if s is not None and s not in ("solved", "deadline"))
    collided = log.outcome == "collision"
    unavoidable = collided and log.collision in UNAVOIDABLE_KINDS
    wall_hit = collided and log.collision == "wall"
    ttc = np.asarray(log.ttc, dtype=np.float64)
    min_ttc = min(float(ttc.min()), TTC_CAP) if ttc.size else TTC_CAP
    wc = np.asarray(log.wall_clearances, dtype=np.float64)
    route = log.route if log.route is not None else np.vstack([log.start[:2], log.goal])
    extra = path_turning(pos, float(log.start[2])) - path_turning(route, float(log.start[2]))
    irregularity = max(0.0, extra) / path if path > 0 else 0.0
    return {
        "collider_present_time": _collider_present_time(log) if collided else None,
        "outcome": log.outcome,
        "success": success,
        "collision": collided,
        "collision_kind": log.collision if collided else None,
        "unavoidable": unavoidable,
        "avoidable_collision": collided and not unavoidable and not wall_hit,
        "wall_collision": wall_hit,
        "timeout": log.outcome == "timeout",
        "nav_time": float(log.time),
        "steps": int(log.steps),
        "path_length": path,
        "spl": float(spl),
        "min_distance": float(finite.min()) if finite.size else math.inf,
        "danger_frequency": float(np.count_nonzero(c < DANGER_DISTANCE)) / n_steps,
        "intrusion_time": float(np.count_nonzero(c < PERSONAL_SPACE)) * log.dt,
        "min_ttc": float(min_ttc),
        "min_wall_distance": float(wc.min()) if wc.size else math.inf,
        "path_irregularity": float(irregularity),
        "jerk": jerk,
        **_time_stats("plan_ms", np.asarray(log.plan_ms, dtype=np.float64)),
        **_time_stats("plan_cpu_ms", np.asarray(log.plan_cpu_ms, dtype=np.float64)),
        "solver_failures": int(failures),
        "fallbacks": int(np.count_nonzero(log.fallbacks)),
        "has_status": any(s is not None for s in log.statuses),
    }


def _collider_present_time(log: EpisodeLog) -> float:
    """Time [s] the person nearest the robot at the last step had been present before it."""
    k = max(log.steps - 1, 0)
    hp = log.human_positions
    if hp.shape[1] == 0 or k >= hp.shape[0]:
        return math.nan
    d = np.hypot(*(hp[k] - log.robot_states[k, :2]).T)
    if not np.any(np.isfinite(d)):
        return math.nan
    j = int(np.nanargmin(d))
    absent = np.flatnonzero(~np.isfinite(hp[: k + 1, j, 0]))
    first = int(absent[-1]) + 1 if absent.size else 0
    return float((k - first) * log.dt)


def _clean(v: float) -> float | None:
    return None if not math.isfinite(v) else v


def _time_stats(key: str, ms: FloatArray) -> dict[str, float]:
    """``{key}_median``, ``{key}_p95``, ``{key}_max`` of step times ``ms`` (NaN when empty)."""
    ms = ms[np.isfinite(ms)]
    if not ms.size:
        return {f"{key}_median": math.nan, f"{key}_p95": math.nan, f"{key}_max": math.nan}
    return {
        f"{key}_median": float(np.median(ms)),
        f"{key}_p95": float(np.percentile(ms, 95)),
        f"{key}_max": float(np.max(ms)),
    }


def _pooled_stats(
    key: str, steps: Iterable[FloatArray] | None, rows: list[dict[str, Any]], optional: bool
) -> dict[str, float | None]:
    """:func:`_time_stats` of per-episode step times pooled over the episodes.

    Without ``steps`` the rows' ``{key}_median`` are pooled instead (missing
    ones count as undefined when ``optional``); undefined results are ``None``.
    """
    if steps is not None:
        ms = np.concatenate(
            [np.asarray(a, dtype=np.float64).ravel() for a in steps] or [np.zeros(0)]
        )
    else:
        name = f"{key}_median"
        ms = np.array(
            [r.get(name, math.nan) if optional else r[name] for r in rows], dtype=np.float64
        )
    return {k: _clean(v) for k, v in _time_stats(key, ms).items()}


def aggregate(
    rows: Iterable[dict[str, Any]],
    plan_ms: Iterable[FloatArray] | None = None,
    plan_cpu_ms: Iterable[FloatArray] | None = None,
) -> dict[str, Any]:
    """Summary of episode metric rows with 95 % CIs (non-finite values → ``None``).

    Parameters
    ----------
    rows : iterable of dict
        Rows from :func:`episode_metrics`.
    plan_ms : iterable of ndarray, optional
        Per-episode step times [ms], pooled for the median/p95/max; without
        them the per-episode medians are pooled instead.
    plan_cpu_ms : iterable of ndarray, optional
        Per-episode step CPU times [ms], pooled the same way into
        ``plan_cpu_ms_median`` / ``_p95`` / ``_max`` (from the rows'
        ``plan_cpu_ms_median`` without them; ``None`` when no row has it).
    """
    rows = list(rows)
    n = len(rows)
    out: dict[str, Any] = {"episodes": n}
    for key in (
        "success",
        "collision",
        "timeout",
        "unavoidable",
        "avoidable_collision",
        "wall_collision",
    ):
        k = sum(1 for r in rows if r.get(key, False))
        lo, hi = wilson_interval(k, n)
        out[key] = k / n if n else None
        out[f"{key}_ci"] = [_clean(lo), _clean(hi)]
    succ = [r["nav_time"] for r in rows if r["success"]]
    for key, vals in (
        ("nav_time", succ),
        ("path_length", [r["path_length"] for r in rows]),
        ("spl", [r["spl"] for r in rows]),
        ("min_distance", [r["min_distance"] for r in rows]),
        ("danger_frequency", [r["danger_frequency"] for r in rows]),
        ("intrusion_time", [r["intrusion_time"] for r in rows]),
        ("min_ttc", [r.get("min_ttc", math.nan) for r in rows]),
        ("min_wall_distance", [r.get("min_wall_distance", math.nan) for r in rows]),
        ("path_irregularity", [r.get("path_irregularity", math.nan) for r in rows]),
        ("jerk", [r["jerk"] for r in rows]),
    ):
        m, lo, hi = mean_ci(vals)
        out[key] = _clean(m)
        out[f"{key}_ci"] = [_clean(lo), _clean(hi)]
    out.update(_pooled_stats("plan_ms", plan_ms, rows, optional=False))
    # rows made before the CPU time was recorded have none
    out.update(_pooled_stats("plan_cpu_ms", plan_cpu_ms, rows, optional=True))
    out["solver_failures"] = int(sum(r["solver_failures"] for r in rows))
    out["fallbacks"] = int(sum(r["fallbacks"] for r in rows))
    out["total_steps"] = int(sum(r["steps"] for r in rows))
    return out
