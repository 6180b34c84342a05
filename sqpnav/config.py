"""Frozen, validated configuration of the planner.

Every field is checked on construction; a bad value raises
:class:`~sqpnav.errors.ConfigError` naming the field and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np

from sqpnav._validation import (
    bounds_pair,
    flag,
    in_range,
    nonnegative,
    nonnegative_int,
    positive,
    positive_int,
)
from sqpnav.errors import ConfigError
from sqpnav.risk.allocation import RiskConfig

__all__ = [
    "MIXTURE_STRATEGIES",
    "TOLERANCE_PRESETS",
    "ComfortSettings",
    "CostWeights",
    "PlannerConfig",
    "SQPSettings",
    "StaticObstacleSettings",
]

#: Magnitude bounds of the configuration (beyond them the planner's arithmetic
#: overflows or its arrays cannot be allocated): horizon [steps]
MAX_HORIZON = 10_000
#: SQP iterations per plan
MAX_SQP_ITERATIONS = 1000
#: largest initial obstacle capacity of the QP pattern (``max_obstacles``). Every slot,
#: used or not, adds N slack variables and N chance rows to every QP: with 500 slots
#: and 3 people one plan took 4-19 s (PIQP on 12 625 variables, ~31 QPs per plan),
#: against 0.1-0.7 s unpadded. More obstacles than this are still planned with: the
#: pattern grows by doubling when more are constrained.
MAX_OBSTACLES = 64
#: step length [s]
MAX_DT = 3600.0
#: speed and turn-rate bounds [m/s], [rad/s]; ``a_max``, ``alpha_max`` <= this / dt
MAX_RATE = 1e3
#: robot radius [m]
MAX_LENGTH = 1e3
#: wall-time budget of one plan [ms] (one hour)
MAX_TIME_BUDGET_MS = 3.6e6
#: cost weights (squared terms of 1e3 m and more stay far from overflow)
MAX_WEIGHT = 1e12

#: names of the solver tolerance presets (see :mod:`sqpnav.solvers.tolerances`)
TOLERANCE_PRESETS: tuple[str, ...] = ("low", "default", "high")
#: how :class:`~sqpnav.prediction.MixturePrediction` inputs are turned into constraints
MIXTURE_STRATEGIES: tuple[str, ...] = ("envelope", "modes", "budget")


@dataclass(frozen=True)
class CostWeights:
    """Weights of the QP cost (all finite; ``slack_*`` > 0, the others ≥ 0).

    The cost of a plan ``(x_1..x_N, u_0..u_{N−1}, σ)`` is::

        Σ_{k=1..N} position·‖p_k − r_k‖² + terminal·‖p_N − g‖²
        + Σ_k (control[0]·v_k² + control[1]·ω_k²)
        + Σ_k (rate[0]·(v_k − v_{k−1})² + rate[1]·(ω_k − ω_{k−1})²)
        + Σ_kj γ^(k−1)·(slack_linear·σ_kj + slack_quadratic·σ_kj²)
        + Σ_{k=1..N} heading·(θ_k − θ_ref)²

    with ``p_k`` the planned position [m], ``r_k`` the reference (the goal
    ``g`` when none is given), ``u_{−1}`` the previously applied control, ``σ_kj``
    the chance-constraint slacks [m] and ``θ_ref`` the direction from the
    current position to the goal, or to the first reference stage at least 1 m
    away when a reference is given (a route's, through a door), unwrapped next
    to the current heading: it keeps a waiting robot facing its way. ``slack_linear`` is the
    exact-penalty weight: it must exceed the constraint multipliers for the
    slack to vanish whenever the chance constraints can be met. ``γ =
    slack_discount`` in (0, 1] weighs near stages above far ones (1: every
    stage alike): a violation 2 s ahead, which the next plans can still
    avoid, then costs less than one now, so that far-horizon uncertainty
    does not push the robot to flee or freeze (the merit function uses the
    same weights).

    Attributes
    ----------
    position, terminal : float
        [1/m²]
    control : (float, float)
        Weights of ``v²`` and ``ω²`` [s²/m², s²/rad²].
    rate : (float, float)
        Weights of the control increments ``Δv²``, ``Δω²`` [s²/m², s²/rad²].
    slack_linear : float
        [1/m]
    slack_quadratic : float
        [1/m²]
    heading : float
        [1/rad²]
    slack_discount : float
        ``γ`` in (0, 1]: stage ``k``'s slack weights are ``γ^(k−1)`` times
        ``slack_linear`` and ``slack_quadratic``.
    """

    position: float = 1.0  # [1/m²]
    terminal: float = 5.0  # [1/m²]
    control: tuple[float, float] = (0.05, 0.05)  # [s²/m², s²/rad²]
    rate: tuple[float, float] = (0.2, 0.05)
    slack_linear: float = 1e3  # [1/m]
    slack_quadratic: float = 10.0  # [1/m²]
    heading: float = 0.05  # [1/rad²]
    slack_discount: float = 1.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "slack_discount",
            in_range(
                "weights.slack_discount", self.slack_discount, 0.0, 1.0, low_open=True,
                high_open=False,
            ),
        )  # fmt: skip
        for name in ("position", "terminal", "heading"):
            set_(self, name, nonnegative(f"weights.{name}", getattr(self, name), MAX_WEIGHT))
        for name in ("control", "rate"):
            pair = getattr(self, name)
            try:
                a, b = pair
            except (TypeError, ValueError):
                raise ConfigError(f"weights.{name} must be a pair, got {pair!r}") from None
            wa = nonnegative(f"weights.{name}", a, MAX_WEIGHT)
            set_(self, name, (wa, nonnegative(f"weights.{name}", b, MAX_WEIGHT)))
        for name in ("slack_linear", "slack_quadratic"):
            set_(self, name, positive(f"weights.{name}", getattr(self, name), MAX_WEIGHT))


@dataclass(frozen=True)
class SQPSettings:
    """SQP iteration and globalization settings.

    Globalization is a backtracking line search on the control step with the
    exact-penalty merit function ``φ = J + Σ_kj (slack_linear·v_kj +
    slack_quadratic·v_kj²)`` with ``v_kj = max(0, −c_kj)`` (``c_kj`` the
    nonlinear chance-constraint margin), evaluated on the
    nonlinear rollout. The iteration stops when the predicted merit decrease
    is below ``tolerance·(1 + |φ|)`` or the step is below ``step_tolerance``.

    ``line_search``: ``None`` (default) and ``True`` backtrack on every
    iteration, real-time iteration (``max_iterations=1``) included; ``False``
    takes the full QP step, as plain RTI schemes do. Full steps are cheaper
    (≈0.1 ms per step at N = 25, M = 10) but unsafe with long horizons: at
    N = 100 among 10 crossing people (6 seeds, 60 steps) they left plans with
    violated first stages on 18 steps and one collision, backtracking none
    (docs/planner.md).

    ``multistart``: when the plan violates a chance constraint, the planner
    also runs SQP from the stop / pass-left / pass-right nominals. In
    real-time iteration (``max_iterations=1``) it does so only when SQP has
    converged or the violation exceeds ``multistart_margin`` [m]; smaller
    violations are left to the next steps' iterations.

    ``multistart_backoff`` [control steps]: after a multistart in which no
    alternative beat the warm-started plan, the next multistarts are skipped
    for 1, 2, 4, … steps, at most ``multistart_backoff`` (0: never skip), as
    long as every violated stage lies at least ``multistart_backoff_lead``
    [s] ahead. A violation sooner than that, or a failed QP, always runs the
    alternatives; an alternative that wins or a plan that satisfies the
    constraints ends the backoff. With long horizons the late stages often
    stay violated for many steps (the constant-velocity covariances outgrow
    the free space), and the multistart would otherwise run three extra SQP
    solves on every step. Off by default: with 8 it cut the median plan time
    at N = 100, M = 20 about threefold with the same progress, but on
    CrowdNav square crossing (N = 10, dt = 0.25 s) it turned 3 of 300
    successes into timeouts for a 7 % saving (docs/planner.md,
    benchmarks/bench_multistart_backoff.py); try 8 for horizons of 5 s and
    more.

    ``restart_speed`` [m/s]: a warm-started plan whose speeds all stay below
    this (or whose QP failed) is compared with the goal rollout, and SQP
    restarts from the rollout when that alone has a lower merit. Linearized at
    ``v = 0`` a turn has no first-order effect on the position, so a plan at
    rest can stall facing away from its goal; a plan under way cannot, and
    skips the check (one rollout and one merit evaluation per step).

    ``stall_multistart``: a warm-started plan at rest (every planned speed
    below ``restart_speed``) that meets its constraints while the goal is
    farther than ``restart_speed·N·dt`` also runs SQP from the pass-left /
    pass-right nominals of the nearest obstacle (the plan with the lower cost
    wins among the ones that meet every constraint). Linearized at a plan at
    rest next to a person, SQP stays at rest although a safe way round exists;
    the goal rollout alone runs through the person and loses on merit. The
    starts turn on the spot first (:func:`sqpnav.planner.starts.stalled_starts`;
    docs/planner.md, "A plan at rest beside a person").

    ``constraint_backoff`` [m] tightens every QP chance row, so that solver
    tolerances (~1e-5) and the last linearization error do not leave the
    returned margins a hair below zero; the reported margins are exact.

    Attributes
    ----------
    tolerance : float
        Relative stopping tolerance on the predicted merit decrease (> 0).
    step_tolerance : float
        Stop when the max-norm of the accepted control step is below this
        [m/s, rad/s] (> 0).
    armijo : float
        Sufficient-decrease factor ``η`` of the line search (> 0).
    backtracking : tuple of float
        Step lengths tried, each in (0, 1].
    multistart : bool
    line_search : bool or None
    multistart_margin : float
        [m], ≥ 0.
    margin_tolerance : float
        [m], ≥ 0: margins above ``−margin_tolerance`` count as satisfied.
    constraint_backoff : float
        [m], ≥ 0.
    restart_speed : float
        [m/s], ≥ 0.
    multistart_backoff : int
        [control steps], ≥ 0.
    multistart_backoff_lead : float
        [s], ≥ 0.
    stall_multistart : bool

    Every field is validated on construction (numbers stored as ``float``,
    flags as ``bool``); a bad one raises :class:`~sqpnav.errors.ConfigError`.
    """

    tolerance: float = 1e-4
    step_tolerance: float = 1e-4  # [m/s, rad/s] max-norm of the control step
    armijo: float = 1e-4
    backtracking: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125, 0.0625)
    multistart: bool = True
    line_search: bool | None = None  # None: on (also in real-time iteration)
    multistart_margin: float = 0.05  # [m] see below
    margin_tolerance: float = 1e-6  # [m] margins above −this count as satisfied
    constraint_backoff: float = 1e-3  # [m] QP chance rows tightened by this
    restart_speed: float = 0.1  # [m/s] see below
    multistart_backoff: int = 0  # [control steps] see below (0: off)
    multistart_backoff_lead: float = 2.0  # [s] see below
    stall_multistart: bool = True  # see below

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "multistart_backoff",
            nonnegative_int("sqp.multistart_backoff", self.multistart_backoff),
        )
        for name in ("tolerance", "step_tolerance", "armijo"):
            set_(self, name, positive(f"sqp.{name}", getattr(self, name)))
        bad_steps = ConfigError(
            f"sqp.backtracking must be a non-empty sequence of step sizes in (0, 1], "
            f"got {self.backtracking!r}"
        )
        if isinstance(self.backtracking, str | bytes):
            raise bad_steps
        try:
            steps = tuple(positive("sqp.backtracking", a) for a in self.backtracking)
        except (TypeError, ConfigError):
            raise bad_steps from None
        if not steps or any(a > 1.0 for a in steps):
            raise bad_steps
        set_(self, "backtracking", steps)
        for name in (
            "margin_tolerance",
            "constraint_backoff",
            "multistart_margin",
            "restart_speed",
            "multistart_backoff_lead",
        ):
            set_(self, name, nonnegative(f"sqp.{name}", getattr(self, name)))
        set_(self, "multistart", flag("sqp.multistart", self.multistart))
        set_(self, "stall_multistart", flag("sqp.stall_multistart", self.stall_multistart))
        if self.line_search is not None:
            if not isinstance(self.line_search, bool | np.bool_):
                raise ConfigError(
                    f"sqp.line_search must be None, True or False, got {self.line_search!r}"
                )
            set_(self, "line_search", bool(self.line_search))


@dataclass(frozen=True)
class StaticObstacleSettings:
    """Settings of the static-obstacle term (a map given to the planner; see ``docs/maps.md``).

    Each stage ``k`` gets ``rows_per_stage`` linearized half-spaces at the
    nominal position ``p̄_k``: the directions around ``p̄_k`` are split into
    ``rows_per_stage`` equal sectors, and in every sector the nearest occupied
    cell (among the ``neighbours`` nearest boundary cells within
    ``search_radius``) gives the row ``nᵀ p_k + σ_k ≥ nᵀ o + h(|nᵀe_u| + |nᵀe_v|)
    + robot_radius + margin``, which keeps the robot's disc off the whole cell
    square. The stage's rows share one slack ``σ_k ≥ 0`` penalized by
    ``slack_linear·σ + slack_quadratic·σ²``, far above the people's slack
    weights (:class:`CostWeights`), so that walls are never traded against people
    or comfort.

    Attributes
    ----------
    margin : float
        Clearance [m] kept beyond ``robot_radius``, ≥ 0.
    rows_per_stage : int
        Half-spaces per stage, in 1..16 (1: the nearest cell only, i.e. the
        distance field's linearization).
    search_radius : float
        [m], > 0: cells farther than this from ``p̄_k`` give no row.
    neighbours : int
        Candidate boundary cells per stage (the nearest ones), in 1..1024.
    slack_linear : float
        [1/m], > 0, and above ``weights.slack_linear``.
    slack_quadratic : float
        [1/m²], > 0.
    """

    margin: float = 0.02
    rows_per_stage: int = 4
    search_radius: float = 1.5
    neighbours: int = 32
    slack_linear: float = 1e5
    slack_quadratic: float = 1e3

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "margin", nonnegative("static_obstacles.margin", self.margin, MAX_LENGTH))
        set_(
            self,
            "rows_per_stage",
            positive_int("static_obstacles.rows_per_stage", self.rows_per_stage, 16),
        )
        set_(
            self,
            "search_radius",
            positive("static_obstacles.search_radius", self.search_radius, MAX_LENGTH),
        )
        set_(self, "neighbours", positive_int("static_obstacles.neighbours", self.neighbours, 1024))
        for name in ("slack_linear", "slack_quadratic"):
            set_(self, name, positive(f"static_obstacles.{name}", getattr(self, name), MAX_WEIGHT))


@dataclass(frozen=True)
class ComfortSettings:
    """Weights of the comfort and social cost terms (each off at weight 0; ``docs/maps.md``).

    * ``personal_space``: :class:`~sqpnav.terms.PersonalSpace`,
      ``w·Σ_kj exp(−‖p_k − μ_kj‖/σ)`` with ``σ = personal_space_sigma`` [m];
    * ``ttc``: :class:`~sqpnav.terms.TimeToCollision`, ``w·dt·Σ_kj (s_kj/g_kj)²``
      (closing speed over gap: the inverse time to contact), gaps floored at
      ``ttc_min_gap`` [m];
    * ``clearance``: :class:`~sqpnav.terms.SpatiotemporalClearance`,
      ``w·dt·Σ_k max(0, d_c − D(p_k, t_k))²`` with ``d_c = clearance_distance``
      [m] and ``D`` the gap to the map (when the planner has one) and the
      predicted people.

    All are costs on the people's predicted means (and the map), linearized at
    the nominal in the QP; they never relax a constraint.

    Attributes
    ----------
    personal_space : float
        ≥ 0 (dimensionless per stage and person).
    personal_space_sigma : float
        [m], > 0.
    ttc : float
        [s], ≥ 0.
    ttc_min_gap : float
        [m], > 0.
    clearance : float
        [1/(m²·s)], ≥ 0.
    clearance_distance : float
        [m], > 0.
    """

    personal_space: float = 0.0
    personal_space_sigma: float = 0.5
    ttc: float = 0.0
    ttc_min_gap: float = 0.05
    clearance: float = 0.0
    clearance_distance: float = 0.5

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("personal_space", "ttc", "clearance"):
            set_(self, name, nonnegative(f"comfort.{name}", getattr(self, name), MAX_WEIGHT))
        for name in ("personal_space_sigma", "ttc_min_gap", "clearance_distance"):
            set_(self, name, positive(f"comfort.{name}", getattr(self, name), MAX_LENGTH))


@dataclass(frozen=True)
class PlannerConfig:
    """Configuration of :class:`~sqpnav.planner.Planner`.

    Parameters
    ----------
    horizon : int
        Number of steps ``N``.
    dt : float
        Step length [s].
    robot_radius : float
        [m], added to every obstacle radius.
    delta : float
        Per-constraint collision risk in (0, 0.5] (``risk_allocation="per_constraint"``).
    v_bounds, w_bounds : (float, float)
        Bounds on linear [m/s] and angular [rad/s] velocity.
    a_max, alpha_max : float or None
        Linear [m/s²] and angular [rad/s²] acceleration limits, as bounds on
        ``|u_k − u_{k−1}|/dt``; ``None`` disables them.
    solver : str
        QP solver name: ``"piqp"`` (default: the fastest correct path measured
        on these QPs, ~13–16 interior-point iterations, a third of Clarabel's
        time), ``"clarabel"``, ``"osqp"``, ``"proxqp"`` or any sparse solver
        qpsolvers knows. OSQP needs hundreds to thousands of ADMM iterations at
        the default tolerance on these QPs; see ``docs/solvers.md``.
    solver_mode : {"auto", "session", "oneshot"}
        ``"session"`` keeps a warm-started solver workspace where a session
        backend exists; ``"oneshot"`` calls qpsolvers every time; ``"auto"``
        uses a session when available.
    max_iterations : int
        SQP iterations per plan; 1 is real-time iteration (RTI).
    tolerance : {"low", "default", "high"}
        Solver tolerance preset mapped to each solver's own options.
    weights : CostWeights
        Cost weights (see its docstring for the cost and the units).
    sqp : SQPSettings
        SQP iteration, line-search and multistart settings.
    risk_allocation, delta_total, risk_gamma, split_obstacles
        See :class:`~sqpnav.risk.RiskConfig`.
    mixture_strategy : {"envelope", "modes", "budget"}
        How mixture predictions are constrained.
    max_obstacles : int, optional
        Initial obstacle capacity of the QP pattern (grows by doubling when more
        obstacles are constrained), at most :data:`MAX_OBSTACLES` (64): unused
        slots cost as much QP size as used ones.
    prune_unreachable : bool
        Leave out of the QP the obstacles whose chance constraints hold at every
        position the robot can reach within the horizon (an exact test, see
        :meth:`sqpnav.sqp.ConstraintData.unreachable`); their margins are still
        reported.
    qp_time_limit : float, optional
        Time limit per QP solve [s], in (0, 3600], passed to the backends that take
        one (OSQP, Clarabel, SCS, HiGHS); a solve that reaches it is a failed solve
        (``time_limit``: next start, then the fallback). ``None`` (default): ``10·dt``,
        at least 0.5 s (see :attr:`qp_time_limit_s`). Every backend also gets an
        iteration cap (:data:`sqpnav.solvers.tolerances.ITERATION_CAPS`; PIQP and
        ProxQP take no time limit). This bounds each solve, not the whole plan: a
        plan runs several QPs (SQP iterations and multistarts); ``time_budget_ms``
        bounds the plan.
    time_budget_ms : float, "auto" or None
        Wall-time budget of one :meth:`~sqpnav.planner.Planner.plan` call [ms], in
        (0, 3.6e6]; ``"auto"`` (default): half of ``dt``; ``None``: no deadline.
        SQP iterations and multistart are anytime: work that no longer fits is
        skipped, the best verified plan found so far is returned (status
        ``deadline`` when it meets every chance constraint) and the QP solvers
        that take a time limit get the remaining time (see
        :mod:`sqpnav.planner.deadline` and :attr:`time_budget_s`).
    no_safe_plan : str
        What to do when no plan meets every chance constraint (status
        ``constraints_violated``): ``"keep"`` returns the QP's plan as it is;
        ``"least_risk"`` never executes it faster than ``slack_speed`` and
        picks the least-risk emergency manoeuvre (brake, slowed plan, yield,
        dodge, back off) by the rule of :mod:`sqpnav.planner.no_safe_plan`.
    slack_speed : float
        [m/s], ≥ 0: speed cap of the slowed plan, the yield and back-off
        manoeuvres under ``"least_risk"``.
    risk_discount : float
        In (0, 1]: per-stage discount of the least-risk rule.
    static_obstacles : StaticObstacleSettings
        The static-obstacle term's settings (used when the planner has a map:
        ``Planner(config, static_map=...)``).
    comfort : ComfortSettings
        Weights of the comfort terms (personal space, time to collision,
        spatiotemporal clearance); all off by default.

    Notes
    -----
    Every field is validated on construction: a bad value raises
    :class:`~sqpnav.errors.ConfigError` naming the field and the value
    (``delta must be in (0, 0.5], got 0.7``). Numbers may be given as numpy
    scalars and are stored as Python ``int`` / ``float``; booleans are not
    accepted where a number is expected, nor numbers where a flag is.
    """

    horizon: int = 25
    dt: float = 0.1
    robot_radius: float = 0.25
    delta: float = 0.01
    v_bounds: tuple[float, float] = (0.0, 1.2)
    w_bounds: tuple[float, float] = (-1.8, 1.8)
    a_max: float | None = 2.0
    alpha_max: float | None = 6.0
    solver: str = "piqp"
    solver_mode: Literal["auto", "session", "oneshot"] = "auto"
    max_iterations: int = 10
    tolerance: str = "default"
    weights: CostWeights = field(default_factory=CostWeights)
    sqp: SQPSettings = field(default_factory=SQPSettings)
    risk_allocation: str = "per_constraint"
    delta_total: float | None = None
    risk_gamma: float = 0.9
    split_obstacles: bool = False
    mixture_strategy: str = "envelope"
    max_obstacles: int | None = None
    prune_unreachable: bool = True
    qp_time_limit: float | None = None
    time_budget_ms: float | str | None = "auto"
    no_safe_plan: str = "keep"
    slack_speed: float = 0.3
    risk_discount: float = 0.9
    static_obstacles: StaticObstacleSettings = field(default_factory=StaticObstacleSettings)
    comfort: ComfortSettings = field(default_factory=ComfortSettings)

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # numbers are stored as Python int / float
        if self.no_safe_plan not in ("keep", "least_risk"):
            raise ConfigError(
                f"no_safe_plan must be 'keep' or 'least_risk', got {self.no_safe_plan!r}"
            )
        set_(self, "slack_speed", nonnegative("slack_speed", self.slack_speed))
        rd = self.risk_discount
        if isinstance(rd, bool) or not (isinstance(rd, (int, float)) and 0.0 < rd <= 1.0):
            raise ConfigError(f"risk_discount must be in (0, 1], got {rd!r}")
        set_(self, "horizon", positive_int("horizon", self.horizon, MAX_HORIZON))
        set_(self, "dt", positive("dt", self.dt, MAX_DT))
        set_(self, "robot_radius", nonnegative("robot_radius", self.robot_radius, MAX_LENGTH))
        set_(self, "v_bounds", bounds_pair("v_bounds", self.v_bounds, MAX_RATE))
        set_(self, "w_bounds", bounds_pair("w_bounds", self.w_bounds, MAX_RATE))
        for name in ("a_max", "alpha_max"):
            if getattr(self, name) is not None:
                set_(self, name, positive(name, getattr(self, name), MAX_RATE / self.dt))
        if not isinstance(self.solver, str) or not self.solver:
            raise ConfigError(f"solver must be a solver name, got {self.solver!r}")
        if self.solver_mode not in ("auto", "session", "oneshot"):
            raise ConfigError(
                f"solver_mode must be 'auto', 'session' or 'oneshot', got {self.solver_mode!r}"
            )
        set_(
            self,
            "max_iterations",
            positive_int("max_iterations", self.max_iterations, MAX_SQP_ITERATIONS),
        )
        if not isinstance(self.tolerance, str) or self.tolerance not in TOLERANCE_PRESETS:
            raise ConfigError(
                f"tolerance must be one of {TOLERANCE_PRESETS}, got {self.tolerance!r}"
            )
        if not isinstance(self.weights, CostWeights):
            raise ConfigError(f"weights must be a CostWeights, got {self.weights!r}")
        if not isinstance(self.sqp, SQPSettings):
            raise ConfigError(f"sqp must be an SQPSettings, got {self.sqp!r}")
        if not isinstance(self.mixture_strategy, str) or (
            self.mixture_strategy not in MIXTURE_STRATEGIES
        ):
            raise ConfigError(
                f"mixture_strategy must be one of {MIXTURE_STRATEGIES}, "
                f"got {self.mixture_strategy!r}"
            )
        if self.max_obstacles is not None:
            if isinstance(self.max_obstacles, bool) or self.max_obstacles != 0:
                try:
                    mo = positive_int("max_obstacles", self.max_obstacles, MAX_OBSTACLES)
                except ConfigError as exc:
                    if "must be <=" not in str(exc):
                        raise
                    raise ConfigError(
                        f"{exc}: every slot, used or not, adds horizon slack variables and "
                        "chance rows to every QP (500 made one plan take seconds); the "
                        "pattern grows by doubling when more obstacles are constrained"
                    ) from None
                set_(self, "max_obstacles", mo)
            else:
                set_(self, "max_obstacles", 0)
        set_(self, "prune_unreachable", flag("prune_unreachable", self.prune_unreachable))
        if self.qp_time_limit is not None:
            set_(
                self,
                "qp_time_limit",
                in_range(
                    "qp_time_limit", self.qp_time_limit, 0.0, 3600.0, low_open=True, high_open=False
                ),
            )
        if not isinstance(self.static_obstacles, StaticObstacleSettings):
            raise ConfigError(
                f"static_obstacles must be a StaticObstacleSettings, got {self.static_obstacles!r}"
            )
        if not isinstance(self.comfort, ComfortSettings):
            raise ConfigError(f"comfort must be a ComfortSettings, got {self.comfort!r}")
        if self.static_obstacles.slack_linear <= self.weights.slack_linear:
            raise ConfigError(
                "static_obstacles.slack_linear must exceed weights.slack_linear "
                f"({self.weights.slack_linear:g}) so that walls are never traded against "
                f"people, got {self.static_obstacles.slack_linear!r}"
            )
        if self.time_budget_ms is not None and self.time_budget_ms != "auto":
            if isinstance(self.time_budget_ms, str):
                raise ConfigError(
                    f"time_budget_ms must be a number [ms], 'auto' or None, "
                    f"got {self.time_budget_ms!r}"
                )
            set_(
                self,
                "time_budget_ms",
                in_range(
                    "time_budget_ms",
                    self.time_budget_ms,
                    0.0,
                    MAX_TIME_BUDGET_MS,
                    low_open=True,
                    high_open=False,
                ),
            )
        risk = self.risk  # validates the risk fields; store them as RiskConfig normalized them
        set_(self, "delta", risk.delta)
        set_(self, "delta_total", risk.delta_total)
        set_(self, "risk_gamma", risk.gamma)
        set_(self, "split_obstacles", risk.split_obstacles)

    @property
    def qp_time_limit_s(self) -> float:
        """The time limit per QP solve [s]: ``qp_time_limit``, or ``max(10·dt, 0.5)``."""
        if self.qp_time_limit is not None:
            return self.qp_time_limit
        return min(max(10.0 * self.dt, 0.5), 3600.0)

    @property
    def time_budget_s(self) -> float | None:
        """The wall-time budget of one plan [s].

        ``time_budget_ms / 1000``; ``dt / 2`` for ``"auto"``; ``None`` without a deadline.
        """
        if self.time_budget_ms is None:
            return None
        if self.time_budget_ms == "auto":
            return 0.5 * self.dt
        return float(self.time_budget_ms) * 1e-3

    @property
    def risk(self) -> RiskConfig:
        """The :class:`~sqpnav.risk.RiskConfig` these fields describe."""
        return RiskConfig(
            allocation=self.risk_allocation,  # type: ignore[arg-type]
            delta=self.delta,
            delta_total=self.delta_total,
            gamma=self.risk_gamma,
            split_obstacles=self.split_obstacles,
        )

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with ``changes`` applied (validated again).

        Raises :class:`~sqpnav.errors.ConfigError` for a name that is not a field.
        """
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ConfigError(
                f"unknown PlannerConfig field(s) {unknown}; valid fields: {sorted(names)}"
            )
        return replace(self, **changes)
