"""The dynamics-model protocol the planner is written against, and the limits it reads.

A model is the robot's discrete-time kinematics ``x_{k+1} = f(x_k, u_k)`` with
exact Jacobians and their fixed sparsity patterns, plus what the planner needs
to start and to fall back without knowing which robot it drives: the limits it
reads from a :class:`~sqpnav.config.PlannerConfig` (:class:`ModelLimits`), a
projection of controls onto them, a braking sequence and a pursuit rollout
toward way points. See ``docs/models.md`` for every model's equations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError

if TYPE_CHECKING:
    from sqpnav.config import PlannerConfig

__all__ = ["DynamicsModel", "ModelLimits", "check_model", "planned_speeds"]


@dataclass(frozen=True)
class ModelLimits:
    """Bounds of one model's controls and states, as the planner's QP uses them.

    Attributes
    ----------
    u_lower, u_upper : (nu,)
        Box bounds of every control ``u_k`` (``±inf``: unbounded).
    rate : (nu,)
        Largest ``|u_k − u_{k−1}|`` per step (``inf``: no limit); ``u_{−1}`` is
        the previously applied control.
    x_lower, x_upper : (nx,)
        Box bounds of the planned states ``x_1..x_N`` (``±inf`` for free states;
        finite for controls-like states such as ``v`` and ``ω`` of
        :class:`~sqpnav.models.AccelerationUnicycle`).
    polygon_normals : (r, nu)
        ``G`` of the extra linear control constraints ``G u_k ≤ h`` (e.g. the
        polygon inside the speed disc of :class:`~sqpnav.models.Holonomic`);
        ``(0, nu)`` when there are none.
    polygon_offsets : (r,)
        ``h``, every entry > 0 (the polygon contains ``u = 0``).
    """

    u_lower: FloatArray
    u_upper: FloatArray
    rate: FloatArray
    x_lower: FloatArray
    x_upper: FloatArray
    polygon_normals: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    polygon_offsets: FloatArray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        for name in ("u_lower", "u_upper", "rate", "x_lower", "x_upper"):
            arr: FloatArray = np.array(getattr(self, name), dtype=np.float64, copy=True).reshape(-1)
            if np.isnan(arr).any():
                raise ConfigError(f"limits.{name} must not contain NaN, got {arr}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        nu = self.u_lower.size
        g = np.array(self.polygon_normals, dtype=np.float64, copy=True).reshape(-1, nu)
        h = np.array(self.polygon_offsets, dtype=np.float64, copy=True).reshape(-1)
        if g.shape[0] != h.size or not np.all(np.isfinite(g)) or not np.all(h > 0):
            raise ConfigError(
                f"limits.polygon_normals (r, {nu}) and polygon_offsets (r,) > 0 must match, "
                f"got shapes {g.shape} and {h.shape}"
            )
        for arr in (g, h):
            arr.setflags(write=False)
        object.__setattr__(self, "polygon_normals", g)
        object.__setattr__(self, "polygon_offsets", h)
        if self.u_upper.size != nu or self.rate.size != nu:
            raise ConfigError(
                f"limits.u_upper and limits.rate must have {nu} entries like u_lower, "
                f"got {self.u_upper.size} and {self.rate.size}"
            )
        if self.x_upper.size != self.x_lower.size:
            raise ConfigError(
                f"limits.x_upper must have {self.x_lower.size} entries like x_lower, "
                f"got {self.x_upper.size}"
            )
        if np.any(self.u_lower > self.u_upper) or np.any(self.x_lower > self.x_upper):
            raise ConfigError("limits: every lower bound must be <= its upper bound")
        if np.any(self.rate < 0):
            raise ConfigError(f"limits.rate must be >= 0, got {self.rate}")

    @property
    def has_rate(self) -> bool:
        """Whether any control-rate limit is finite."""
        return bool(np.any(np.isfinite(self.rate)))

    @property
    def has_state_bounds(self) -> bool:
        """Whether any state bound is finite."""
        return bool(np.any(np.isfinite(self.x_lower)) or np.any(np.isfinite(self.x_upper)))

    @property
    def n_polygon(self) -> int:
        """Number of rows ``r`` of ``G u ≤ h`` per stage."""
        return int(self.polygon_offsets.size)

    def starts_outside(self, x0: FloatArray, integrators: tuple[tuple[int, int], ...]) -> bool:
        """Whether an integrator state of ``x0`` (nx,) lies outside its bounds."""
        return any(x0[i] < self.x_lower[i] or x0[i] > self.x_upper[i] for i, _ in integrators)

    def stage_state_bounds(
        self, x0: FloatArray, horizon: int, dt: float, integrators: tuple[tuple[int, int], ...]
    ) -> tuple[FloatArray, FloatArray]:
        """Bounds (N, nx) of ``x_1..x_N``, relaxed where ``x0`` lies outside them.

        For an integrator state ``x_i' = x_i + dt·u_j`` (``(i, j)`` in
        ``integrators``) that starts outside ``[x_lower_i, x_upper_i]``, stage
        ``k`` gets ``[min(lo, x0_i + k·dt·u_upper_j), max(hi, x0_i + k·dt·u_lower_j)]``:
        exactly what the control bounds can reach, so the QP stays feasible and
        the original bounds apply once they can be met.
        """
        n = self.x_lower.size
        lo = np.broadcast_to(self.x_lower, (horizon, n)).copy()
        hi = np.broadcast_to(self.x_upper, (horizon, n)).copy()
        k = np.arange(1, horizon + 1, dtype=np.float64)
        for i, j in integrators:
            with np.errstate(invalid="ignore"):
                if x0[i] > self.x_upper[i]:
                    reach = x0[i] + k * dt * self.u_lower[j]
                    hi[:, i] = np.maximum(self.x_upper[i], np.nan_to_num(reach, nan=-np.inf))
                if x0[i] < self.x_lower[i]:
                    reach = x0[i] + k * dt * self.u_upper[j]
                    lo[:, i] = np.minimum(self.x_lower[i], np.nan_to_num(reach, nan=np.inf))
        return lo, hi


@runtime_checkable
class DynamicsModel(Protocol):
    """A discrete-time robot model ``x_{k+1} = f(x_k, u_k)`` as the planner uses it.

    Implementations are vectorized over any leading axes and provide the exact
    Jacobians. The position is the first two state entries (``x[..., :2]``
    [m]); every model has ``nu = 2`` controls (the cost weights are pairs).

    Attributes
    ----------
    name : str
        Registry name (``sqpnav.models.MODELS``), e.g. ``"unicycle"``.
    nx, nu : int
        State and control dimensions.
    state_names, control_names : tuple of str
        Names of the entries, e.g. ``("px", "py", "theta")`` and ``("v", "omega")``.
    heading_index : int or None
        Index of the heading ``θ`` [rad] in the state (``None``: no heading,
        e.g. the holonomic model; the heading cost term is then absent).
    integrators : tuple of (int, int)
        ``(i, j)`` pairs with ``x_i' = x_i + dt·u_j``: the controls-like states
        (``v``, ``ω`` of the acceleration model), bounded by ``x_lower/x_upper``.
    """

    name: str
    nx: int
    nu: int
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    heading_index: int | None
    integrators: tuple[tuple[int, int], ...]

    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next states (..., nx) of states ``x`` (..., nx) under controls ``u`` (..., nu)."""
        ...

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """States (..., N+1, nx) from ``x0`` (..., nx) under ``controls`` (..., N, nu)."""
        ...

    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """``A = ∂f/∂x`` (..., nx, nx) and ``B = ∂f/∂u`` (..., nx, nu) at ``(x, u)``."""
        ...

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Entries ``(row, col)`` of ``A`` that can be nonzero (the fixed sparsity pattern)."""
        ...

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Entries ``(row, col)`` of ``B`` that can be nonzero."""
        ...

    def limits(self, config: PlannerConfig) -> ModelLimits:
        """The control, rate, state and polygon limits this model reads from ``config``."""
        ...

    def project(
        self,
        x0: FloatArray,
        controls: FloatArray,
        previous_control: FloatArray,
        dt: float,
        limits: ModelLimits,
    ) -> FloatArray:
        """Controls (N, nu) moved into the limits, stage by stage from ``previous_control``."""
        ...

    def brake(
        self,
        x0: FloatArray,
        previous_control: FloatArray,
        dt: float,
        horizon: int,
        limits: ModelLimits,
    ) -> FloatArray:
        """Controls (N, nu) that bring the robot to rest as fast as the limits allow."""
        ...

    def steer(
        self,
        x0: FloatArray,
        targets: list[FloatArray],
        speed: float,
        previous_control: FloatArray,
        dt: float,
        horizon: int,
        limits: ModelLimits,
    ) -> FloatArray:
        """Controls (N, nu) of a pursuit rollout through the way points ``targets`` (each (2,)).

        At most ``speed`` [m/s]; a way point counts as passed within 0.3 m.
        """
        ...


