"""What one planning step returns: :class:`PlanStatus` and :class:`PlanResult`.

:func:`solved_result` assembles the result of a usable SQP outcome (margins
over every obstacle, also those pruned from the QP; slacks scattered back to
the obstacles' columns).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.status import SolveStatus
from sqpnav.sqp import ConstraintData, SQPOutcome, nonlinear_margins
from sqpnav.terms import Objective, TermContext

__all__ = ["Margins", "PlanResult", "PlanStatus", "solved_result", "split_margins"]


class Margins(np.ndarray):
    """Constraint margins [m]: the people's (N, M) array, and every constraint term's by name.

    As an array it is the chance constraints' margins (``margins["people"]``),
    as before; ``margins["keepout"]`` etc. give the other constraint terms'
    (N, m) margins. Arithmetic and reductions return plain arrays and scalars.

    Parameters
    ----------
    named : dict[str, ndarray]
        Margins (N, m) per constraint term; must contain ``primary``.
    primary : str
        The term the array itself shows (``"people"``).
    """

    _named: dict[str, np.ndarray]

    def __new__(cls, named: dict[str, np.ndarray], primary: str = "people") -> Margins:
        """The array of ``named[primary]``, holding every entry of ``named``."""
        obj = np.asarray(named[primary], dtype=np.float64).view(cls)
        obj._named = {k: np.asarray(v, dtype=np.float64) for k, v in named.items()}
        obj._named[primary] = np.asarray(obj).view(np.ndarray)
        return obj

    def __array_finalize__(self, obj: Any) -> None:
        self._named = getattr(obj, "_named", {})

    def __array_wrap__(self, arr: Any, context: Any = None, return_scalar: bool = False) -> Any:
        out = arr.view(np.ndarray)
        return out[()] if return_scalar or out.ndim == 0 else out

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, str):
            try:
                return self._named[key]
            except KeyError:
                raise KeyError(
                    f"no constraint term {key!r}; margins has {sorted(self._named)}"
                ) from None
        return super().__getitem__(key)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild_margins, (copy.deepcopy(self._named), self._primary()))

    def __deepcopy__(self, memo: dict[int, Any] | None = None) -> Margins:
        return Margins(copy.deepcopy(self._named, memo), self._primary())

    def _primary(self) -> str:
        for k, v in self._named.items():
            if v.shape == self.shape and np.shares_memory(v, self):
                return k
        return "people"

    @property
    def names(self) -> tuple[str, ...]:
        """The constraint terms' names."""
        return tuple(self._named)

    def named(self) -> dict[str, np.ndarray]:
        """Margins (N, m) per constraint term (copies)."""
        return {k: v.copy() for k, v in self._named.items()}

    def smallest(self) -> float:
        """Smallest margin of any constraint term [m] (``inf`` without any)."""
        mins = [float(v.min()) for v in self._named.values() if v.size]
        return min(mins) if mins else float("inf")


def _rebuild_margins(named: dict[str, np.ndarray], primary: str) -> Margins:
    return Margins(named, primary)


class PlanStatus(Enum):
    """Outcome of :meth:`~sqpnav.planner.Planner.plan`."""

    #: every chance constraint of the returned plan holds (all margins ≥ 0)
    SOLVED = "solved"
    #: the time budget ran out before the planner finished (SQP not converged, or
    #: initial nominals left untried); the plan is the best verified one found so
    #: far and every chance constraint holds (as for ``SOLVED``)
    DEADLINE = "deadline"
    #: the QPs solved, but no plan with all margins ≥ 0 was found (slack active)
    CONSTRAINTS_VIOLATED = "constraints_violated"
    #: the QP failed; the shifted previous plan still satisfies the constraints
    FALLBACK_SHIFTED = "fallback_shifted"
    #: the QP failed; braking within the acceleration limits
    FALLBACK_BRAKE = "fallback_brake"

    @property
    def is_fallback(self) -> bool:
        """True for the two fallback statuses."""
        return self in (PlanStatus.FALLBACK_SHIFTED, PlanStatus.FALLBACK_BRAKE)

    @property
    def is_safe(self) -> bool:
        """True when the plan meets every chance constraint (``SOLVED`` or ``DEADLINE``)."""
        return self in (PlanStatus.SOLVED, PlanStatus.DEADLINE)


