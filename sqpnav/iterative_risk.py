"""Iterative risk allocation (Ono & Williams 2008; docs/theory.md).

A total budget ``δ_total`` bounds the probability of any collision over the
horizon through the union bound, ``Pr(∪_kj A_kj) ≤ Σ_kj δ_kj ≤ δ_total``
(docs/theory.md, "Risk allocation"). A uniform split wastes most of it on constraints that are
far from binding. IRA alternates

1. plan with the current ``δ_kj`` (one full SQP :meth:`Planner.plan` call);
2. for every *inactive* constraint (margin > ``active_tolerance`` plus the
   SQP's ``constraint_backoff``) lower
   ``δ_kj`` toward the risk the plan actually takes there,
   ``r_kj = Φ((R_j − ‖p_k − μ_kj‖)/s_kj)`` (the half-space probability along
   ``n = (p_k − μ_kj)/‖·‖``, ≤ ``δ_kj`` because the margin is positive):
   ``δ ← α·δ + (1 − α)·r``;
3. give the freed budget ``δ_total − Σ δ`` to the *active* constraints in
   equal shares (water-filling below each constraint's cap ``≤ 0.5``),

so that every allocation satisfies ``Σ w·δ + fixed ≤ δ_total`` and every
``δ ∈ (0, 0.5]``. Each iterate is a plan at the same total risk, so keeping
the cheapest feasible one can only improve on the uniform allocation (the
first iterate).

For mixtures (:class:`~sqpnav.prediction.MixturePrediction`) the rows are the
strategy's constrained modes with weights ``w = π_m`` (1 for an envelope) and
``fixed`` the risk of unconstrained modes, so that
``Pr(any collision) ≤ Σ_kj (Σ_rows π δ + D_j) ≤ δ_total``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import norm

from sqpnav._validation import (
    FloatArray,
    as_array,
    check_psd_2x2,
    in_range,
    nonnegative,
    positive,
    positive_int,
)
from sqpnav.errors import ConfigError, InputError
from sqpnav.prediction.gaussian import GaussianPrediction
from sqpnav.prediction.mixture import MixtureConstraints, MixturePrediction

if TYPE_CHECKING:
    from sqpnav.planner import Planner, PlannerMemory, PlanResult

__all__ = ["IRAResult", "IterativeRiskAllocator", "actual_risks", "fit_budget", "reallocate"]

#: largest risk a single constraint may get (``z = 0``)
DELTA_CAP = 0.5
#: relative slack on the budget checks (floating point)
_BUDGET_RTOL = 1e-12


def reallocate(
    deltas: ArrayLike,
    risks: ArrayLike,
    active: ArrayLike,
    budget: float,
    *,
    weights: ArrayLike | None = None,
    upper: ArrayLike = DELTA_CAP,
    mixing: float = 0.5,
    floor: float = 1e-10,
) -> FloatArray:
    """One IRA reallocation step: tighten inactive constraints, share the rest among active ones.

    Parameters
    ----------
    deltas : (N, M)
        Current risks ``δ_kj`` in (0, 0.5], with ``Σ w·δ ≤ budget``.
    risks : (N, M)
        Risk the current plan takes at each constraint (``≤ δ`` where inactive).
    active : (N, M) bool
        Constraints that bind (or are violated).
    budget : float
        ``δ_total`` minus any fixed risk.
    weights : (M,), optional
        Weight ``w_j`` of column ``j`` in the budget (default 1).
    upper : scalar or (N, M)
        Cap of every ``δ`` (≤ 0.5).
    mixing : float
        ``α`` in [0, 1): ``δ ← α·δ + (1 − α)·max(r, floor)`` on inactive ones.
    floor : float
        Smallest risk ever assigned (> 0, so that ``z`` stays finite).

    Returns
    -------
    (N, M)
        New risks with ``Σ w·δ ≤ budget`` and ``floor ≤ δ ≤ upper``
        (entries already below ``floor`` are left as they are).
    """
    d = as_array("deltas", deltas, (None, None))
    if np.any((d <= 0.0) | (d > DELTA_CAP)):
        k, j = (int(i) for i in np.argwhere((d <= 0.0) | (d > DELTA_CAP))[0])
        raise InputError(f"deltas[{k}, {j}] must be in (0, 0.5], got {d[k, j]}")
    try:
        r = np.array(risks, dtype=np.float64)  # NaN allowed: an undefined risk counts as 1
    except (TypeError, ValueError) as exc:
        raise InputError(f"risks must be numeric, got {risks!r}") from exc
    if r.shape != d.shape:
        raise InputError(f"risks must have shape {d.shape} like deltas, got {r.shape}")
    act = np.asarray(active)
    if act.shape != d.shape or act.dtype.kind not in "biu":
        raise InputError(f"active must be a boolean array of shape {d.shape}, got {act.shape}")
    act = act.astype(bool)
    budget = nonnegative("budget", budget)
    w = np.ones(d.shape[1]) if weights is None else _weights(weights, d.shape[1])
    W = np.broadcast_to(w[None, :], d.shape)
    up = as_array("upper", upper)
    try:
        cap = np.broadcast_to(np.minimum(up, DELTA_CAP), d.shape)
    except ValueError:
        raise InputError(f"upper must broadcast to {d.shape}, got shape {up.shape}") from None
    if np.any(cap <= 0.0):
        raise InputError("upper must be > 0")
    in_range("mixing", mixing, 0.0, 1.0, low_open=False, high_open=True)
    floor = positive("floor", floor)
    target = np.clip(np.nan_to_num(r, nan=1.0), floor, None)
    lowered = np.minimum(mixing * d + (1.0 - mixing) * target, d)
    new = np.where(act, d, lowered)
    residual = budget - float(np.sum(W * new))
    free = act & (new < cap) & (W > 0)
    for _ in range(new.size + 1):  # water-filling: each pass caps ≥ 1 entry or spends all
        if residual <= budget * _BUDGET_RTOL or not free.any():
            break
        share = residual / float(W[free].sum())
        cand = np.where(free, np.minimum(new + share, cap), new)
        residual -= float(np.sum(W * (cand - new)))
        new = cand
        free &= new < cap
    return fit_budget(new, W, budget)


def fit_budget(deltas: ArrayLike, weights: ArrayLike, budget: float) -> FloatArray:
    """Scale ``deltas`` down (if needed) so that ``Σ weights·deltas ≤ budget`` holds in floats.

    Parameters
    ----------
    deltas : (N, M)
        Risks ≥ 0.
    weights : (N, M) or (M,)
        Budget weights ≥ 0.
    budget : float
        ≥ 0.
    """
    d = as_array("deltas", deltas, (None, None))
    if np.any(d < 0):
        raise InputError(f"deltas must be >= 0, got {float(d.min())}")
    w = as_array("weights", weights)
    try:
        W = np.broadcast_to(w, d.shape)
    except ValueError:
        raise InputError(f"weights must broadcast to {d.shape}, got shape {w.shape}") from None
    if np.any(W < 0):
        raise InputError(f"weights must be >= 0, got {float(W.min())}")
    budget = nonnegative("budget", budget)
    for _ in range(60):
        total = float(np.sum(W * d))
        if total <= budget:
            break
        d = d * (budget / total) * (1.0 - 1e-14)  # rounding can leave Σ a few ulps above
    return d


def actual_risks(
    positions: ArrayLike,
    prediction: GaussianPrediction,
    robot_radius: float,
    robot_covariance: ArrayLike | None = None,
) -> FloatArray:
    """Half-space collision risk ``Φ((R − ‖p_k − μ_kj‖)/s_kj)`` (N, M) of a plan.

    Parameters
    ----------
    positions : (N, 2)
        Planned positions ``p_1..p_N`` [m].
    prediction : GaussianPrediction
        Obstacles (stages ``1..N`` are used).
    robot_radius : float
        [m].
    robot_covariance : (2, 2) or (N+1, 2, 2), optional
        Robot position covariance [m²].

    Notes
    -----
    ``s = sqrt(nᵀΣn)`` along ``n = (p − μ)/‖p − μ‖``; this is the quantity the
    margin compares with ``δ`` (margin ≥ 0 ⇔ risk ≤ δ). With ``s = 0`` the
    risk is 1 inside ``R`` and 0 outside; at ``p = μ`` it is 1.

    Returns
    -------
    (N, M)
        Risks in [0, 1].
    """
    p = as_array("positions", positions, (None, 2))
    N = p.shape[0]
    if not isinstance(prediction, GaussianPrediction):
        raise InputError(
            f"prediction must be a GaussianPrediction, got {type(prediction).__name__}"
        )
    if prediction.horizon < N:
        raise InputError(f"prediction covers {prediction.horizon} steps but positions has {N}")
    robot_radius = nonnegative("robot_radius", robot_radius)
    mu = prediction.means[:, 1 : N + 1]
    cov = prediction.covariances[:, 1 : N + 1]
    if robot_covariance is not None:
        rc = as_array("robot_covariance", robot_covariance)
        if rc.shape == (N + 1, 2, 2):
            rc = rc[1:]
        elif rc.shape == (2, 2):
            rc = np.broadcast_to(rc, (N, 2, 2))
        else:
            raise InputError(
                f"robot_covariance must have shape (2, 2) or ({N + 1}, 2, 2), got {rc.shape}"
            )
        check_psd_2x2("robot_covariance", rc)
        cov = cov + rc[None]
    d = p[None] - mu  # (M, N, 2)
    dist = np.linalg.norm(d, axis=-1)
    n = d / np.where(dist > 0, dist, 1.0)[..., None]
    s = np.sqrt(np.clip(np.einsum("mka,mkab,mkb->mk", n, cov, n), 0.0, None))
    R = (prediction.radii + robot_radius)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        risk = np.where(s > 0, norm.cdf((R - dist) / np.where(s > 0, s, 1.0)), dist <= R)
    risk = np.where(dist > 0, risk, 1.0)
    return np.ascontiguousarray(risk.T)


@dataclass
class IRAResult:
    """The outcome of :meth:`IterativeRiskAllocator.plan`.

    Attributes
    ----------
    result : PlanResult
        The kept plan (cheapest with all margins ≥ 0, else least violating).
    deltas : (N, M')
        The allocation of the kept plan.
    uniform : PlanResult
        The first iterate: the plan with the uniform allocation.
    costs : list of float
        Plan cost per iteration.
    feasible : list of bool
        Whether each iterate had all margins ≥ 0.
    totals : list of float
        ``Σ w·δ + fixed`` per iteration (each ≤ ``delta_total``).
    allocations : list of (N, M') arrays
        The allocation each iterate was planned with.
    best_iteration : int
    converged : bool
        The iteration stopped on its own criteria rather than the iteration limit.
    """

    result: PlanResult
    deltas: FloatArray
    uniform: PlanResult
    costs: list[float] = field(default_factory=list)
    feasible: list[bool] = field(default_factory=list)
    totals: list[float] = field(default_factory=list)
    allocations: list[FloatArray] = field(default_factory=list)
    best_iteration: int = 0
    converged: bool = False

    @property
    def iterations(self) -> int:
        """Number of plans computed."""
        return len(self.costs)


class IterativeRiskAllocator:
    """Wraps a :class:`~sqpnav.planner.Planner` with iterative risk allocation.

    Parameters
    ----------
    planner : Planner
        The planner (its own risk fields are not used: the allocator passes
        ``deltas=``). Every iteration re-plans from the planner's memory at
        the time of the call (previous plan, last control, warm start); after
        the call the memory is that of the kept plan, so the allocator can be
        used in a receding-horizon loop.
    delta_total : float
        Bound on the probability of any collision over the horizon, in (0, 0.5].
    max_iterations : int
        Plans per call (the first is the uniform allocation).
    mixing : float
        ``α`` in [0, 1) (Ono & Williams' interpolation between the current
        risk and the actual one on inactive constraints).
    active_tolerance : float
        [m] a constraint with margin ≤ this (plus the SQP's
        ``constraint_backoff``) counts as active.
    tolerance : float
        Stop when the cost changes by less than ``tolerance·(1 + |J|)``.
    delta_floor : float
        Smallest risk assigned to any constraint (> 0).
    constraint_options : dict, optional
        Keyword arguments of :meth:`MixturePrediction.as_constraints` (e.g.
        ``drop_fraction``, ``envelope_delta_max``). For the ``"envelope"``
        strategy ``envelope_delta_max`` defaults to ``min(10·δ₀, 0.45)`` with
        ``δ₀`` the uniform share, so that active rows can be raised.
    """

    def __init__(
        self,
        planner: Planner,
        delta_total: float,
        *,
        max_iterations: int = 8,
        mixing: float = 0.5,
        active_tolerance: float = 1e-3,
        tolerance: float = 1e-4,
        delta_floor: float = 1e-10,
        constraint_options: dict[str, Any] | None = None,
    ) -> None:
        from sqpnav.planner import Planner  # here: sqpnav.planner imports this package

        if not isinstance(planner, Planner):
            raise ConfigError(f"planner must be a Planner, got {type(planner).__name__}")
        self.planner = planner
        self.delta_total = in_range(
            "delta_total", delta_total, 0, 0.5, low_open=True, high_open=False
        )
        self.max_iterations = positive_int("max_iterations", max_iterations)
        self.mixing = in_range("mixing", mixing, 0, 1, low_open=False, high_open=True)
        self.active_tolerance = nonnegative("active_tolerance", active_tolerance)
        self.tolerance = positive("tolerance", tolerance)
        self.delta_floor = positive("delta_floor", delta_floor)
        options = {} if constraint_options is None else constraint_options
        if not isinstance(options, dict):
            raise ConfigError(f"constraint_options must be a dict, got {type(options).__name__}")
        unknown = sorted(set(options) - set(_CONSTRAINT_OPTIONS))
        if unknown:
            raise ConfigError(
                f"unknown constraint_options {unknown}; valid: {list(_CONSTRAINT_OPTIONS)}"
            )
        self.constraint_options = dict(options)

    # ---------------------------------------------------------------- setup
    def constraints(
        self, prediction: GaussianPrediction | MixturePrediction
    ) -> tuple[GaussianPrediction | MixtureConstraints, FloatArray, FloatArray, float, FloatArray]:
        """The constrained rows, their weights, caps, fixed risk and uniform start.

        Returns
        -------
        rows : GaussianPrediction
            What the planner constrains (M' rows).
        weights : (M',)
            Weight of every row in the budget.
        upper : (N, M')
            Cap of every risk.
        fixed : float
            Risk of unconstrained mixture modes over the horizon.
        start : (N, M')
            The uniform allocation: ``δ_total / (N·M)`` per source obstacle and
            stage, spread over modes by the mixture strategy.
        """
        cfg = self.planner.config
        N = cfg.horizon
        if isinstance(prediction, GaussianPrediction):
            M = prediction.num_obstacles
            w = np.ones(M)
            upper = np.full((N, M), DELTA_CAP)
            start = np.full((N, M), self.delta_total / (N * M) if M else 0.0)
            start = fit_budget(np.minimum(start, DELTA_CAP), w, self.delta_total)
            return prediction, w, upper, 0.0, start
        uniform = cfg.replace(
            risk_allocation="uniform", delta_total=self.delta_total, split_obstacles=True
        )
        options = dict(self.constraint_options)
        if not isinstance(prediction, MixturePrediction):
            raise InputError(
                "prediction must be a GaussianPrediction or a MixturePrediction, "
                f"got {type(prediction).__name__}"
            )
        strategy = options.get("strategy", cfg.mixture_strategy)
        if strategy == "envelope" and "envelope_delta_max" not in options:
            M = prediction.num_obstacles or 1
            options["envelope_delta_max"] = min(10.0 * self.delta_total / (N * M), 0.45)
        rows = prediction.as_constraints(uniform, **options)
        w = np.asarray(rows.risk_weights, dtype=np.float64)
        upper = np.asarray(rows.delta_upper, dtype=np.float64)[:N]
        fixed = float(rows.fixed_risk())
        if fixed >= self.delta_total:
            raise ConfigError(
                f"unconstrained mixture modes already take {fixed:.3g} of delta_total="
                f"{self.delta_total}"
            )
        start = np.minimum(np.asarray(rows.deltas, dtype=np.float64), upper)
        return rows, w, upper, fixed, fit_budget(start, w, self.delta_total - fixed)

    # ----------------------------------------------------------------- plan
    def plan(
        self,
        state: ArrayLike,
        goal: ArrayLike,
        prediction: GaussianPrediction | MixturePrediction,
        *,
        robot_covariance: ArrayLike | None = None,
        **plan_kwargs: Any,
    ) -> IRAResult:
        """Plan with iterative risk allocation.

        Parameters
        ----------
        state : (3,)
            Robot state ``[x, y, θ]`` [m, m, rad].
        goal : (2,)
            Goal [m].
        prediction : GaussianPrediction or MixturePrediction
            Obstacles over at least ``N`` steps.
        robot_covariance : (2, 2) or (N+1, 2, 2), optional
            Robot position covariance [m²].
        **plan_kwargs
            Passed to :meth:`Planner.plan` (``reference``, ``previous_control``).

        Returns
        -------
        IRAResult
            ``result.extras["iterative_risk"]`` also holds the per-iteration
            costs and totals.
        """
        if "deltas" in plan_kwargs:
            raise InputError("IterativeRiskAllocator chooses the deltas; do not pass deltas=")
        unknown = sorted(set(plan_kwargs) - set(_PLAN_KWARGS))
        if unknown:
            raise InputError(
                f"unknown keyword argument(s) {unknown}; Planner.plan options passed through: "
                f"{list(_PLAN_KWARGS)}"
            )
        planner = self.planner
        cfg = planner.config
        rows, w, upper, fixed, deltas = self.constraints(prediction)
        budget = self.delta_total - fixed
        if robot_covariance is not None:
            robot_covariance = as_array("robot_covariance", robot_covariance)
        memory = _memory(planner)
        out: IRAResult | None = None
        best: tuple[PlanResult, FloatArray, PlannerMemory] | None = None
        best_it = 0
        prev_cost: float | None = None
        converged = False
        for it in range(self.max_iterations):
            _restore(planner, memory)
            res = planner.plan(
                state, goal, rows, deltas=deltas, robot_covariance=robot_covariance, **plan_kwargs
            )
            after = _memory(planner)
            feasible = res.margins.size == 0 or bool(res.margins.min() >= -cfg.sqp.margin_tolerance)
            total = float(np.sum(w[None, :] * deltas)) + fixed
            if out is None:
                out = IRAResult(result=res, deltas=deltas.copy(), uniform=res)
            out.costs.append(float(res.cost))
            out.feasible.append(feasible and not res.status.is_fallback)
            out.totals.append(total)
            out.allocations.append(deltas.copy())
            if best is None or _better(res, out.feasible[-1], best[0], out.feasible[best_it]):
                best, best_it = (res, deltas.copy(), after), it
            if res.margins.size == 0:
                converged = True
                break
            # the SQP keeps QP rows ``constraint_backoff`` inside the margin: a row that
            # binds in the QP shows that margin in the result
            backoff = float(getattr(cfg.sqp, "constraint_backoff", 0.0))
            active = res.margins <= self.active_tolerance + backoff
            if not active.any():
                converged = True
                break
            if prev_cost is not None and abs(prev_cost - res.cost) <= self.tolerance * (
                1.0 + abs(res.cost)
            ):
                converged = True
                break
            prev_cost = float(res.cost)
            risks = actual_risks(
                res.states[1:, :2], _gaussians(rows), cfg.robot_radius, robot_covariance
            )
            new = reallocate(
                deltas,
                risks,
                active,
                budget,
                weights=w,
                upper=upper,
                mixing=self.mixing,
                floor=self.delta_floor,
            )
            if np.allclose(new, deltas, rtol=1e-9, atol=0.0):
                converged = True
                break
            deltas = new
        assert out is not None and best is not None
        kept, kept_deltas, kept_memory = best
        _restore(planner, kept_memory)
        out.result, out.deltas = kept, kept_deltas
        out.best_iteration, out.converged = best_it, converged
        kept.extras["iterative_risk"] = {
            "delta_total": self.delta_total,
            "iterations": out.iterations,
            "best_iteration": best_it,
            "costs": list(out.costs),
            "totals": list(out.totals),
            "uniform_cost": out.costs[0],
        }
        return out


def _weights(weights: ArrayLike, m: int) -> FloatArray:
    w = as_array("weights", weights, (m,))
    if np.any(w < 0):
        j = int(np.argmin(w))
        raise InputError(f"weights[{j}] must be >= 0, got {w[j]}")
    return w


#: the keyword arguments of :meth:`MixturePrediction.as_constraints` the allocator may pass
_CONSTRAINT_OPTIONS = ("strategy", "drop_fraction", "envelope_delta_max")
#: the keyword arguments of :meth:`Planner.plan` the allocator passes through
_PLAN_KWARGS = ("reference", "previous_control")


def _better(cand: PlanResult, cand_ok: bool, best: PlanResult, best_ok: bool) -> bool:
    if cand_ok != best_ok:
        return cand_ok
    if cand_ok:
        return cand.cost < best.cost
    return cand.min_margin > best.min_margin


def _memory(planner: Planner) -> PlannerMemory:
    """The planner's between-call memory (previous plan, last control, QP warm start)."""
    return planner.memory()


def _restore(planner: Planner, memory: PlannerMemory) -> None:
    planner.restore(memory)


def _gaussians(rows: GaussianPrediction | MixtureConstraints) -> GaussianPrediction:
    """The Gaussian rows of a prediction the planner constrains."""
    return rows.gaussians if isinstance(rows, MixtureConstraints) else rows