def check_model(model: object, config: PlannerConfig) -> ModelLimits:
    """Check that ``model`` is a :class:`DynamicsModel` that fits ``config``; return its limits.

    Raises
    ------
    ConfigError
        ``model`` lacks a protocol member, its dimensions are not what the planner
        needs (``nu = 2`` for the pair-valued cost weights, ``nx ≥ 2`` with the
        position first, a ``heading_index`` inside the state), its sparsity
        patterns point outside ``A`` / ``B``, or its limits have the wrong sizes.
    """
    if not isinstance(model, DynamicsModel):
        missing = [
            m
            for m in (
                "name",
                "nx",
                "nu",
                "state_names",
                "control_names",
                "heading_index",
                "integrators",
                "step",
                "rollout",
                "jacobians",
                "a_pattern",
                "b_pattern",
                "limits",
                "project",
                "brake",
                "steer",
            )
            if not hasattr(model, m)
        ]
        raise ConfigError(
            f"model must be a DynamicsModel (sqpnav.models), got {type(model).__name__}"
            + (f" without {', '.join(missing)}" if missing else "")
        )
    nx, nu = model.nx, model.nu
    if not isinstance(nx, int) or isinstance(nx, bool) or nx < 2:
        raise ConfigError(f"model.nx must be an integer >= 2 (position first), got {nx!r}")
    if nu != 2 or isinstance(nu, bool):
        raise ConfigError(
            f"model.nu must be 2 to fit the config's pair-valued weights and limits, got {nu!r}"
        )
    h = model.heading_index
    if h is not None and (not isinstance(h, int) or not 2 <= h < nx):
        raise ConfigError(f"model.heading_index must be None or in [2, {nx}), got {h!r}")
    for what, pat, cols in (
        ("a_pattern", model.a_pattern(), nx),
        ("b_pattern", model.b_pattern(), nu),
    ):
        arr = np.array(pat, dtype=np.int64).reshape(-1, 2)
        if arr.size and (arr.min() < 0 or arr[:, 0].max() >= nx or arr[:, 1].max() >= cols):
            raise ConfigError(f"model.{what} has entries outside ({nx}, {cols}): {pat!r}")
    lim = model.limits(config)
    if not isinstance(lim, ModelLimits):
        raise ConfigError(f"model.limits must return a ModelLimits, got {type(lim).__name__}")
    if lim.u_lower.size != nu or lim.x_lower.size != nx:
        raise ConfigError(
            f"model.limits sizes ({lim.u_lower.size} controls, {lim.x_lower.size} states) "
            f"do not fit the model ({nu}, {nx})"
        )
    for i, j in model.integrators:
        if not (0 <= i < nx and 0 <= j < nu):
            raise ConfigError(f"model.integrators has ({i}, {j}) outside ({nx}, {nu})")
    return lim


def planned_speeds(model: DynamicsModel, states: FloatArray, controls: FloatArray) -> FloatArray:
    """The speed [m/s] (N,) driven during each step of a plan.

    ``|x_{k+1}[i]|`` of the first integrator state (the acceleration model's
    ``v``), else ``‖u_k‖`` for a model without a heading (holonomic), else
    ``|u_k[0]|`` (the velocity unicycles' ``v``).
    """
    if model.integrators:
        return np.asarray(np.abs(states[..., 1:, model.integrators[0][0]]))
    if model.heading_index is None:
        return np.asarray(np.linalg.norm(controls, axis=-1))
    return np.asarray(np.abs(controls[..., 0]))
