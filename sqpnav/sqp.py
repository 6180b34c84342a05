"""SQP iterations with a merit-function line search.

One iteration: roll out the nominal controls (so the nominal states satisfy
the nonlinear dynamics), linearize dynamics and chance constraints there,
assemble and solve the QP, then choose a step length ``α`` on the controls by
backtracking on the exact-penalty merit function::

    φ(U) = J(X(U), U) + Σ_kj (λ·v_kj + μ·v_kj²),   v_kj = max(0, −c_kj(X(U)))

where ``X(U)`` is the nonlinear rollout, ``J`` the planner cost without
slack and ``c_kj`` the nonlinear chance-constraint margin (``‖p − μ‖ − R − z·s``
with ``s`` along ``(p − μ)/‖p − μ‖``). ``λ, μ`` are the slack weights, so the
QP objective is the model of ``φ`` and its value gives the predicted decrease.
A step is accepted when ``φ(α) ≤ φ(0) − η·α·pred`` (Armijo). The iteration
stops when ``pred ≤ tol·(1 + |φ|)``, when the accepted control step is
below ``step_tolerance`` (max-norm), or after ``max_iterations``.

Real-time iteration (``max_iterations=1``) solves one QP and backtracks on
its step like any other iteration (``SQPSettings.line_search=False`` takes
the full step instead, as plain RTI schemes do); the next control step
continues from the shifted plan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sqpnav import kernels
from sqpnav.compiled_merit import fused_merit
from sqpnav.config import CostWeights, SQPSettings
from sqpnav.models.base import DynamicsModel
from sqpnav.qp.builder import QPBuilder, StepData
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.risk.constraints import ConstraintData, nonlinear_margins
from sqpnav.solvers.base import SolverBackend, WarmStart
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.terms import Objective, TermContext, default_objective

__all__ = [
    "ConstraintData",
    "IterationBudget",
    "SQPOutcome",
    "heading_reference",
    "merit",
    "nonlinear_margins",
    "plan_cost",
    "reference_merit",
    "run_sqp",
]


@dataclass
class SQPOutcome:
    """What one SQP run produced.

    ``controls`` (N, 2) and ``states`` (N+1, 3) are the last accepted iterate
    (a nonlinear rollout); ``margins`` (N, M) its nonlinear chance margins;
    ``qp_result`` the last QP solve (``None`` if none succeeded).
    """

    controls: np.ndarray
    states: np.ndarray
    margins: np.ndarray
    cost: float
    merit: float
    iterations: int
    converged: bool
    qp_ok: bool
    qp_status: SolveStatus
    qp: QuadraticProgram | None = None
    qp_result: QPResult | None = None
    slacks: np.ndarray | None = None
    timings: dict[str, float] = field(default_factory=dict)
    deadline_hit: bool = False


class IterationBudget(Protocol):
    """What :func:`run_sqp` asks of a time budget (see :class:`~sqpnav.planner.deadline.Deadline`).

    Before every iteration after the first, :meth:`allows_iteration` says
    whether one more fits; every iteration's duration on :meth:`now` [s] is
    reported to :meth:`record_iteration`.
    """

    def now(self) -> float:
        """Clock reading [s]."""
        ...

    def allows_iteration(self) -> bool:
        """Whether one more SQP iteration fits in the budget."""
        ...

    def record_iteration(self, seconds: float) -> None:
        """One iteration took ``seconds`` [s]."""
        ...


#: [m] the heading term aims at the first reference stage at least this far from the robot
HEADING_LOOKAHEAD = 1.0

#: [m] a heading target nearer than this holds the current heading: the direction to a
#: point within a robot's localization error (a few cm) is noise, and chasing it spins a
#: robot at rest on its goal (the direction to a goal 2e-5 m away turns with every
#: micrometre the robot moves: 1.4 rad/s of spin at rest before this rule)
HEADING_HOLD_DISTANCE = 0.05


def heading_reference(
    x0: np.ndarray,
    goal: np.ndarray,
    heading_index: int | None = 2,
    reference: np.ndarray | None = None,
) -> float:
    """Direction [rad] from ``x0``'s position to the heading target, unwrapped next to its heading.

    The target is ``goal`` (2,) [m], or with a ``reference`` (N, 2) [m] its first
    stage at least :data:`HEADING_LOOKAHEAD` from the robot (the goal when none
    is): along a route through a door the robot faces the door, not the carrot
    behind the wall, which matters most at rest, where turning changes nothing
    but the heading cost. The planner's own reference, without a user's, is the
    goal at every stage, so that case aims at the goal. The heading is
    ``x0[heading_index]`` [rad]; ``heading_index=None`` (a model without a
    heading) gives 0.0 (no heading term uses it). A target within
    :data:`HEADING_HOLD_DISTANCE` of the robot gives the current heading: at
    its goal the robot keeps the heading it arrived with.
    """
    if heading_index is None:
        return 0.0
    th = float(x0[heading_index])
    target = goal
    if reference is not None and len(reference):
        # a reference of one repeated row (the planner's own: the goal at every stage,
        # a broadcast view) is tested on that row alone: the same target
        rows = reference[:1] if reference.strides[0] == 0 else reference
        far = np.hypot(rows[:, 0] - x0[0], rows[:, 1] - x0[1]) >= HEADING_LOOKAHEAD
        if far.any():
            target = rows[int(np.argmax(far))]
    d = target - x0[:2]
    if float(np.hypot(d[0], d[1])) < HEADING_HOLD_DISTANCE:
        return th
    err = float(np.arctan2(d[1], d[0]) - th)
    return float(th + (err + np.pi) % (2.0 * np.pi) - np.pi)


def plan_cost(
    states: np.ndarray,
    controls: np.ndarray,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    weights: CostWeights,
    heading_index: int | None = 2,
) -> np.ndarray:
    """Planner cost without slack for (..., N+1, nx) states and (..., N, 2) controls.

    The sum of the cost terms of :func:`~sqpnav.terms.cost_terms` (the very
    terms the QP is assembled from). The heading reference is taken from the
    first state (see :func:`heading_reference`); the heading term acts on
    ``states[..., heading_index]`` and is left out for ``heading_index=None``
    (a model without a heading).
    """
    flat0 = states.reshape(-1, *states.shape[-2:])[0, 0]
    th_ref = heading_reference(flat0, goal, heading_index, reference)
    ctx = TermContext(flat0, reference, goal, previous_control, th_ref)
    return default_objective(weights, heading_index).cost(states, controls, ctx)


def merit(
    x0: np.ndarray,
    controls: np.ndarray,
    cons: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: DynamicsModel,
    dt: float,
    weights: CostWeights,
    objective: Objective | None = None,
    *,
    heading: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Merit ``φ``, cost ``J``, margins (..., N, m), states (..., N+1, nx) of controls (..., N, 2).

    ``objective`` (default: the terms of ``weights``) gives the terms summed:
    ``φ = J + Σ penalty(margins)``; the margins are every constraint term's,
    side by side (the chance constraints' ``(…, N, M)`` first). ``heading`` [rad]
    is the heading term's target when the caller has it already (else
    :func:`heading_reference` of ``x0``, ``goal`` and ``reference``).

    With the default terms and :class:`~sqpnav.models.Unicycle` the numbers come
    from one compiled pass (:mod:`sqpnav.compiled_merit`, when numba is installed),
    equal to this numpy evaluation up to rounding.
    """
    h = model.heading_index
    obj = default_objective(weights, h) if objective is None else objective
    th_ref = heading_reference(x0, goal, h, reference) if heading is None else heading
    fused = fused_merit(obj, model)
    if fused is not None and type(cons) is ConstraintData:
        return fused(x0, controls, cons, reference, goal, previous_control, dt, th_ref)
    return reference_merit(
        x0, controls, cons, reference, goal, previous_control, model, dt, obj, th_ref
    )


