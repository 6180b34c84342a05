"""The receding-horizon planner: :class:`Planner`.

Each :meth:`Planner.plan` call runs, in order:

1. request validation (:mod:`sqpnav.planner.request`);
2. obstacle selection and risk levels (:mod:`sqpnav.planner.obstacles`);
3. SQP (:mod:`sqpnav.planner.solve`) from the previous plan shifted by one
   step, or from a rollout toward the goal when there is none
   (:mod:`sqpnav.planner.starts`);
4. when that plan violates a chance constraint, SQP from topologically
   different initial nominals — stop, pass left, pass right of the most
   conflicting obstacle — keeping the best plan whose margins are all
   non-negative (:mod:`sqpnav.planner.multistart`, with its backoff);
5. a fallback when no QP gave a usable plan (:mod:`sqpnav.planner.fallback`):
   the shifted previous plan when it still satisfies the constraints, else
   braking within the acceleration limits;
6. result assembly (:mod:`sqpnav.planner.result`), the plan made to lie
   exactly within the control limits (:mod:`sqpnav.planner.commands`).

Every QP solution is verified before SQP uses it (:class:`~sqpnav.planner.solve.GuardedBackend`):
one that fails counts as a failed solve — next start, then fallback — whatever
status the backend reported.

A failed QP solve never raises: the result carries a fallback status and a
safe control.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from sqpnav.config import PlannerConfig
from sqpnav.errors import InputError
from sqpnav.kernels.warmup import warm_up
from sqpnav.maps.cells import ObstacleCells
from sqpnav.maps.grid import OccupancyGrid
from sqpnav.maps.sdf import SignedDistanceField
from sqpnav.models.base import DynamicsModel, planned_speeds
from sqpnav.models.unicycle import Unicycle
from sqpnav.planner import deadline as _deadline
from sqpnav.planner.commands import enforce_limits
from sqpnav.planner.deadline import Clock, Deadline, WorkEstimates
from sqpnav.planner.fallback import fallback_plan
from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.memory import (
    PlannerMemory,
    checked_memory,
    frozen_copy,
    frozen_warm_start,
)
from sqpnav.planner.multistart import (
    MultistartBackoff,
    StartSchedule,
    arriving,
    needs_multistart,
    rest_or_failed,
    rollout_is_better,
    stalled,
    waits_at_rest,
)
from sqpnav.planner.no_safe_plan import least_risk_plan
from sqpnav.planner.obstacles import RiskTable, select_obstacles
from sqpnav.planner.request import validate_request
from sqpnav.planner.result import PlanResult, PlanStatus, solved_result
from sqpnav.planner.solve import GuardedBackend, better, solve_from, verification_tolerance
from sqpnav.planner.starts import (
    Start,
    alternative_starts,
    first_start,
    reference_rollout,
    stalled_starts,
)
from sqpnav.prediction.gaussian import GaussianPrediction
from sqpnav.prediction.mixture import MixturePrediction
from sqpnav.prediction.source import ConstraintSource
from sqpnav.qp.builder import QPBuilder
from sqpnav.qp.layout import QPLayout
from sqpnav.solvers.base import WarmStart
from sqpnav.solvers.registry import make_backend
from sqpnav.solvers.status import SolveStatus
from sqpnav.solvers.tolerances import limit_options
from sqpnav.solvers.warmstart import shift_warm_start
from sqpnav.sqp import ConstraintData, SQPOutcome, heading_reference, merit
from sqpnav.terms import (
    Objective,
    PersonalSpace,
    SpatiotemporalClearance,
    StaticObstacles,
    Term,
    TermContext,
    TimeToCollision,
)

__all__ = ["Planner"]


#: the start name of the restart from the reference rollout (an alternative start of a
#: warm start at rest; pending in the start schedule when the deadline cut it)
_ROLLOUT = "rollout"


class Planner:
    """Chance-constrained SQP planner for a robot with any :class:`~sqpnav.models.DynamicsModel`.

    Parameters
    ----------
    config : PlannerConfig, optional
        Frozen configuration; see its docstring for every field (default
        ``PlannerConfig()``).
    model : DynamicsModel, optional
        The robot's model (default :class:`~sqpnav.models.Unicycle`: move, then
        turn); see ``docs/models.md``. Its rollout, Jacobians, limits (read from
        ``config``), projection, braking and pursuit are used everywhere: SQP,
        initial nominals, multistart, fallbacks and the result's states.
    terms : sequence of Term, optional
        Extra cost or constraint terms after the configured ones (e.g.
        :class:`~sqpnav.terms.KeepOutDisc`); their costs and margins appear in
        ``PlanResult.costs`` and ``PlanResult.margins[name]``.
    static_map : OccupancyGrid, SignedDistanceField or ObstacleCells, optional
        A map whose occupied cells (unknown ones too, and the world beyond the
        map) the robot's disc must keep off, by the static-obstacle term
        (:class:`~sqpnav.terms.StaticObstacles`, settings in
        ``config.static_obstacles``); preprocessed once here. Its margins are
        ``PlanResult.margins["static"]`` (N, 1) [m]. See :meth:`set_static_map`.
    clock : callable, optional
        Monotonic clock [s] of the time budget (``PlannerConfig.time_budget_ms``);
        default :func:`~sqpnav.planner.deadline.wall_clock` (``time.perf_counter``).
        Tests pass a fake clock to drive the deadline deterministically.

    Raises
    ------
    InputError
        ``config`` is not a :class:`~sqpnav.config.PlannerConfig`.
    ConfigError
        ``model`` is not a :class:`~sqpnav.models.DynamicsModel` or does not fit
        ``config`` (see :func:`~sqpnav.models.check_model`).
    SolverNotFound
        The configured solver is unknown or not installed.

    Attributes
    ----------
    config : PlannerConfig
    model : DynamicsModel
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

    def __init__(
        self,
        config: PlannerConfig | None = None,
        model: DynamicsModel | None = None,
        *,
        terms: Sequence[Term] = (),
        static_map: OccupancyGrid | SignedDistanceField | ObstacleCells | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.config = config if config is not None else PlannerConfig()
        if not isinstance(self.config, PlannerConfig):
            raise InputError(f"config must be a PlannerConfig, got {type(config).__name__}")
        self.terms = tuple(terms)
        for i, term in enumerate(self.terms):
            if not isinstance(term, Term):
                raise InputError(
                    f"terms[{i}] must be a sqpnav.terms.Term, got {type(term).__name__}"
                )
        if clock is not None and not callable(clock):
            raise InputError(f"clock must be a callable returning seconds, got {clock!r}")
        # looked up here (not bound at import) so that a test session can freeze it
        self.clock: Clock = clock if clock is not None else _deadline.wall_clock
        cfg = self.config
        self._static: StaticObstacles | None = None
        if static_map is not None:
            self._static = StaticObstacles(
                _obstacle_cells(static_map),
                cfg.robot_radius,
                cfg.static_obstacles,
                step_length=_step_length(cfg),
            )
        self._comfort = _comfort_terms(cfg)
        self._set_clearance_field()
        self.model: DynamicsModel = Unicycle() if model is None else model
        self._limits = ControlLimits.from_model(self.model, cfg)
        # every backend gets an iteration cap and a time limit (PlannerConfig.qp_time_limit)
        self.backend = make_backend(
            cfg.solver,
            cfg.solver_mode,
            cfg.tolerance,
            limit_options(cfg.solver, cfg.qp_time_limit_s),
        )
        self._capacity = 0
        self._builder: QPBuilder | None = None
        self._risk = RiskTable(cfg)
        self._backoff = MultistartBackoff()
        self._schedule = StartSchedule()
        self._estimates = WorkEstimates()
        self._ensure_capacity(cfg.max_obstacles or 0)
        warm_up()  # the compiled kernels, before any plan's deadline (sqpnav.kernels)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start a new episode: afterwards the planner plans exactly as a new one.

        Forgets the previous plan and control, the warm start and the
        multistart backoff, shrinks the QP pattern back to its initial obstacle
        capacity and resets the solver session (so no episode depends on the
        episodes planned before it).
        """
        self._previous_controls: np.ndarray | None = None
        self._previous_control = self._limits.clip(np.zeros(2))
        self._warm: WarmStart | None = None
        self._backoff.reset()
        self._schedule.reset()
        self._estimates.reset()
        if self._capacity != _initial_capacity(self.config):
            self._builder = None
            self._ensure_capacity(self.config.max_obstacles or 0)
        self.backend.reset()

    def memory(self) -> PlannerMemory:
        """What the planner carries between calls (plan, control, warm start, multistart, timing).

        With :meth:`restore`, lets a caller plan several alternatives from the
        same starting point (e.g. iterative risk allocation).
        """
        return PlannerMemory(
            frozen_copy(self._previous_controls),
            frozen_copy(self._previous_control),
            frozen_warm_start(self._warm),
            self._backoff.state(),
            (self._schedule.winner, self._schedule.pending),
            self._estimates.state(),
        )

    def restore(self, memory: PlannerMemory) -> None:
        """Return to a state saved by :meth:`memory` (or built by hand).

        The arrays are copied and checked: ``previous_controls`` (N, 2) or
        ``None`` and ``previous_control`` (2,), finite. On a bad memory the
        planner is left as it was.
        """
        mem = checked_memory(memory, self.config.horizon)
        self._previous_controls = mem.previous_controls
        self._previous_control = mem.previous_control
        self._warm = mem.warm_start
        self._backoff = MultistartBackoff(*mem.multistart_backoff)
        self._schedule.winner, self._schedule.pending = mem.start_schedule
        self._estimates.load(mem.work_estimates)

    @property
    def static_map(self) -> ObstacleCells | None:
        """The map's obstacle cells the plans keep off (``None``: no map)."""
        return None if self._static is None else self._static.cells

    def set_static_map(
        self, static_map: OccupancyGrid | SignedDistanceField | ObstacleCells | None
    ) -> None:
        """Plan with another map from the next :meth:`plan` on (``None``: none).

        Replacing a map by another keeps the QP pattern (and the solver
        session); adding or removing the map rebuilds it. Pass an
        :class:`~sqpnav.maps.ObstacleCells` to reuse a preprocessed map.
        """
        if static_map is None:
            if self._static is not None:
                self._static = None
                self._set_clearance_field()
                self._builder = None
                self._ensure_capacity(self._capacity)
            return
        cells = _obstacle_cells(static_map)
        if self._static is not None:
            self._static.cells = cells
            self._set_clearance_field()
            return
        cfg = self.config
        self._static = StaticObstacles(
            cells, cfg.robot_radius, cfg.static_obstacles, step_length=_step_length(cfg)
        )
        self._set_clearance_field()
        self._builder = None
        self._ensure_capacity(self._capacity)

    def _set_clearance_field(self) -> None:
        """The spatiotemporal clearance term sees the current map (if any)."""
        field = None if self._static is None else self._static.cells.field
        for term in self._comfort:
            if isinstance(term, SpatiotemporalClearance):
                term.field = field

    @property
    def capacity(self) -> int:
        """Current obstacle capacity of the QP pattern."""
        return self._capacity

    def _ensure_capacity(self, m: int) -> None:
        """Grow the obstacle capacity to ≥ ``m`` by doubling (rebuilds the pattern)."""
        if self._builder is not None and m <= self._capacity:
            return
        new = (
            max(m, 2 * self._capacity, 1)
            if self._builder is not None
            else max(m, _initial_capacity(self.config))
        )
        cfg = self.config
        lim = self._limits
        layout = QPLayout(
            cfg.horizon,
            new,
            nx=self.model.nx,
            nu=self.model.nu,
            rate_rows=lim.has_rate_limit,
        )
        static = () if self._static is None else (self._static,)
        terms = (*static, *self._comfort, *self.terms)
        self._builder = QPBuilder(
            layout,
            self.model,
            cfg.dt,
            cfg.weights,
            lim.lower,
            lim.upper,
            lim.rate,
            terms,
            limits=lim.limits,
        )
        self._capacity = new
        self._warm = None
        self.backend.reset()

    # ------------------------------------------------------------------- plan
    def plan(
        self,
        state: ArrayLike,
        goal: ArrayLike,
        prediction: GaussianPrediction | MixturePrediction | ConstraintSource | None = None,
        reference: ArrayLike | None = None,
        previous_control: ArrayLike | None = None,
        robot_covariance: ArrayLike | None = None,
        deltas: ArrayLike | None = None,
    ) -> PlanResult:
        """Plan from ``state`` toward ``goal`` among the predicted obstacles.

        Parameters
        ----------
        state : (nx,)
            Robot state in the model's terms: ``[x, y, θ]`` [m, m, rad] for the
            unicycles, ``[x, y]`` holonomic, ``[x, y, θ, v, ω]`` with acceleration
            inputs; ``|θ| ≤`` :data:`~sqpnav.planner.request.MAX_HEADING`
            (unwrapped headings are fine, the models do not wrap them).
        goal : (2,)
            Goal position [m] (terminal cost; also the reference when none is given).
        prediction : GaussianPrediction, MixturePrediction or ConstraintSource, optional
            Obstacles over at least ``N`` steps of ``dt`` (``None``: no obstacles).
            A mixture is constrained by ``config.mixture_strategy``; the result's
            ``extras["mixture"]`` then says which modes got which δ.
        reference : (N, 2) or (N+1, 2), optional
            Position reference for stages 1..N (a leading stage-0 row is dropped).
        previous_control : (2,), optional
            The control applied during the last step (default: the last returned one),
            e.g. the robot's measured velocity [m/s, rad/s]. One slightly outside
            the limits is planned from as clipped by
            :meth:`~sqpnav.planner.limits.ControlLimits.reachable` (the rate limit
            then brings the first control back within the bounds); the result's
            ``extras["previous_control_clipped"]`` holds the value used.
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
        deadline = Deadline(cfg.time_budget_s, self.clock, self._estimates)
        N = cfg.horizon
        req = validate_request(
            cfg,
            self._previous_control,
            state,
            goal,
            prediction,
            reference,
            previous_control,
            robot_covariance,
            deltas,
            self.model,
        )
        x0, g, ref, u_prev = req.state, req.goal, req.reference, req.previous_control
        # a measured control beyond what one rate-limited step can bring back within the
        # bounds would make every QP infeasible: plan from the nearest one that can
        u_prev = self._limits.reachable(u_prev)
        clipped = bool((u_prev != req.previous_control).any())
        obstacles = select_obstacles(req, cfg, self._risk)
        cons = obstacles.constrained
        self._ensure_capacity(cons.num_obstacles)
        builder = self._builder
        assert builder is not None
        t_pred = time.perf_counter()
        # the heading term's target: the same for every start (and the result's context);
        # the planner's own reference (the goal at every stage) aims at the goal whichever
        # of its stages is the first far one, so it is left out of the search
        th_ref = heading_reference(
            x0, g, self.model.heading_index, None if reference is None else ref
        )

        start = first_start(
            self._previous_controls, req.control_from_memory, x0, g, u_prev, self._limits, N, cfg.dt
        )
        # the last plan waited at rest and the deadline left no time for its restart from
        # the reference rollout: this plan runs that restart first, instead of the warm
        # start (a solver whose one QP takes the whole budget would otherwise never restart)
        pending = self._schedule.pending
        restart = start[0] == "warm" and _ROLLOUT in pending
        if restart:
            start = (_ROLLOUT, reference_rollout(x0, ref, g, u_prev, self._limits, N, cfg.dt))
            pending = tuple(name for name in pending if name != _ROLLOUT)
        warm = (
            shift_warm_start(self._warm, builder.layout)
            if req.control_from_memory and getattr(self.backend, "uses_warm_start", True)
            else None
        )
        # checks every solution; hands the time left to the solvers that take a limit
        guard = GuardedBackend(self.backend, verification_tolerance(cfg), deadline)
        outcome = solve_from(
            start[1], x0, cons, ref, g, u_prev, self.model, cfg, builder, guard, warm, deadline,
            heading=th_ref,
        )  # fmt: skip
        timings = dict(outcome.timings)
        best, best_start = outcome, start[0]
        alternatives: list[Start] = []
        at_rest = start[0] == "warm" and (
            rest_or_failed(outcome, cfg.sqp.restart_speed, self.model)
            or (
                waits_at_rest(outcome, u_prev, cfg.sqp.restart_speed, self.model)
                and not arriving(x0, g, cfg)
            )
        )
        # no time left for one more SQP iteration: none of the alternative starts could
        # run, so they are neither built nor ranked (the starts, their rollouts and merits
        # took 1.3 ms, the rollout of a plan at rest 0.4 ms, after the deadline at N = 25,
        # M = 10), and the starts still pending from earlier steps stay pending
        room = deadline.fits(self._estimates.iteration)
        if at_rest and room:
            rollout = reference_rollout(x0, ref, g, u_prev, self._limits, N, cfg.dt)
            phi_rs, _, _, states_r = merit(
                x0, rollout, cons, ref, g, u_prev, self.model, cfg.dt, cfg.weights,
                builder.objective, heading=th_ref,
            )  # fmt: skip
            phi_r = float(phi_rs)
            # at rest beside a person or a wall the rollout's raw merit is often worse
            # (it drives through them) while the SQP run from it finds the way round:
            # a stall at v = 0 cannot, so a rollout that moves is always tried, unless
            # the robot is arriving (a second QP per step at the goal that never wins)
            speeds = planned_speeds(self.model, states_r, rollout)
            moves = float(speeds.max(initial=0.0)) >= cfg.sqp.restart_speed
            if (moves and not arriving(x0, g, cfg)) or rollout_is_better(outcome, phi_r):
                alternatives.append((_ROLLOUT, rollout))
        multistart = needs_multistart(outcome, cfg)
        if multistart and self._backoff.skips(outcome, cfg.sqp, cfg.dt):
            multistart = False
        starts = "multistart" if multistart else None
        if starts is None and at_rest and stalled(outcome, x0, g, cons.num_obstacles, cfg):
            starts = "stalled"
        unbuilt = (at_rest or starts is not None) and not room
        if unbuilt:
            deadline.skip("starts")
        elif starts is not None:
            people = outcome.margins[:, : cons.num_obstacles]
            make = alternative_starts if starts == "multistart" else stalled_starts
            alternatives += make(x0, g, u_prev, cons, people, self._limits, cfg.dt)
        # when they may not all fit, the most promising first (else the order is left as it
        # is: all of them run, and the best is kept whatever the order)
        # (and not at all when none of them fits any more: the order would not matter)
        every_run = len(alternatives) * cfg.max_iterations * self._estimates.iteration
        if (
            len(alternatives) > 1
            and deadline.fits(self._estimates.iteration)
            and not deadline.fits(every_run)
        ):
            alternatives = self._scheduled(alternatives, x0, cons, ref, g, u_prev)
        skipped: list[str] = []
        for name, controls in alternatives:
            if skipped or not deadline.allows_iteration(f"start:{name}"):
                skipped.append(name)  # the rest waits for the next steps
                deadline.skip(f"start:{name}")
                continue
            cand = solve_from(
                controls, x0, cons, ref, g, u_prev, self.model, cfg, builder, guard, None, deadline,
                heading=th_ref,
            )  # fmt: skip
            for key, val in cand.timings.items():
                timings[key] = timings.get(key, 0.0) + val
            if better(cand, best, cfg.sqp.margin_tolerance):
                best, best_start = cand, name
        self._backoff.record(multistart, best is not outcome, outcome, cfg.sqp)
        if unbuilt:
            if at_rest and not arriving(x0, g, cfg):  # the restart is due next step
                skipped.append(_ROLLOUT)
            skipped += [name for name in pending if name not in skipped]
        self._schedule.record(best_start, skipped)
        t_finish = deadline.now()
        timings["prediction"] = (t_pred - t_start) * 1e3
        context = TermContext(
            x0,
            ref,
            g,
            u_prev,
            th_ref,
            obstacles.all,
        )

        if not best.qp_ok:
            result = self._fallback(x0, obstacles.all, obstacles.deltas, best, u_prev, context)
        else:
            result = solved_result(
                best,
                best_start,
                x0,
                obstacles.all,
                obstacles.kept,
                obstacles.deltas,
                cfg.sqp.margin_tolerance,
                self.backend.name,
                timings,
                builder.objective,
                context,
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
        if result.status is PlanStatus.CONSTRAINTS_VIOLATED and cfg.no_safe_plan == "least_risk":
            static = self._static
            result = least_risk_plan(
                result, x0, obstacles.all, u_prev, self.model, cfg, self._limits,
                walls=None if static is None else static.stage_margins, goal=g,
            )  # fmt: skip
            self._warm = None  # the kept controls are not the QP's
        result.timings = timings
        if not np.all(np.isfinite(result.controls)):  # never hand out a NaN command
            result = self._fallback(x0, obstacles.all, obstacles.deltas, best, u_prev, context)
            result.timings = timings
        t_limits = time.perf_counter()
        enforce_limits(result, x0, obstacles.all, ref, g, u_prev, self.model, cfg, self._limits)
        if guard.errors and "qp_error" not in result.extras:
            result.extras["qp_error"] = guard.errors[0]
        timings["limits"] = (time.perf_counter() - t_limits) * 1e3
        timings["verify"] = guard.verify_s * 1e3
        hit = deadline.hit  # SQP iterations or starts cut
        if hit and result.status is PlanStatus.SOLVED:
            result.status = PlanStatus.DEADLINE
        if deadline.skipped:
            result.extras["deadline_skipped"] = list(deadline.skipped)
        result.deadline_hit = hit
        result.time_budget_ms = None if deadline.budget is None else deadline.budget * 1e3
        timings["total"] = (time.perf_counter() - t_start) * 1e3
        result.time_used_ms = deadline.elapsed() * 1e3
        if clipped:
            result.extras["previous_control_clipped"] = u_prev.copy()
        if req.report is not None:  # mixtures: which modes were constrained, with which δ
            result.extras["mixture"] = req.report(result.deltas)
        self._previous_controls = result.controls.copy()
        self._previous_control = result.control.copy()
        self._estimates.record_finish(deadline.now() - t_finish)
        return result

    def _scheduled(
        self,
        alternatives: list[Start],
        x0: np.ndarray,
        cons: ConstraintData,
        reference: np.ndarray,
        goal: np.ndarray,
        previous_control: np.ndarray,
    ) -> list[Start]:
        """``alternatives`` in the order of :class:`StartSchedule` (scored by rollout merit)."""
        cfg = self.config
        stacked = np.stack([c for _, c in alternatives])
        obj = self._builder.objective if self._builder is not None else None
        scores = merit(
            x0, stacked, cons, reference, goal, previous_control, self.model, cfg.dt,
            cfg.weights, obj,
        )[0]  # fmt: skip
        names = [n for n, _ in alternatives]
        return [alternatives[i] for i in self._schedule.order(names, np.atleast_1d(scores))]

    # --------------------------------------------------------------- helpers
    def _fallback(
        self,
        x0: np.ndarray,
        obstacles: ConstraintData,
        deltas: np.ndarray,
        outcome: SQPOutcome,
        previous_control: np.ndarray,
        context: TermContext,
    ) -> PlanResult:
        """The fallback plan (:func:`fallback_plan`); drops the warm start, resets the solver."""
        result = fallback_plan(
            x0,
            obstacles,
            deltas,
            outcome,
            previous_control,
            self._previous_controls,
            self.model,
            self.config,
            self._limits,
            self.backend.name,
            self._builder.objective if self._builder is not None else Objective(()),
            context,
        )
        self._warm = None
        if outcome.qp_status is not SolveStatus.TIME_LIMIT:  # a time limit broke nothing
            GuardedBackend(self.backend, 0.0).reset()
        return result


def _comfort_terms(config: PlannerConfig) -> tuple[Term, ...]:
    """The comfort terms of ``config.comfort`` whose weight is not zero."""
    c = config.comfort
    out: list[Term] = []
    if c.personal_space > 0:
        out.append(PersonalSpace(c.personal_space, c.personal_space_sigma))
    if c.ttc > 0:
        out.append(TimeToCollision(c.ttc, config.dt, c.ttc_min_gap))
    if c.clearance > 0:
        out.append(
            SpatiotemporalClearance(
                c.clearance, config.dt, c.clearance_distance, config.robot_radius
            )
        )
    return tuple(out)


def _step_length(cfg: PlannerConfig) -> float:
    """The longest distance [m] the robot moves in one stage: the top speed × ``dt``."""
    return float(max(abs(cfg.v_bounds[0]), abs(cfg.v_bounds[1])) * cfg.dt)


def _obstacle_cells(static_map: object) -> ObstacleCells:
    """``static_map`` as :class:`ObstacleCells` (:class:`InputError` for another type)."""
    if isinstance(static_map, ObstacleCells):
        return static_map
    if isinstance(static_map, OccupancyGrid | SignedDistanceField):
        return ObstacleCells(static_map)
    raise InputError(
        "static_map must be an OccupancyGrid, a SignedDistanceField or an ObstacleCells, "
        f"got {type(static_map).__name__}"
    )


def _initial_capacity(config: PlannerConfig) -> int:
    """Obstacle slots of a new planner's QP pattern (``max_obstacles``, at least 1)."""
    return max(config.max_obstacles or 0, 1)