@dataclass
class PlanResult:
    """The result of one planning step.

    ``N`` is the horizon and ``M`` the number of constrained obstacles (for a
    mixture prediction: the rows its strategy constrains). Every array is the
    result's own: changing it changes neither the planner nor its next plan.

    Attributes
    ----------
    control : (2,)
        The control to apply now in the model's terms (``[v, ω]`` [m/s, rad/s]
        for the unicycles, ``[vx, vy]`` holonomic, ``[a, α]`` [m/s², rad/s²]
        with acceleration inputs); always a finite float64 array, exactly
        within the model's limits.
    states : (N+1, nx)
        Planned states, the model's rollout of ``controls`` (``[x, y, θ]`` [m, m,
        rad] for the unicycles); ``states[0]`` is the current state.
    controls : (N, 2)
        Planned controls; ``controls[0] == control``; exactly within the limits
        and each within the rate limit of the one before (``u_{−1}``: the
        previous control), see :mod:`sqpnav.planner.commands`.
    status : PlanStatus
    iterations : int
        SQP iterations of the kept plan.
    solver : str
        Name of the QP backend.
    timings : dict[str, float]
        Milliseconds per phase (``prediction``, ``linearize``, ``assemble``,
        ``solve``, ``line_search``, ``verify`` (checking every QP solution),
        ``limits`` (checking the returned plan against the limits, and
        projecting it when needed), ``total``).
    margins : Margins, (N, M)
        ``nᵀ(p_k − μ_kj) − R_j − z_kj·s_kj`` [m] at the returned states, with
        ``n`` along ``p_k − μ_kj``: ≥ 0 means ``Pr(collision) ≤ δ_kj``. Also
        ``margins["people"]`` (the same) and ``margins[name]`` (N, m) for every
        other constraint term (e.g. ``"keepout"``).
    deltas : (N, M)
        The risk level used for every constraint, in (0, 0.5].
    slacks : (N, M)
        Slack values [m] of the last QP (zeros for fallbacks).
    cost : float
        Planner cost of the plan (without slack penalty, see
        :class:`~sqpnav.config.CostWeights`).
    converged : bool
        Whether SQP met its stopping test (always ``False`` for fallbacks).
    start : str
        Which initial nominal produced the plan (``"warm"``, ``"rollout"``,
        ``"stop"``, ``"left"``, ``"right"``, or the fallback status value).
    qp_status : SolveStatus
        Status of the last QP solve. A backend that raised shows as
        ``NUMERICAL_ERROR``; a solution that failed the verification (wrong
        type, dtype or size, non-finite, residuals beyond the tolerance, or a
        status that is not a :class:`SolveStatus`) as ``REJECTED``.
    qp : QuadraticProgram or None
        The last QP, for inspection (``qp.to_qpsolvers()`` gives a
        :class:`qpsolvers.Problem`).
    costs : dict[str, float]
        Cost of every term at the returned plan, by term name (``tracking``,
        ``terminal``, ``effort``, ``rate``, ``heading``, …; a constraint term's
        entry is its violation penalty), for this request's reference and goal.
        Computed on first access.
    extras : dict
        ``"mixture"``: what a mixture prediction's strategy constrained (see
        :meth:`~sqpnav.prediction.MixtureConstraints.mixture_report`);
        ``"iterative_risk"``: set by :class:`~sqpnav.iterative_risk.IterativeRiskAllocator`;
        ``"qp_error"``: why the first failed QP solve of this step failed
        (exception text, raw status, or the verification's reason, e.g.
        ``"solved with dynamics residual 0.31 > 0.0001·(1 + 2.5)"``), present
        whenever a solve failed, also when another start then gave the plan;
        ``"previous_control_clipped"`` (2,): the previous control planned from
        when the given one lay beyond what one rate-limited step brings back
        within the bounds (see
        :meth:`~sqpnav.planner.limits.ControlLimits.reachable`);
        ``"deadline_skipped"``: what the time budget cut (``"sqp_iterations"``,
        ``"start:<name>"``, ``"starts"``: the alternative starts, not built for
        lack of time), present whenever it cut something.
    time_used_ms : float
        Wall time of the plan on the planner's clock [ms] (``timings["total"]``).
    time_budget_ms : float or None
        The budget it had [ms] (``PlannerConfig.time_budget_s``; ``None``: none).
    deadline_hit : bool
        Whether the budget cut some work (SQP iterations or initial nominals);
        the status is then ``DEADLINE`` for a plan that meets every chance
        constraint, else ``CONSTRAINTS_VIOLATED`` or a fallback.
    """

    control: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    status: PlanStatus
    iterations: int
    solver: str
    timings: dict[str, float]
    margins: np.ndarray
    deltas: np.ndarray
    slacks: np.ndarray
    cost: float
    converged: bool
    start: str
    qp_status: SolveStatus
    qp: QuadraticProgram | None = None
    extras: dict = field(default_factory=dict)
    time_used_ms: float = 0.0
    time_budget_ms: float | None = None
    deadline_hit: bool = False
    #: ``(objective, context)`` the cost breakdown is computed from
    cost_source: tuple[Objective, TermContext] | None = field(default=None, repr=False)

    @property
    def min_margin(self) -> float:
        """Smallest constraint margin [m] of any constraint term (``inf`` without any)."""
        if isinstance(self.margins, Margins):
            return self.margins.smallest()
        return float(self.margins.min()) if self.margins.size else float("inf")

    @property
    def costs(self) -> dict[str, float]:
        """Cost of every term at the returned plan (see the class docstring)."""
        cached = self.__dict__.get("_costs")
        if cached is None:
            if self.cost_source is None:
                cached = {}
            else:
                objective, ctx = self.cost_source
                cached = objective.breakdown(self.states, self.controls, ctx)
            self.__dict__["_costs"] = cached
        return dict(cached)