def reference_merit(
    x0: np.ndarray,
    controls: np.ndarray,
    cons: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: DynamicsModel,
    dt: float,
    objective: Objective,
    heading: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`merit` in numpy, term by term (the reference of the compiled kernel)."""
    states = model.rollout(x0, controls, dt)
    obj = objective
    ctx = TermContext(x0, reference, goal, previous_control, heading, cons)
    phi, J, marg = obj.evaluate(states, controls, ctx)
    return phi, J, marg, states


def run_sqp(
    x0: np.ndarray,
    nominal_controls: np.ndarray,
    cons: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: DynamicsModel,
    dt: float,
    builder: QPBuilder,
    backend: SolverBackend,
    settings: SQPSettings,
    max_iterations: int,
    warm: WarmStart | None = None,
    budget: IterationBudget | None = None,
    *,
    heading: float | None = None,
) -> SQPOutcome:
    """Run SQP from ``nominal_controls`` (N, 2) and return the last accepted iterate.

    With a ``budget``, an iteration after the first runs only when the budget
    allows it (else the run stops with ``deadline_hit``); the last accepted
    iterate is a nonlinear rollout with its exact margins, so what is returned
    is always a verified plan, converged or not. ``heading`` [rad] is the heading
    term's target when the caller has it already (else :func:`heading_reference`
    of ``x0``, ``goal`` and ``reference``).
    """
    w = builder.weights
    obj = builder.objective
    alphas = np.asarray(settings.backtracking)
    t_lin = t_asm = t_sol = t_ls = 0.0

    th_ref = (
        heading_reference(x0, goal, model.heading_index, reference) if heading is None else heading
    )
    U = nominal_controls.copy()
    use_ls = settings.line_search is not False
    # the default terms and the unicycle: the QP of an iteration from one compiled pass
    # (sqpnav.qp.default_fill; the term-by-term build below is its reference)
    fill = builder.default_fill if kernels.ENABLED and type(cons) is ConstraintData else None
    margins: np.ndarray | None = None
    # the merit at the initial nominal is needed only once a QP step is to be judged:
    # it is evaluated then, in one batch with the first trial step (one call instead
    # of two; the linearization needs only the rollout)
    X = model.rollout(x0, U, dt)
    phi = J = float("nan")
    phi_known = False
    converged = False
    qp = None
    res: QPResult | None = None
    slacks = None
    qp_ok = False
    status = SolveStatus.UNKNOWN
    it = 0
    deadline_hit = False
    t_it = 0.0
    for it in range(1, max_iterations + 1):
        if budget is not None:
            if it > 1 and not budget.allows_iteration():
                it -= 1
                deadline_hit = True
                break
            t_it = budget.now()
        t0 = time.perf_counter()
        if fill is not None:  # linearization and value fill in one compiled call
            qp = fill.build(
                x0, X, U, cons, settings.constraint_backoff, reference, goal, previous_control,
                th_ref,
            )  # fmt: skip
            t1 = t2 = time.perf_counter()
        else:
            normals, offsets = cons.halfspaces(X[1:, :2], x0[:2])
            t1 = time.perf_counter()
            qp = builder.build(
                StepData(
                    x0,
                    X,
                    U,
                    normals,
                    offsets + settings.constraint_backoff,
                    reference,
                    goal,
                    previous_control,
                    th_ref,
                    cons,
                )
            )
            t2 = time.perf_counter()
        res = backend.solve(qp, warm)
        t3 = time.perf_counter()
        t_lin += t1 - t0
        t_asm += t2 - t1
        t_sol += t3 - t2
        status = res.status
        if not res.usable:
            if budget is not None:
                budget.record_iteration(budget.now() - t_it)
            it -= 1
            break
        qp_ok = True
        assert res.z is not None
        _, U_qp, S_qp = builder.layout.split(res.z)
        slacks = S_qp[:, : cons.num_obstacles]
        warm = WarmStart(res.z, res.y_eq, res.y_ineq, res.y_box)
        dU = U_qp - U
        step_max = float(np.abs(dU).max(initial=0.0))
        if not use_ls:
            U = U_qp
            phi_arr, J_arr, margins, X = merit(
                x0, U, cons, reference, goal, previous_control, model, dt, w, obj, heading=th_ref
            )
            phi, J = float(phi_arr), float(J_arr)
            t_ls += time.perf_counter() - t3
            if budget is not None:
                budget.record_iteration(budget.now() - t_it)
            if step_max < settings.step_tolerance:
                converged = True
                break
            continue
        # the verification's objective at res.z (GuardedBackend), else evaluated here
        qp_value = res.objective if res.objective is not None else qp.objective(res.z)
        # backtracking: the first step length alone (usually accepted), then the
        # others in one batch; the first accepted one in the given order wins
        U1 = U + alphas[0] * dU
        if phi_known:
            phi1, J1, m1, X1 = merit(
                x0, U1, cons, reference, goal, previous_control, model, dt, w, obj, heading=th_ref
            )
        else:  # φ(U) and φ(U1) in one batch
            pair = np.empty((2, *U.shape))
            pair[0] = U
            pair[1] = U1
            phi01, J01, m01, X01 = merit(
                x0,
                pair,
                cons,
                reference,
                goal,
                previous_control,
                model,
                dt,
                w,
                obj,
                heading=th_ref,
            )
            phi, J, margins, X = float(phi01[0]), float(J01[0]), m01[0], X01[0]
            phi1, J1, m1, X1 = phi01[1], J01[1], m01[1], X01[1]
            phi_known = True
        pred = phi - qp_value
        decrease = settings.armijo * max(pred, 0.0)
        if float(phi1) <= phi - decrease * alphas[0]:
            U, X, phi, J, margins = U1, X1, float(phi1), float(J1), m1
            step_max *= alphas[0]
        elif alphas.size > 1:
            rest = alphas[1:]
            cand = U[None] + rest[:, None, None] * dU[None]
            phic, Jc, mc, Xc = merit(
                x0, cand, cons, reference, goal, previous_control, model, dt, w, obj, heading=th_ref
            )
            ok = phic <= phi - decrease * rest
            if np.any(ok):
                i = int(np.argmax(ok))
                U, X = cand[i], Xc[i]
                phi, J, margins = float(phic[i]), float(Jc[i]), mc[i]
                step_max *= rest[i]
            else:
                step_max = 0.0
        else:
            step_max = 0.0
        t_ls += time.perf_counter() - t3
        if budget is not None:
            budget.record_iteration(budget.now() - t_it)
        if pred <= settings.tolerance * (1.0 + abs(phi)) or step_max < settings.step_tolerance:
            converged = True
            break
    if margins is None:  # no QP step was taken without line search
        phi_arr, J_arr, margins, X = merit(
            x0, U, cons, reference, goal, previous_control, model, dt, w, obj, heading=th_ref
        )
        phi, J = float(phi_arr), float(J_arr)
    return SQPOutcome(
        controls=U,
        states=X,
        margins=margins,
        cost=J,
        merit=phi,
        iterations=it,
        converged=converged,
        qp_ok=qp_ok,
        qp_status=status,
        qp=qp,
        qp_result=res,
        slacks=slacks,
        timings={
            "linearize": t_lin * 1e3,
            "assemble": t_asm * 1e3,
            "solve": t_sol * 1e3,
            "line_search": t_ls * 1e3,
        },
        deadline_hit=deadline_hit,
    )
