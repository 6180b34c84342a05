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

import numpy as np

from sqpnav.config import CostWeights, SQPSettings
from sqpnav.models.unicycle import Unicycle
from sqpnav.qp.builder import QPBuilder, StepData
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.risk.chance import stage_directions, stage_halfspaces
from sqpnav.solvers.base import SolverBackend, WarmStart
from sqpnav.solvers.status import QPResult, SolveStatus

__all__ = [
    "ConstraintData",
    "SQPOutcome",
    "heading_reference",
    "merit",
    "nonlinear_margins",
    "plan_cost",
    "run_sqp",
]


@dataclass(frozen=True)
class ConstraintData:
    """The obstacles as the chance constraints see them, for stages ``k = 1..N``.

    Attributes
    ----------
    means : (M, N, 2) [m]
    covariances : (M, N, 2, 2) [m²] (robot uncertainty included)
    safety_radii : (M,) [m], robot + obstacle radius
    z : (N, M), ``Φ⁻¹(1 − δ_kj)``
    """

    means: np.ndarray
    covariances: np.ndarray
    safety_radii: np.ndarray
    z: np.ndarray

    @property
    def num_obstacles(self) -> int:
        """Number of obstacles ``M``."""
        return int(self.means.shape[0])

    def stage_major(self) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Means (N, M, 2) and the covariance entries ``Σ_00, Σ_01, Σ_11`` (N, M), contiguous.

        Computed on first use and kept (the margins run several times per step).
        """
        cached = self.__dict__.get("_stage_major")
        if cached is None:
            c = np.ascontiguousarray
            cov = np.swapaxes(self.covariances, 0, 1)
            cached = (
                c(np.swapaxes(self.means, 0, 1)),
                (c(cov[..., 0, 0]), c(cov[..., 0, 1]), c(cov[..., 1, 1])),
            )
            object.__setattr__(self, "_stage_major", cached)
        return cached

    def halfspaces(
        self, positions: np.ndarray, x0_pos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Normals (N, M, 2) and offsets (N, M) of the chance rows linearized at positions (N, 2).

        The same half-spaces as :func:`~sqpnav.risk.chance.linearize_chance_constraints`
        with ``fallback_positions = x0_pos`` at every stage, from the cached
        stage-major arrays.
        """
        mu, cov = self.stage_major()
        hs = stage_halfspaces(positions, mu, cov, self.safety_radii, self.z, x0_pos)
        return hs.normals, hs.offsets

    def subset(self, keep: np.ndarray) -> ConstraintData:
        """The obstacles selected by the boolean mask ``keep`` (M,)."""
        return ConstraintData(
            self.means[keep], self.covariances[keep], self.safety_radii[keep], self.z[:, keep]
        )

    def unreachable(self, x0_pos: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """Obstacles (M,) whose constraints hold at every position the robot can reach.

        ``reach`` (N,) [m] bounds ``‖p_k − p_0‖``. For any feasible ``p_k`` and any
        linearization point ``p̄_k`` (also reachable), the QP row satisfies
        ``n̄ᵀ(p_k − μ) ≥ ‖p_0 − μ‖ − 3·reach_k`` and ``s ≤ sqrt(λ_max(Σ))``, so when
        ``‖p_0 − μ_kj‖ − 3·reach_k ≥ R_j + z_kj·sqrt(λ_max(Σ_kj))`` at every stage,
        the obstacle's rows are inactive at every feasible point and its
        nonlinear margins are ≥ 0: dropping it changes no QP solution.
        """
        d0 = np.linalg.norm(self.means - x0_pos, axis=-1)  # (M, N)
        a, b, c = (
            self.covariances[..., 0, 0],
            self.covariances[..., 0, 1],
            self.covariances[..., 1, 1],
        )
        lam = 0.5 * (a + c) + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
        slack = d0 - 3.0 * reach[None, :] - self.safety_radii[:, None]
        slack = slack - self.z.T * np.sqrt(np.maximum(lam, 0.0))
        return np.asarray(np.all(slack > 0.0, axis=1))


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


def nonlinear_margins(
    positions: np.ndarray, cons: ConstraintData, x0_pos: np.ndarray
) -> np.ndarray:
    """Margins ``c_kj`` (..., N, M) of positions (..., N, 2) [m].

    ``c = nᵀ(p − μ) − R − z·sqrt(nᵀΣn)`` with ``n`` along ``p − μ`` (so the
    first term is ``‖p − μ‖``), the degenerate-direction rule of
    :func:`~sqpnav.risk.chance.linearize_chance_constraints` where ``p = μ``.
    Elementwise arithmetic on the 2×2 entries (this runs in the line search).
    """
    lead = positions.shape[:-2]
    n = positions.shape[-2]
    M = cons.num_obstacles
    if M == 0:
        return np.zeros((*lead, n, 0))
    mu, cov = cons.stage_major()  # (N, M, 2), three (N, M)
    _, _, spread, proj, _ = stage_directions(positions, mu, cov, x0_pos)
    return np.asarray(proj - cons.safety_radii - cons.z * spread)


def heading_reference(x0: np.ndarray, goal: np.ndarray) -> float:
    """Direction [rad] from ``x0``'s position to ``goal``, unwrapped next to ``x0[2]``."""
    d = goal - x0[:2]
    if float(np.hypot(d[0], d[1])) < 1e-9:
        return float(x0[2])
    err = float(np.arctan2(d[1], d[0]) - x0[2])
    return float(x0[2] + (err + np.pi) % (2.0 * np.pi) - np.pi)


def plan_cost(
    states: np.ndarray,
    controls: np.ndarray,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    weights: CostWeights,
) -> np.ndarray:
    """Planner cost without slack for (..., N+1, 3) states and (..., N, 2) controls.

    The heading reference is taken from the first state (see :func:`heading_reference`).
    """
    p = states[..., 1:, :2]
    flat0 = states.reshape(-1, *states.shape[-2:])[0, 0]
    th_ref = heading_reference(flat0, goal)
    wc, wr = weights.control, weights.rate
    e = p - reference
    eN = p[..., -1, :] - goal
    dv = np.diff(controls[..., 0], axis=-1)
    dw = np.diff(controls[..., 1], axis=-1)
    v0 = controls[..., 0, 0] - previous_control[0]
    w0 = controls[..., 0, 1] - previous_control[1]
    eh = states[..., 1:, 2] - th_ref
    J = (
        weights.position * (e * e).sum(axis=(-1, -2))
        + weights.terminal * (eN * eN).sum(axis=-1)
        + wc[0] * (controls[..., 0] ** 2).sum(axis=-1)
        + wc[1] * (controls[..., 1] ** 2).sum(axis=-1)
        + wr[0] * ((dv * dv).sum(axis=-1) + v0 * v0)
        + wr[1] * ((dw * dw).sum(axis=-1) + w0 * w0)
        + weights.heading * (eh * eh).sum(axis=-1)
    )
    return np.asarray(J)


def merit(
    x0: np.ndarray,
    controls: np.ndarray,
    cons: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: Unicycle,
    dt: float,
    weights: CostWeights,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Merit ``φ``, cost ``J``, margins (..., N, M) and states of controls (..., N, 2)."""
    states = model.rollout(x0, controls, dt)
    J = plan_cost(states, controls, reference, goal, previous_control, weights)
    marg = nonlinear_margins(states[..., 1:, :2], cons, x0[:2])
    v = np.maximum(0.0, -marg)
    phi = J + np.sum(weights.slack_linear * v + weights.slack_quadratic * v**2, axis=(-1, -2))
    return phi, J, marg, states


def run_sqp(
    x0: np.ndarray,
    nominal_controls: np.ndarray,
    cons: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: Unicycle,
    dt: float,
    builder: QPBuilder,
    backend: SolverBackend,
    settings: SQPSettings,
    max_iterations: int,
    warm: WarmStart | None = None,
) -> SQPOutcome:
    """Run SQP from ``nominal_controls`` (N, 2) and return the last accepted iterate."""
    w = builder.weights
    alphas = np.asarray(settings.backtracking)
    t_lin = t_asm = t_sol = t_ls = 0.0

    th_ref = heading_reference(x0, goal)
    U = nominal_controls.copy()
    use_ls = settings.line_search is not False
    margins: np.ndarray | None = None
    if use_ls:
        phi_arr, J_arr, margins, X = merit(
            x0, U, cons, reference, goal, previous_control, model, dt, w
        )
        phi, J = float(phi_arr), float(J_arr)
    else:  # full steps (real-time iteration): the merit is only needed at the end
        X = model.rollout(x0, U, dt)
        phi = J = float("nan")
    converged = False
    qp = None
    res: QPResult | None = None
    slacks = None
    qp_ok = False
    status = SolveStatus.UNKNOWN
    it = 0
    for it in range(1, max_iterations + 1):
        t0 = time.perf_counter()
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
                x0, U, cons, reference, goal, previous_control, model, dt, w
            )
            phi, J = float(phi_arr), float(J_arr)
            t_ls += time.perf_counter() - t3
            if step_max < settings.step_tolerance:
                converged = True
                break
            continue
        pred = phi - (qp.objective(res.z))
        decrease = settings.armijo * max(pred, 0.0)
        # backtracking: the first step length alone (usually accepted), then the
        # others in one batch; the first accepted one in the given order wins
        U1 = U + alphas[0] * dU
        phi1, J1, m1, X1 = merit(x0, U1, cons, reference, goal, previous_control, model, dt, w)
        if float(phi1) <= phi - decrease * alphas[0]:
            U, X, phi, J, margins = U1, X1, float(phi1), float(J1), m1
            step_max *= alphas[0]
        elif alphas.size > 1:
            rest = alphas[1:]
            cand = U[None] + rest[:, None, None] * dU[None]
            phic, Jc, mc, Xc = merit(
                x0, cand, cons, reference, goal, previous_control, model, dt, w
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
        if pred <= settings.tolerance * (1.0 + abs(phi)) or step_max < settings.step_tolerance:
            converged = True
            break
    if margins is None:  # no QP step was taken without line search
        phi_arr, J_arr, margins, X = merit(
            x0, U, cons, reference, goal, previous_control, model, dt, w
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
    )
