"""Receding-horizon chance-constrained planner.

:class:`Planner` turns a robot state, a goal and an obstacle prediction into
the next control. Each call runs SQP (:mod:`sqpnav.sqp`) from the previous
plan shifted by one step (or from a rollout toward the goal when there is
none). When the best iterate still violates a chance constraint, it tries
topologically different initial nominals — stop, pass left, pass right of
the most conflicting obstacle — and keeps the best plan whose margins are all
non-negative. A failed QP solve never raises: the result carries a fallback
status and a safe control (the shifted previous plan when it still satisfies
the constraints, else braking within the acceleration limits).
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import as_array, check_psd_2x2
from sqpnav.config import PlannerConfig
from sqpnav.errors import ConfigError, InputError
from sqpnav.models.unicycle import Unicycle
from sqpnav.prediction.gaussian import GaussianPrediction
from sqpnav.prediction.mixture import MixturePrediction
from sqpnav.qp.builder import QPBuilder
from sqpnav.qp.layout import QPLayout
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.qp.warmstart import shift_warm_start
from sqpnav.risk.allocation import allocate_risk
from sqpnav.risk.chance import z_value
from sqpnav.solvers.base import WarmStart
from sqpnav.solvers.registry import make_backend
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.sqp import ConstraintData, SQPOutcome, merit, nonlinear_margins, plan_cost, run_sqp

__all__ = ["PlanResult", "PlanStatus", "Planner", "PlannerMemory"]

#: largest accepted ``|θ|`` [rad] of the robot state. The model does not wrap
#: headings; beyond about 1e15 rad one float step exceeds a control step's turn
#: (and the cost overflows near 1e154), so such a heading is rejected, not planned with.
MAX_HEADING = 1e9


class PlanStatus(Enum):
    """Outcome of :meth:`Planner.plan`."""

    #: every chance constraint of the returned plan holds (all margins ≥ 0)
    SOLVED = "solved"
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


@dataclass
class PlanResult:
    """The result of one planning step.

    ``N`` is the horizon and ``M`` the number of constrained obstacles (for a
    mixture prediction: the rows its strategy constrains). Every array is the
    result's own: changing it changes neither the planner nor its next plan.

    Attributes
    ----------
    control : (2,)
        The control to apply now, ``[v, ω]`` [m/s, rad/s]; always finite.
    states : (N+1, 3)
        Planned states ``[x, y, θ]`` [m, m, rad] (``states[0]`` is the current state).
    controls : (N, 2)
        Planned controls ``[v, ω]`` [m/s, rad/s]; ``controls[0] == control``.
    status : PlanStatus
    iterations : int
        SQP iterations of the kept plan.
    solver : str
        Name of the QP backend.
    timings : dict[str, float]
        Milliseconds per phase (``prediction``, ``linearize``, ``assemble``,
        ``solve``, ``line_search``, ``total``).
    margins : (N, M)
        ``nᵀ(p_k − μ_kj) − R_j − z_kj·s_kj`` [m] at the returned states, with
        ``n`` along ``p_k − μ_kj``: ≥ 0 means ``Pr(collision) ≤ δ_kj``.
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
        Status of the last QP solve. A backend that raised, or returned a
        non-finite or wrongly sized solution, shows as ``NUMERICAL_ERROR``.
    qp : QuadraticProgram or None
        The last QP, for inspection (``qp.to_qpsolvers()`` gives a
        :class:`qpsolvers.Problem`).
    extras : dict
        ``"mixture"``: what a mixture prediction's strategy constrained (see
        :meth:`~sqpnav.prediction.MixtureConstraints.mixture_report`);
        ``"iterative_risk"``: set by :class:`~sqpnav.risk.IterativeRiskAllocator`;
        ``"qp_error"``: the backend's message (exception text or raw status)
        when a fallback was taken.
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

    @property
    def min_margin(self) -> float:
        """Smallest chance-constraint margin [m] (``inf`` without obstacles)."""
        return float(self.margins.min()) if self.margins.size else float("inf")