def split_margins(
    margins: np.ndarray, objective: Objective, people: np.ndarray | None = None
) -> Margins:
    """:class:`Margins` from the side-by-side margins (N, Σm) of ``objective``'s constraints.

    ``people`` (N, M), when given, replaces the chance constraints' columns
    (e.g. recomputed over obstacles the QP did not constrain).
    """
    named: dict[str, np.ndarray] = {}
    fixed = sum(t.margin_columns or 0 for t in objective.constraints)
    start = 0
    for term in objective.constraints:
        width = (
            term.margin_columns if term.margin_columns is not None else margins.shape[-1] - fixed
        )
        named[term.name] = margins[..., start : start + width]
        start += width
    first = objective.constraints[0].name if objective.constraints else "people"
    if people is not None:
        named[first] = people
    if first not in named:
        named[first] = margins[..., :0]
    return Margins(named, first)


def solved_result(
    best: SQPOutcome,
    start: str,
    x0: np.ndarray,
    obstacles: ConstraintData,
    kept: np.ndarray | None,
    deltas: np.ndarray,
    margin_tolerance: float,
    solver: str,
    timings: dict[str, float],
    objective: Objective,
    context: TermContext,
) -> PlanResult:
    """The :class:`PlanResult` of a usable SQP outcome.

    Parameters
    ----------
    best : SQPOutcome
        The kept SQP run (``best.qp_ok``).
    start : str
        Name of the initial nominal it started from.
    x0 : (3,)
        Current state.
    obstacles : ConstraintData
        Every obstacle of the request (``M``), also those pruned from the QP.
    kept : (M,) bool or None
        The obstacles the QP constrained (``None``: all of them).
    deltas : (N, M)
        Risk levels used.
    margin_tolerance : float
        [m]; the plan is ``SOLVED`` when every margin is ≥ ``−margin_tolerance``.
    solver : str
        Backend name.
    timings : dict[str, float]
        [ms] per phase (kept as the result's own dictionary).
    objective : Objective
        The terms of the QP (for the named margins and the cost breakdown).
    context : TermContext
        This request's reference, goal and obstacles (all of them).
    """
    N = best.controls.shape[0]
    feasible = best.margins.min(initial=0.0) >= -margin_tolerance
    slacks = np.zeros((N, obstacles.num_obstacles))
    if best.slacks is not None:
        slacks[:, kept if kept is not None else slice(None)] = best.slacks
    people = None if kept is None else nonlinear_margins(best.states[1:, :2], obstacles, x0[:2])
    return PlanResult(
        control=best.controls[0].copy(),
        # copies: in real-time iteration the controls are a view of the QP
        # solution kept as the next warm start
        states=best.states.copy(),
        controls=best.controls.copy(),
        status=PlanStatus.SOLVED if feasible else PlanStatus.CONSTRAINTS_VIOLATED,
        iterations=best.iterations,
        solver=solver,
        timings=timings,
        margins=split_margins(best.margins, objective, people),
        deltas=deltas,
        slacks=slacks,
        cost=best.cost,
        converged=best.converged,
        start=start,
        qp_status=best.qp_status,
        qp=best.qp,
        cost_source=(objective, context),
    )
