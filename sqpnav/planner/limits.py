"""The robot model's limits as the planner enforces them outside the QP.

:class:`ControlLimits` holds the planner's model, the
:class:`~sqpnav.models.ModelLimits` it reads from the configuration and the
step, and hands out control sequences inside them through the model
(:meth:`~sqpnav.models.DynamicsModel.project`, ``brake``, ``steer``): for
initial nominals, the braking fallback and a measured previous control.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from sqpnav import kernels
from sqpnav.config import PlannerConfig
from sqpnav.kernels import plain
from sqpnav.kernels.limits import within_box_rate
from sqpnav.models.base import DynamicsModel, ModelLimits, check_model

__all__ = ["ControlLimits"]


@dataclass(frozen=True)
class ControlLimits:
    """A model's control bounds, rate limits, state bounds and polygon rows.

    Attributes
    ----------
    model : DynamicsModel
    limits : ModelLimits
        What ``model.limits(config)`` returned.
    dt : float
        Control step [s].
    speed : float
        Top speed of the pursuit rollouts [m/s] (``config.v_bounds[1]``).
    """

    model: DynamicsModel
    limits: ModelLimits
    dt: float
    speed: float

    @classmethod
    def from_model(cls, model: DynamicsModel, config: PlannerConfig) -> ControlLimits:
        """The limits ``model`` reads from ``config`` (see :func:`~sqpnav.models.check_model`)."""
        return cls(model, check_model(model, config), config.dt, config.v_bounds[1])

    @property
    def lower(self) -> np.ndarray:
        """Control lower bounds (nu,)."""
        return self.limits.u_lower

    @property
    def upper(self) -> np.ndarray:
        """Control upper bounds (nu,)."""
        return self.limits.u_upper

    @property
    def rate(self) -> np.ndarray:
        """Largest ``|u_k − u_{k−1}|`` per control step (nu,) (``inf``: none)."""
        return self.limits.rate

    @property
    def has_rate_limit(self) -> bool:
        """Whether any rate limit is finite (the QP then has rate rows)."""
        return self.limits.has_rate

    def clip(self, control: np.ndarray) -> np.ndarray:
        """``control`` (nu,) clipped to the box bounds."""
        return np.clip(control, self.lower, self.upper)

    def reachable(self, previous_control: np.ndarray) -> np.ndarray:
        """``u_{−1}`` (nu,) clipped to ``[lower − rate, upper + rate]``.

        Those are the previous controls from which one rate-limited step reaches
        the bounds. A measured control slightly outside the command limits (v =
        1.41 m/s with v_max = 1.2 m/s and a_max·dt = 0.2 m/s, or v = −0.3 m/s with
        v_min = 0) would otherwise leave no first control that meets both the
        bounds and the rate limit, and every QP would be infeasible. Planning from
        the clipped value asks for the largest change the rate limit allows (here
        v_0 = 1.2, resp. 0); inside that range the control is unchanged.
        """
        low, high = self._reachable_window
        # np.clip's value for finite controls (the request's are), without its dispatch
        return np.minimum(np.maximum(previous_control, low), high)

    @cached_property
    def _reachable_window(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower − rate, upper + rate)`` (nu,) each: the limits are fixed, computed once."""
        return self.lower - self.rate, self.upper + self.rate

    def project(
        self, controls: np.ndarray, previous_control: np.ndarray, x0: np.ndarray
    ) -> np.ndarray:
        """Controls (N, nu) moved into the limits stage by stage from ``u_{−1}``, from ``x0``."""
        return self.model.project(x0, controls, previous_control, self.dt, self.limits)

    def within(
        self, controls: np.ndarray, previous_control: np.ndarray, x0: np.ndarray | None = None
    ) -> bool:
        """Whether finite float64 controls (N, nu) already lie within the limits.

        Within the box, the polygon rows and each ``u_k`` within ``[u_{k−1} − rate,
        u_{k−1} + rate]`` evaluated in float64 exactly as the projection clips;
        where ``u_{−1}``'s window misses the box (a measured control outside it),
        ``u_0`` must be the bound nearest to ``u_{−1}``, exactly, as the projection
        makes it (the QP's window around the clipped ``u_{−1}`` can end one ulp
        inside the box). For a model with velocity
        states and a given ``x0``, the rolled-out states must meet their
        (relaxed) bounds too.
        """
        lim = self.limits
        if controls.dtype != np.float64:
            return False
        if kernels.ENABLED and controls.ndim == 2:  # the box and rate tests, compiled
            if not within_box_rate(
                plain(controls),
                plain(previous_control),
                plain(lim.u_lower),
                plain(lim.u_upper),
                plain(lim.rate),
            ):
                return False
        elif not self._within_box_rate(controls, previous_control):
            return False
        if lim.n_polygon and not (controls @ lim.polygon_normals.T <= lim.polygon_offsets).all():
            return False
        if x0 is not None and self.model.integrators:
            X = self.model.rollout(x0, controls, self.dt)
            lo, hi = lim.stage_state_bounds(x0, controls.shape[0], self.dt, self.model.integrators)
            return bool(((X[1:] >= lo) & (X[1:] <= hi)).all())
        return True

    def _within_box_rate(self, controls: np.ndarray, previous_control: np.ndarray) -> bool:
        """The box and rate part of :meth:`within` in numpy (the compiled one's reference)."""
        lim = self.limits
        if not ((controls >= lim.u_lower) & (controls <= lim.u_upper)).all():
            return False
        prev = np.concatenate([previous_control[None], controls[:-1]])
        ok = (controls >= prev - lim.rate) & (controls <= prev + lim.rate)
        if not ok.all():
            low, high = previous_control - lim.rate, previous_control + lim.rate
            above, below = low > lim.u_upper, high < lim.u_lower
            u0 = controls[0]
            ok[0] |= (above & (u0 == lim.u_upper)) | (below & (u0 == lim.u_lower))
            if not ok.all():
                return False
        return True

    def brake(self, horizon: int, previous_control: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Controls (N, nu) that bring the robot to rest as fast as the limits allow."""
        return self.model.brake(x0, previous_control, self.dt, horizon, self.limits)

    def steer(
        self,
        x0: np.ndarray,
        targets: list[np.ndarray],
        previous_control: np.ndarray,
        speed: float,
        horizon: int,
    ) -> np.ndarray:
        """Controls (N, nu) of the model's pursuit rollout through ``targets`` at ``speed``."""
        return self.model.steer(x0, targets, speed, previous_control, self.dt, horizon, self.limits)