@dataclass(frozen=True)
class PlannerMemory:
    """A snapshot of :class:`Planner`'s between-call memory (see :meth:`Planner.memory`).

    Attributes
    ----------
    previous_controls : (N, 2) or None
        The last returned plan's controls [m/s, rad/s] (``None``: no plan yet);
        the next call starts from it shifted by one step.
    previous_control : (2,)
        The control assumed applied during the last step [m/s, rad/s].
    warm_start : WarmStart or None
        The QP solution kept for warm-starting the solver.
    multistart_backoff : (int, int)
        Current backoff length and steps still to skip before the next
        multistart (see :class:`~sqpnav.config.SQPSettings`); ``(0, 0)``: none.

    The arrays of a snapshot taken by :meth:`Planner.memory` are read-only
    copies, so that a snapshot cannot change after it is taken.
    """

    previous_controls: np.ndarray | None
    previous_control: np.ndarray
    warm_start: WarmStart | None
    multistart_backoff: tuple[int, int] = (0, 0)


class Planner:
    """Chance-constrained SQP planner for a unicycle robot.

    Parameters
    ----------
    config : PlannerConfig, optional
        Frozen configuration; see its docstring for every field (default
        ``PlannerConfig()``).

    Raises
    ------
    InputError
        ``config`` is not a :class:`~sqpnav.config.PlannerConfig`.
    SolverNotFound
        The configured solver is unknown or not installed.

    Attributes
    ----------
    config : PlannerConfig
    model : Unicycle
    backend : SolverBackend
        The QP backend; it may be replaced by any object with ``name``,
        ``persistent``, ``solve(qp, warm)`` and ``reset()``.

    Notes
    -----
    The planner keeps the previous plan and the last returned control
    between calls: it assumes the returned control is applied for ``dt``
    before the next call. Pass ``previous_control`` to :meth:`plan` when that
    is not so, and call :meth:`reset` at the start of a new episode.
    """

    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.config = config if config is not None else PlannerConfig()
        if not isinstance(self.config, PlannerConfig):
            raise InputError(f"config must be a PlannerConfig, got {type(config).__name__}")
        cfg = self.config
        self.model = Unicycle()
        self.backend = make_backend(cfg.solver, cfg.solver_mode, cfg.tolerance)
        self._u_lo = np.array([cfg.v_bounds[0], cfg.w_bounds[0]])
        self._u_hi = np.array([cfg.v_bounds[1], cfg.w_bounds[1]])
        self._rate = np.array(
            [
                cfg.a_max * cfg.dt if cfg.a_max is not None else np.inf,
                cfg.alpha_max * cfg.dt if cfg.alpha_max is not None else np.inf,
            ]
        )
        self._capacity = 0
        self._builder: QPBuilder | None = None
        #: configured risk levels and their z values per obstacle count (read-only)
        self._risk_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._ensure_capacity(cfg.max_obstacles or 0)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the previous plan and control (start of a new episode)."""
        self._prev_controls: np.ndarray | None = None
        self._prev_u = np.clip(np.zeros(2), self._u_lo, self._u_hi)
        self._warm: WarmStart | None = None
        # multistart backoff (SQPSettings.multistart_backoff): current length, steps left
        self._ms_wait = 0
        self._ms_skip = 0
        self.backend.reset()

    def memory(self) -> PlannerMemory:
        """What the planner carries between calls (plan, control, warm start, multistart backoff).

        With :meth:`restore`, lets a caller plan several alternatives from the
        same starting point (e.g. iterative risk allocation).
        """
        return PlannerMemory(
            _frozen_copy(self._prev_controls),
            _frozen_copy(self._prev_u),
            None
            if self._warm is None
            else WarmStart(
                _frozen_copy(self._warm.z),
                _frozen_copy(self._warm.y_eq),
                _frozen_copy(self._warm.y_ineq),
                _frozen_copy(self._warm.y_box),
            ),
            (self._ms_wait, self._ms_skip),
        )

    def restore(self, memory: PlannerMemory) -> None:
        """Return to a state saved by :meth:`memory` (or built by hand).

        The arrays are copied and checked: ``previous_controls`` (N, 2) or
        ``None`` and ``previous_control`` (2,), finite.
        """
        if not isinstance(memory, PlannerMemory):
            raise InputError(f"memory must be a PlannerMemory, got {type(memory).__name__}")
        N = self.config.horizon
        prev = memory.previous_controls
        self._prev_controls = (
            None if prev is None else as_array("memory.previous_controls", prev, (N, 2))
        )
        self._prev_u = as_array("memory.previous_control", memory.previous_control, (2,))
        if memory.warm_start is not None and not isinstance(memory.warm_start, WarmStart):
            raise InputError(
                "memory.warm_start must be a WarmStart or None, "
                f"got {type(memory.warm_start).__name__}"
            )
        self._warm = memory.warm_start
        backoff = memory.multistart_backoff
        if (
            not isinstance(backoff, tuple)
            or len(backoff) != 2
            or not all(
                isinstance(v, int | np.integer) and not isinstance(v, bool) and v >= 0
                for v in backoff
            )
        ):
            raise InputError(
                f"memory.multistart_backoff must be two integers >= 0, got {backoff!r}"
            )
        self._ms_wait, self._ms_skip = int(backoff[0]), int(backoff[1])

    @property
    def capacity(self) -> int:
        """Current obstacle capacity of the QP pattern."""
        return self._capacity

    def _ensure_capacity(self, m: int) -> None:
        """Grow the obstacle capacity to ≥ ``m`` by doubling (rebuilds the pattern)."""
        if self._builder is not None and m <= self._capacity:
            return
        new = max(m, 2 * self._capacity, 1) if self._builder is not None else max(m, 1)
        cfg = self.config
        layout = QPLayout(cfg.horizon, new, rate_rows=bool(np.any(np.isfinite(self._rate))))
        self._builder = QPBuilder(
            layout, self.model, cfg.dt, cfg.weights, self._u_lo, self._u_hi, self._rate
        )
        self._capacity = new
        self._warm = None
        self.backend.reset()

    # ------------------------------------------------------------------- plan
    def plan(
        self,
        state: ArrayLike,
        goal: ArrayLike,
        prediction: GaussianPrediction | MixturePrediction | None = None,
        reference: ArrayLike | None = None,
        previous_control: ArrayLike | None = None,
        robot_covariance: ArrayLike | None = None,
        deltas: ArrayLike | None = None,
    ) -> PlanResult:
        """Plan from ``state`` toward ``goal`` among the predicted obstacles.

        Parameters
        ----------
        state : (3,)
            Robot state ``[x, y, θ]`` [m, m, rad]; ``|θ| ≤`` :data:`MAX_HEADING`
            (unwrapped headings are fine, the model does not wrap them).
        goal : (2,)
            Goal position [m] (terminal cost; also the reference when none is given).
        prediction : GaussianPrediction or MixturePrediction, optional
            Obstacles over at least ``N`` steps of ``dt`` (``None``: no obstacles).
            A mixture is constrained by ``config.mixture_strategy``; the result's
            ``extras["mixture"]`` then says which modes got which δ.
        reference : (N, 2) or (N+1, 2), optional
            Position reference for stages 1..N (a leading stage-0 row is dropped).
        previous_control : (2,), optional
            The control applied during the last step (default: the last returned one).
        robot_covariance : (2, 2) or (N+1, 2, 2), optional
            Robot position uncertainty [m²], added to every obstacle covariance.
        deltas : (N, M), optional
            Per-constraint risk levels in (0, 0.5], overriding the configured
            allocation (used by iterative risk allocation).

        Returns
        -------
        PlanResult
            The plan, its status and diagnostics; ``control`` is always finite.
            A QP that fails, or a backend that raises or returns no usable
            solution, gives a fallback status (never an exception).

        Raises
        ------
        InputError
            Malformed input (wrong shape, non-finite values, non-PSD covariance,
            risk levels outside (0, 0.5], a prediction shorter than the horizon),
            checked before any QP is built; the planner's memory is unchanged.

        Notes
        -----
        The inputs are copied, never modified; read-only arrays are accepted.
        """
        t_start = time.perf_counter()
        cfg = self.config
        N = cfg.horizon
        x0 = as_array("state", state, (3,))
        if abs(x0[2]) > MAX_HEADING:
            raise InputError(
                f"state[2] (heading) must be within ±{MAX_HEADING:g} rad, got {x0[2]:g}; "
                "wrap it, e.g. with sqpnav.models.unicycle.wrap_angle"
            )
        g = as_array("goal", goal, (2,))
        if reference is None:
            ref = np.broadcast_to(g, (N, 2))
        else:
            ref = as_array("reference", reference)
            if ref.shape == (N + 1, 2):
                ref = ref[1:]
            elif ref.shape != (N, 2):
                raise InputError(
                    f"reference must have shape ({N}, 2) or ({N + 1}, 2), got {ref.shape}"
                )
        if previous_control is not None:
            u_prev = as_array("previous_control", previous_control, (2,))
            warm_ok = False
        else:
            u_prev = self._prev_u
            warm_ok = True
        pred = self._check_prediction(prediction)
        full, risk = self._constraint_data(pred, robot_covariance, deltas)
        cons, kept = full, None
        if cfg.prune_unreachable and full.num_obstacles:
            vmax = max(abs(cfg.v_bounds[0]), abs(cfg.v_bounds[1]))
            far = full.unreachable(x0[:2], vmax * cfg.dt * np.arange(1, N + 1))
            if np.any(far):
                kept = ~far
                cons = full.subset(kept)
        self._ensure_capacity(cons.num_obstacles)
        assert self._builder is not None
        t_pred = time.perf_counter()

        starts: list[tuple[str, np.ndarray]] = []
        if self._prev_controls is not None:
            shifted = np.concatenate([self._prev_controls[1:], self._prev_controls[-1:]])
            if not warm_ok:
                shifted = self._project(shifted, u_prev)
            starts.append(("warm", shifted))
        else:
            starts.append(("rollout", self._goal_rollout(x0, g, u_prev)))
        warm = (
            shift_warm_start(self._warm, self._builder.layout)
            if warm_ok and getattr(self.backend, "uses_warm_start", True)
            else None
        )
        outcome, start = self._solve_from(starts[0], x0, cons, ref, g, u_prev, warm)
        timings = dict(outcome.timings)
        best, best_start = outcome, start
        alternatives: list[tuple[str, np.ndarray]] = []
        at_rest = float(np.abs(outcome.controls[:, 0]).max(initial=0.0)) < cfg.sqp.restart_speed
        if start == "warm" and (at_rest or not outcome.qp_ok):
            # a warm start at rest can stall (at v = 0 turning has no first-order
            # effect); restart from the goal rollout when that alone is better
            rollout = self._goal_rollout(x0, g, u_prev)
            phi_r = float(
                merit(x0, rollout, cons, ref, g, u_prev, self.model, cfg.dt, cfg.weights)[0]
            )
            if not outcome.qp_ok or phi_r < outcome.merit - 1e-6 * (1.0 + abs(phi_r)):
                alternatives.append(("rollout", rollout))
        worst = float(outcome.margins.min(initial=0.0))
        # restart from other topologies when the plan violates a constraint; in
        # real-time iteration (one QP per step) only when the violation is too
        # large for the next steps' iterations to close
        rti = cfg.max_iterations == 1
        stuck = not rti or outcome.converged or worst < -cfg.sqp.multistart_margin
        violated = (not outcome.qp_ok) or (worst < -cfg.sqp.margin_tolerance and stuck)
        multistart = violated and cfg.sqp.multistart
        if multistart and outcome.qp_ok and self._ms_skip > 0:
            # back off after fruitless multistarts, unless a violation is imminent
            stages = np.flatnonzero((outcome.margins < -cfg.sqp.margin_tolerance).any(axis=1))
            if stages.size and (stages[0] + 1) * cfg.dt >= cfg.sqp.multistart_backoff_lead:
                self._ms_skip -= 1
                multistart = False
        if multistart:
            alternatives += self._alternative_starts(x0, g, u_prev, cons, outcome)
        for alt in alternatives:
            cand, name = self._solve_from(alt, x0, cons, ref, g, u_prev, None)
            for key, val in cand.timings.items():
                timings[key] = timings.get(key, 0.0) + val
            if _better(cand, best, cfg.sqp.margin_tolerance):
                best, best_start = cand, name
        if multistart and best_start == start and outcome.qp_ok:
            self._ms_wait = min(max(1, 2 * self._ms_wait), cfg.sqp.multistart_backoff)
            self._ms_skip = self._ms_wait
        elif multistart or worst >= -cfg.sqp.margin_tolerance:
            self._ms_wait = self._ms_skip = 0
        timings["prediction"] = (t_pred - t_start) * 1e3

        if not best.qp_ok:
            result = self._fallback(x0, full, risk, best, u_prev)
        else:
            feasible = best.margins.min(initial=0.0) >= -cfg.sqp.margin_tolerance
            slacks = np.zeros((N, full.num_obstacles))
            if best.slacks is not None:
                slacks[:, kept if kept is not None else slice(None)] = best.slacks
            margins = (
                best.margins
                if kept is None
                else nonlinear_margins(best.states[1:, :2], full, x0[:2])
            )
            result = PlanResult(
                control=best.controls[0].copy(),
                # copies: in real-time iteration the controls are a view of the QP
                # solution kept as the next warm start
                states=best.states.copy(),
                controls=best.controls.copy(),
                status=PlanStatus.SOLVED if feasible else PlanStatus.CONSTRAINTS_VIOLATED,
                iterations=best.iterations,
                solver=self.backend.name,
                timings=timings,
                margins=margins,
                deltas=risk,
                slacks=slacks,
                cost=best.cost,
                converged=best.converged,
                start=best_start,
                qp_status=best.qp_status,
                qp=best.qp,
            )
            if best is outcome and best.qp_result is not None and best.qp_result.z is not None:
                self._warm = WarmStart(
                    best.qp_result.z,
                    best.qp_result.y_eq,
                    best.qp_result.y_ineq,
                    best.qp_result.y_box,
                )
            else:
                self._warm = None
        result.timings = timings
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        if not np.all(np.isfinite(result.control)):  # never hand out a NaN command
            result = self._fallback(x0, full, risk, best, u_prev)
            result.timings = timings
        report = getattr(pred, "mixture_report", None)  # mixtures: modes constrained, with δ
        if callable(report):
            result.extras["mixture"] = report(result.deltas)
        self._prev_controls = result.controls.copy()
        self._prev_u = result.control.copy()
        return result

    # --------------------------------------------------------------- helpers
    def _check_prediction(
        self, prediction: GaussianPrediction | MixturePrediction | None
    ) -> GaussianPrediction:
        N = self.config.horizon
        if prediction is None:
            return GaussianPrediction.empty(N)
        if not isinstance(prediction, GaussianPrediction):
            to_gaussian = getattr(prediction, "as_constraints", None)
            if to_gaussian is None:
                raise InputError(
                    f"prediction must be a GaussianPrediction, got {type(prediction).__name__}"
                )
            prediction = to_gaussian(self.config)
            assert isinstance(prediction, GaussianPrediction)
        if prediction.horizon < N:
            raise InputError(f"prediction covers {prediction.horizon} steps but the horizon is {N}")
        return prediction

    def _constraint_data(
        self,
        pred: GaussianPrediction,
        robot_covariance: ArrayLike | None,
        deltas_override: ArrayLike | None = None,
    ) -> tuple[ConstraintData, np.ndarray]:
        cfg = self.config
        N = cfg.horizon
        covs = pred.covariances[:, 1 : N + 1]
        if robot_covariance is not None:
            rc = as_array("robot_covariance", robot_covariance)
            if rc.shape == (2, 2):
                rc = np.broadcast_to(rc, (N, 2, 2))
            elif rc.shape == (N + 1, 2, 2):
                rc = rc[1:]
            else:
                raise InputError(
                    f"robot_covariance must have shape (2, 2) or ({N + 1}, 2, 2), got {rc.shape}"
                )
            check_psd_2x2("robot_covariance", rc)
            covs = covs + rc[None]
        M = pred.num_obstacles
        carried = deltas_override is None
        override = getattr(pred, "deltas", None) if carried else deltas_override
        if override is not None:  # per-constraint budgets (argument or carried by the prediction)
            name = "prediction.deltas" if carried else "deltas"
            if carried and np.shape(override)[:1] != (N,):
                raise InputError(
                    f"prediction.deltas must have shape ({N}, {M}) for the horizon {N}, got "
                    f"{np.shape(override)} (built for another horizon? call as_constraints "
                    "with this planner's config)"
                )
            deltas = as_array(name, override, (N, M))
            try:
                z = z_value(deltas) if M else np.zeros((N, 0))
            except ConfigError:
                bad = ~((deltas > 0.0) & (deltas <= 0.5))
                k, j = (int(i) for i in np.argwhere(bad)[0])
                raise InputError(
                    f"{name}[{k}, {j}] (stage {k + 1}, obstacle {j}) must be in (0, 0.5], "
                    f"got {deltas[k, j]}"
                ) from None
        else:
            cached = self._risk_cache.get(M)
            if cached is None:
                d = allocate_risk(cfg.risk, N, M)
                zd = z_value(d) if M else np.zeros((N, 0))
                d.setflags(write=False)
                zd.setflags(write=False)
                cached = self._risk_cache[M] = (d, zd)
            deltas, z = cached[0].copy(), cached[1]
        cons = ConstraintData(
            means=pred.means[:, 1 : N + 1],
            covariances=covs,
            safety_radii=pred.radii + cfg.robot_radius,
            z=z,
        )
        return cons, deltas

    def _solve_from(
        self,
        start: tuple[str, np.ndarray],
        x0: np.ndarray,
        cons: ConstraintData,
        ref: np.ndarray,
        goal: np.ndarray,
        u_prev: np.ndarray,
        warm: WarmStart | None,
    ) -> tuple[SQPOutcome, str]:
        assert self._builder is not None
        cfg = self.config
        name, U0 = start
        out = run_sqp(
            x0,
            U0,
            cons,
            ref,
            goal,
            u_prev,
            self.model,
            cfg.dt,
            self._builder,
            _GuardedBackend(self.backend),
            cfg.sqp,
            cfg.max_iterations,
            warm,
        )
        return out, name

    def _project(self, controls: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Clip controls (N, 2) to the bounds and rate limits, sequentially from ``u_prev``."""
        out = np.empty_like(controls)
        last = u_prev
        for k in range(controls.shape[0]):
            u = np.clip(controls[k], last - self._rate, last + self._rate)
            last = out[k] = np.clip(u, self._u_lo, self._u_hi)
        return out

    def _steer_rollout(
        self, x0: np.ndarray, targets: list[np.ndarray], u_prev: np.ndarray, speed: float
    ) -> np.ndarray:
        """Controls (N, 2) of a pure-pursuit rollout through ``targets`` at ``speed``.

        Heading gain 2 /s, speed reduced by ``cos`` of the heading error, then the
        rate limits and bounds; a target counts as passed within 0.3 m. Scalar
        Python arithmetic: this runs every step, and numpy on 2-vectors is slower.
        """
        cfg = self.config
        dt = cfg.dt
        px, py, th = float(x0[0]), float(x0[1]), float(x0[2])
        lv, lw = float(u_prev[0]), float(u_prev[1])
        rv, rw = float(self._rate[0]), float(self._rate[1])
        vlo, wlo = float(self._u_lo[0]), float(self._u_lo[1])
        vhi, whi = float(self._u_hi[0]), float(self._u_hi[1])
        pts = [(float(t[0]), float(t[1])) for t in targets]
        out = np.empty((cfg.horizon, 2))
        ti = 0
        for k in range(cfg.horizon):
            while ti < len(pts) - 1 and math.hypot(pts[ti][0] - px, pts[ti][1] - py) < 0.3:
                ti += 1
            dx, dy = pts[ti][0] - px, pts[ti][1] - py
            err = (math.atan2(dy, dx) - th + math.pi) % (2.0 * math.pi) - math.pi
            v = min(speed, math.hypot(dx, dy) / dt) * max(0.0, math.cos(err))
            v = min(max(min(max(v, lv - rv), lv + rv), vlo), vhi)
            w = min(max(min(max(2.0 * err, lw - rw), lw + rw), wlo), whi)
            out[k, 0], out[k, 1] = lv, lw = v, w
            px += dt * v * math.cos(th)
            py += dt * v * math.sin(th)
            th += dt * w
        return out

    def _goal_rollout(self, x0: np.ndarray, goal: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        return self._steer_rollout(x0, [goal], u_prev, self.config.v_bounds[1])

    def _alternative_starts(
        self,
        x0: np.ndarray,
        goal: np.ndarray,
        u_prev: np.ndarray,
        cons: ConstraintData,
        first: SQPOutcome,
    ) -> list[tuple[str, np.ndarray]]:
        """Stop, and pass left / right of the most conflicting obstacle."""
        cfg = self.config
        N = cfg.horizon
        stop = self._project(np.zeros((N, 2)) + np.array([max(cfg.v_bounds[0], 0.0), 0.0]), u_prev)
        alts: list[tuple[str, np.ndarray]] = [("stop", stop)]
        if cons.num_obstacles:
            marg = first.margins
            k, j = np.unravel_index(int(np.argmin(marg)), marg.shape)
            mu = cons.means[j, k]
            heading = goal - x0[:2]
            norm = float(np.linalg.norm(heading))
            heading = heading / norm if norm > 1e-9 else np.array([np.cos(x0[2]), np.sin(x0[2])])
            left = np.array([-heading[1], heading[0]])
            s_max = float(np.sqrt(np.linalg.eigvalsh(cons.covariances[j, k]).max()))
            clearance = float(cons.safety_radii[j] + cons.z[k, j] * s_max + 0.3)
            for name, sign in (("left", 1.0), ("right", -1.0)):
                way = mu + sign * clearance * left
                alts.append((name, self._steer_rollout(x0, [way, goal], u_prev, cfg.v_bounds[1])))
        return alts

    def _fallback(
        self,
        x0: np.ndarray,
        cons: ConstraintData,
        deltas: np.ndarray,
        outcome: SQPOutcome,
        u_prev: np.ndarray,
    ) -> PlanResult:
        """The shifted previous plan if it still satisfies the constraints, else braking."""
        cfg = self.config
        N, M = cfg.horizon, cons.num_obstacles
        status = PlanStatus.FALLBACK_BRAKE
        controls = None
        if self._prev_controls is not None:
            shifted = np.concatenate([self._prev_controls[1:], self._prev_controls[-1:]])
            if np.all(np.isfinite(shifted)):
                states = self.model.rollout(x0, shifted, cfg.dt)
                marg = nonlinear_margins(states[1:, :2], cons, x0[:2])
                if marg.min(initial=0.0) >= -cfg.sqp.margin_tolerance:
                    controls, status = shifted, PlanStatus.FALLBACK_SHIFTED
        if controls is None:
            controls = self._project(
                np.zeros((N, 2)) + np.array([max(cfg.v_bounds[0], 0.0), 0.0]), u_prev
            )
        states = self.model.rollout(x0, controls, cfg.dt)
        marg = nonlinear_margins(states[1:, :2], cons, x0[:2])
        self._warm = None
        _GuardedBackend(self.backend).reset()
        extras: dict = {}
        raw = getattr(outcome.qp_result, "raw_status", "")
        if raw:
            extras["qp_error"] = str(raw)
        return PlanResult(
            control=controls[0].copy(),
            states=states,
            controls=controls,
            status=status,
            iterations=outcome.iterations,
            solver=self.backend.name,
            timings=dict(outcome.timings),
            margins=marg,
            deltas=deltas,
            slacks=np.zeros((N, M)),
            cost=float(
                plan_cost(
                    states,
                    controls,
                    np.broadcast_to(x0[:2], (N, 2)),
                    x0[:2],
                    u_prev,
                    cfg.weights,
                )
            ),
            converged=False,
            start=status.value,
            qp_status=outcome.qp_status,
            qp=outcome.qp,
            extras=extras,
        )


@overload
def _frozen_copy(arr: np.ndarray) -> np.ndarray: ...


@overload
def _frozen_copy(arr: None) -> None: ...


def _frozen_copy(arr: np.ndarray | None) -> np.ndarray | None:
    """A read-only copy of ``arr`` (``None`` stays ``None``)."""
    if arr is None:
        return None
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


class _GuardedBackend:
    """Calls ``backend.solve`` so that no solver failure escapes a planning step.

    An exception from the backend becomes a ``NUMERICAL_ERROR`` result (and the
    backend is reset); so does a result that claims success with a missing,
    wrongly sized or non-finite solution. Usable results pass through as they
    are (same object), so the planner's numbers do not change.
    """

    __slots__ = ("backend", "name", "persistent")

    def __init__(self, backend: object) -> None:
        self.backend = backend
        self.name: str = str(getattr(backend, "name", type(backend).__name__))
        self.persistent: bool = bool(getattr(backend, "persistent", False))

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        try:
            res = self.backend.solve(qp, warm)  # type: ignore[attr-defined]
        except Exception as exc:  # a solver failure is a status, never a crash
            self.reset()
            return QPResult.crashed(self.name, exc)
        if not isinstance(res, QPResult):
            return QPResult(
                None,
                SolveStatus.NUMERICAL_ERROR,
                self.name,
                raw_status=f"backend returned {type(res).__name__}, not a QPResult",
            )
        if res.status.ok:  # claims success: the solution must be there, sized and finite
            z = res.z
            why = ""
            if z is None:
                why = "no solution"
            elif not isinstance(z, np.ndarray) or z.shape != (qp.n,):
                why = f"a solution of shape {np.shape(z)}, expected ({qp.n},)"
            elif not np.isfinite(z).all():
                why = "a non-finite solution"
            if why:
                return QPResult(
                    None,
                    SolveStatus.NUMERICAL_ERROR,
                    res.solver,
                    iterations=res.iterations,
                    setup_ms=res.setup_ms,
                    solve_ms=res.solve_ms,
                    raw_status=f"{res.raw_status or res.status.value} with {why}",
                )
        return res

    def reset(self) -> None:
        with contextlib.suppress(Exception):  # a broken backend must not break the fallback
            self.backend.reset()  # type: ignore[attr-defined]


def _better(cand: SQPOutcome, best: SQPOutcome, tol: float) -> bool:
    """Prefer usable, then constraint-satisfying, then cheaper plans."""
    if not cand.qp_ok:
        return False
    if not best.qp_ok:
        return True
    cf = cand.margins.min(initial=0.0) >= -tol
    bf = best.margins.min(initial=0.0) >= -tol
    if cf != bf:
        return cf
    return cand.merit < best.merit if not cf else cand.cost < best.cost
