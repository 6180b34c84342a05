"""Frozen, validated configuration of the planner.

Every field is checked on construction; a bad value raises
:class:`~sqpnav.errors.ConfigError` naming the field and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

from sqpnav._validation import bounds_pair, nonnegative, positive, positive_int
from sqpnav.errors import ConfigError
from sqpnav.risk.allocation import RiskConfig

__all__ = [
    "MIXTURE_STRATEGIES",
    "TOLERANCE_PRESETS",
    "CostWeights",
    "PlannerConfig",
    "SQPSettings",
]

#: names of the solver tolerance presets (see :mod:`sqpnav.solvers.tolerances`)
TOLERANCE_PRESETS: tuple[str, ...] = ("low", "default", "high")
#: how :class:`~sqpnav.prediction.MixturePrediction` inputs are turned into constraints
MIXTURE_STRATEGIES: tuple[str, ...] = ("envelope", "modes", "budget")


@dataclass(frozen=True)
class CostWeights:
    """Weights of the QP cost (all ≥ 0).

        The cost of a plan ``(x_1..x_N, u_0..u_{N−1}, σ)`` is::

            Σ_{k=1..N} position·‖p_k − r_k‖² + terminal·‖p_N − g‖²
            + Σ_k (control[0]·v_k² + control[1]·ω_k²)
            + Σ_k (rate[0]·(v_k − v_{k−1})² + rate[1]·(ω_k − ω_{k−1})²)
            + Σ_kj (slack_linear·σ_kj + slack_quadratic·σ_kj²)
            + Σ_{k=1..N} heading·(θ_k − θ_ref)²

    with ``θ_ref`` the direction from the current position to the goal (unwrapped
    next to the current heading): it keeps a waiting robot facing its goal.
        with ``r_k`` the reference (the goal when none is given) and ``u_{−1}`` the
        previously applied control. ``slack_linear`` is the exact-penalty weight:
        it must exceed the constraint multipliers for the slack to vanish
        whenever the chance constraints can be met.
    """

    position: float = 1.0  # [1/m²]
    terminal: float = 5.0  # [1/m²]
    control: tuple[float, float] = (0.05, 0.05)  # [s²/m², s²/rad²]
    rate: tuple[float, float] = (0.2, 0.05)
    slack_linear: float = 1e3  # [1/m]
    slack_quadratic: float = 10.0  # [1/m²]
    heading: float = 0.05  # [1/rad²]

    def __post_init__(self) -> None:
        nonnegative("weights.position", self.position)
        nonnegative("weights.terminal", self.terminal)
        nonnegative("weights.heading", self.heading)
        for name in ("control", "rate"):
            pair = getattr(self, name)
            if len(pair) != 2:
                raise ConfigError(f"weights.{name} must be a pair, got {pair!r}")
            for v in pair:
                nonnegative(f"weights.{name}", v)
            object.__setattr__(self, name, (float(pair[0]), float(pair[1])))
        positive("weights.slack_linear", self.slack_linear)
        positive("weights.slack_quadratic", self.slack_quadratic)


@dataclass(frozen=True)
class SQPSettings:
    """SQP iteration and globalization settings.

    Globalization is a backtracking line search on the control step with the
    exact-penalty merit function ``φ = J + slack_linear · Σ max(0, −c_kj)``
    (``c_kj`` the nonlinear chance-constraint margin), evaluated on the
    nonlinear rollout. The iteration stops when the predicted merit decrease
    is below ``tolerance·(1 + |φ|)`` or the step is below ``step_tolerance``.

    ``line_search``: ``None`` (default) backtracks on every iteration except
    in real-time iteration (``max_iterations=1``), which takes the full QP
    step; ``True``/``False`` force it on or off.

    ``multistart``: when the plan violates a chance constraint, the planner
    also runs SQP from the stop / pass-left / pass-right nominals. In
    real-time iteration (``max_iterations=1``) it does so only when SQP has
    converged or the violation exceeds ``multistart_margin`` [m]; smaller
    violations are left to the next steps' iterations.

    ``restart_speed`` [m/s]: a warm-started plan whose speeds all stay below
    this (or whose QP failed) is compared with the goal rollout, and SQP
    restarts from the rollout when that alone has a lower merit. Linearized at
    ``v = 0`` a turn has no first-order effect on the position, so a plan at
    rest can stall facing away from its goal; a plan under way cannot, and
    skips the check (one rollout and one merit evaluation per step).

    ``constraint_backoff`` [m] tightens every QP chance row, so that solver
    tolerances (~1e-5) and the last linearization error do not leave the
    returned margins a hair below zero; the reported margins are exact.
    """

    tolerance: float = 1e-4
    step_tolerance: float = 1e-4  # [m/s, rad/s] max-norm of the control step
    armijo: float = 1e-4
    backtracking: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125, 0.0625)
    multistart: bool = True
    line_search: bool | None = None  # None: on, except in real-time iteration
    multistart_margin: float = 0.05  # [m] see below
    margin_tolerance: float = 1e-6  # [m] margins above −this count as satisfied
    constraint_backoff: float = 1e-3  # [m] QP chance rows tightened by this
    restart_speed: float = 0.1  # [m/s] see below

    def __post_init__(self) -> None:
        positive("sqp.tolerance", self.tolerance)
        positive("sqp.step_tolerance", self.step_tolerance)
        positive("sqp.armijo", self.armijo)
        steps = tuple(float(a) for a in self.backtracking)
        if not steps or any(not 0.0 < a <= 1.0 for a in steps):
            raise ConfigError(f"sqp.backtracking must be step sizes in (0, 1], got {steps!r}")
        object.__setattr__(self, "backtracking", steps)
        nonnegative("sqp.margin_tolerance", self.margin_tolerance)
        nonnegative("sqp.constraint_backoff", self.constraint_backoff)
        nonnegative("sqp.multistart_margin", self.multistart_margin)
        nonnegative("sqp.restart_speed", self.restart_speed)
        if self.line_search not in (None, True, False):
            raise ConfigError(
                f"sqp.line_search must be None, True or False, got {self.line_search!r}"
            )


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
        on these QPs, ~13–16 interior-point iterations, about half Clarabel's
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
    sqp : SQPSettings
    risk_allocation, delta_total, risk_gamma, split_obstacles
        See :class:`~sqpnav.risk.RiskConfig`.
    mixture_strategy : {"envelope", "modes", "budget"}
        How mixture predictions are constrained.
    max_obstacles : int, optional
        Initial obstacle capacity of the QP pattern (grows by doubling).
    prune_unreachable : bool
        Leave out of the QP the obstacles whose chance constraints hold at every
        position the robot can reach within the horizon (an exact test, see
        :meth:`sqpnav.sqp.ConstraintData.unreachable`); their margins are still
        reported.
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

    def __post_init__(self) -> None:
        positive_int("horizon", self.horizon)
        positive("dt", self.dt)
        nonnegative("robot_radius", self.robot_radius)
        object.__setattr__(self, "v_bounds", bounds_pair("v_bounds", self.v_bounds))
        object.__setattr__(self, "w_bounds", bounds_pair("w_bounds", self.w_bounds))
        for name in ("a_max", "alpha_max"):
            if getattr(self, name) is not None:
                positive(name, getattr(self, name))
        if not isinstance(self.solver, str) or not self.solver:
            raise ConfigError(f"solver must be a solver name, got {self.solver!r}")
        if self.solver_mode not in ("auto", "session", "oneshot"):
            raise ConfigError(
                f"solver_mode must be 'auto', 'session' or 'oneshot', got {self.solver_mode!r}"
            )
        positive_int("max_iterations", self.max_iterations)
        if self.tolerance not in TOLERANCE_PRESETS:
            raise ConfigError(
                f"tolerance must be one of {TOLERANCE_PRESETS}, got {self.tolerance!r}"
            )
        if not isinstance(self.weights, CostWeights):
            raise ConfigError(f"weights must be a CostWeights, got {self.weights!r}")
        if not isinstance(self.sqp, SQPSettings):
            raise ConfigError(f"sqp must be an SQPSettings, got {self.sqp!r}")
        if self.mixture_strategy not in MIXTURE_STRATEGIES:
            raise ConfigError(
                f"mixture_strategy must be one of {MIXTURE_STRATEGIES}, "
                f"got {self.mixture_strategy!r}"
            )
        if self.max_obstacles is not None and self.max_obstacles != 0:
            positive_int("max_obstacles", self.max_obstacles)
        self.risk  # validates the risk fields  # noqa: B018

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
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)
