"""What every plan returned by :meth:`Planner.plan` must satisfy, checked from its definition.

Shared by the fault-injection and the property-based tests.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import norm

from sqpnav import GaussianPrediction, PlanResult, PlanStatus


def within_limits(
    controls: np.ndarray, u_prev: np.ndarray, lo: np.ndarray, hi: np.ndarray, rate: np.ndarray
) -> list[str]:
    """Violations of the bounds and of the rate windows ``[u_{k−1} − rate, u_{k−1} + rate]``.

    Exact (no tolerance): the windows are evaluated in float64 like the
    planner's projection. Where ``u_prev``'s window misses the bounds, ``u_0``
    must be the bound nearest to it.
    """
    bad = []
    if np.any(controls < lo) or np.any(controls > hi):
        bad.append(f"bounds: {controls.min(axis=0)}..{controls.max(axis=0)} vs {lo}..{hi}")
    last = u_prev
    for k, u in enumerate(controls):
        low, high = last - rate, last + rate
        for i in range(u.size):
            if low[i] > hi[i] or high[i] < lo[i]:  # u_prev's window misses the bounds
                want = hi[i] if low[i] > hi[i] else lo[i]
                if k == 0 and u[i] != want:
                    bad.append(f"u_0[{i}] = {u[i]}, expected the bound {want}")
            elif not low[i] <= u[i] <= high[i]:
                bad.append(f"rate: u_{k}[{i}] = {u[i]!r} outside [{low[i]!r}, {high[i]!r}]")
        last = u
    return bad


def margins_from_definition(
    states: np.ndarray, pred: GaussianPrediction, deltas: np.ndarray, robot_radius: float
) -> np.ndarray:
    """``‖p_k − μ_kj‖ − R_j − Φ⁻¹(1 − δ_kj)·sqrt(nᵀΣ_kj n)``, ``n`` along ``p_k − μ_kj`` (N, M)."""
    N = states.shape[0] - 1
    d = states[None, 1:, :2] - pred.means[:, 1 : N + 1]  # (M, N, 2)
    dist = np.linalg.norm(d, axis=-1)
    n = d / np.maximum(dist, 1e-300)[..., None]
    s = np.sqrt(np.einsum("mki,mkij,mkj->mk", n, pred.covariances[:, 1 : N + 1], n))
    z = norm.ppf(1.0 - deltas)  # (N, M)
    return (dist - (pred.radii + robot_radius)[:, None] - z.T * s).T


def check_plan(
    res: PlanResult,
    x0: np.ndarray,
    u_prev: np.ndarray,
    planner,
    pred: GaussianPrediction | None = None,
) -> list[str]:
    """Everything wrong with ``res`` as a command and a plan (empty when it is valid)."""
    cfg = planner.config
    N = cfg.horizon
    bad: list[str] = []
    u = res.control
    if not (isinstance(u, np.ndarray) and u.dtype == np.float64 and u.shape == (2,)):
        return [f"control {u!r} is not a float64 array of shape (2,)"]
    if not (isinstance(res.controls, np.ndarray) and res.controls.dtype == np.float64):
        return [f"controls of type {type(res.controls)}"]
    if res.controls.shape != (N, 2) or res.states.shape != (N + 1, 3):
        return [f"shapes {res.controls.shape}, {res.states.shape}"]
    for name in ("control", "controls", "states", "margins", "slacks"):
        if not np.all(np.isfinite(getattr(res, name))):
            bad.append(f"non-finite {name}")
    if not np.isfinite(res.cost):
        bad.append("non-finite cost")
    if bad:
        return bad
    if not np.array_equal(u, res.controls[0]):
        bad.append("control != controls[0]")
    lo = np.array([cfg.v_bounds[0], cfg.w_bounds[0]])
    hi = np.array([cfg.v_bounds[1], cfg.w_bounds[1]])
    rate = np.array(
        [
            cfg.a_max * cfg.dt if cfg.a_max is not None else np.inf,
            cfg.alpha_max * cfg.dt if cfg.alpha_max is not None else np.inf,
        ]
    )
    bad += within_limits(res.controls, u_prev, lo, hi, rate)
    rolled = planner.model.rollout(x0, res.controls, cfg.dt)
    if not np.allclose(res.states, rolled, rtol=1e-12, atol=1e-12):
        bad.append(f"states are not the rollout (off by {np.abs(res.states - rolled).max():.3g})")
    if pred is not None and pred.num_obstacles:
        want = margins_from_definition(rolled, pred, res.deltas, cfg.robot_radius)
        if not np.allclose(res.margins, want, rtol=1e-9, atol=1e-9):
            bad.append(f"margins off by {np.abs(res.margins - want).max():.3g}")
    if res.status is PlanStatus.SOLVED and res.min_margin < -cfg.sqp.margin_tolerance:
        bad.append(f"status solved with margin {res.min_margin}")
    return bad
