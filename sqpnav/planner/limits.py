"""The robot's control limits as the planner enforces them outside the QP.

:class:`ControlLimits` holds the bounds and the per-step rate limits of the
configuration and projects control sequences onto them (for initial nominals,
the braking fallback, a measured previous control, and every returned plan:
see :mod:`sqpnav.planner.commands`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sqpnav.config import PlannerConfig

__all__ = ["ControlLimits"]


@dataclass(frozen=True)
class ControlLimits:
    """Control bounds and per-step rate limits.

    Attributes
    ----------
    lower, upper : (2,)
        ``[v, ω]`` bounds [m/s, rad/s].
    rate : (2,)
        Largest ``|u_k − u_{k−1}|`` per control step [m/s, rad/s] (``inf``: none).
    """

    lower: np.ndarray
    upper: np.ndarray
    rate: np.ndarray

    @classmethod
    def from_config(cls, config: PlannerConfig) -> ControlLimits:
        """The limits of ``config`` (``a_max``, ``alpha_max`` times ``dt`` per step)."""
        rate = np.array(
            [
                config.a_max * config.dt if config.a_max is not None else np.inf,
                config.alpha_max * config.dt if config.alpha_max is not None else np.inf,
            ]
        )
        return cls(
            np.array([config.v_bounds[0], config.w_bounds[0]]),
            np.array([config.v_bounds[1], config.w_bounds[1]]),
            rate,
        )

    @property
    def has_rate_limit(self) -> bool:
        """Whether any rate limit is finite (the QP then has rate rows)."""
        return bool(np.any(np.isfinite(self.rate)))

    def clip(self, control: np.ndarray) -> np.ndarray:
        """``control`` (2,) clipped to the bounds."""
        return np.clip(control, self.lower, self.upper)

    def reachable(self, previous_control: np.ndarray) -> np.ndarray:
        """``u_{−1}`` (2,) clipped to ``[lower − rate, upper + rate]``.

        Those are the previous controls from which one rate-limited step reaches
        the bounds. A measured control slightly outside the command limits (v =
        1.41 m/s with v_max = 1.2 m/s and a_max·dt = 0.2 m/s, or v = −0.3 m/s with
        v_min = 0) would otherwise leave no first control that meets both the
        bounds and the rate limit, and every QP would be infeasible. Planning from
        the clipped value asks for the largest change the rate limit allows (here
        v_0 = 1.2, resp. 0); inside that range the control is unchanged.
        """
        return np.clip(previous_control, self.lower - self.rate, self.upper + self.rate)

    def project(self, controls: np.ndarray, previous_control: np.ndarray) -> np.ndarray:
        """Controls (N, 2) clipped to the rate limits and bounds, in order from ``u_{−1}``."""
        out = np.empty_like(controls)
        last = previous_control
        for k in range(controls.shape[0]):
            u = np.clip(controls[k], last - self.rate, last + self.rate)
            last = out[k] = np.clip(u, self.lower, self.upper)
        return out

    def within(self, controls: np.ndarray, previous_control: np.ndarray) -> bool:
        """Whether finite float64 controls (N, 2) already lie within the limits.

        Within the bounds, and each ``u_k`` within ``[u_{k−1} − rate, u_{k−1} + rate]``
        evaluated in float64 exactly as :meth:`project` clips (so a projected
        plan passes). Where ``u_{−1}``'s window misses the bounds (a measured
        control outside them), :meth:`project` gives the bound nearest to the
        window, and ``u_0`` is checked against the bounds only.
        """
        if controls.dtype != np.float64:
            return False
        # NaN fails every comparison; the bounds are finite
        if not ((controls >= self.lower) & (controls <= self.upper)).all():
            return False
        prev = np.concatenate([previous_control[None], controls[:-1]])
        ok = (controls >= prev - self.rate) & (controls <= prev + self.rate)
        if ok.all():
            return True
        low, high = previous_control - self.rate, previous_control + self.rate
        ok[0] |= (low > self.upper) | (high < self.lower)  # u_{−1}'s window misses the bounds
        return bool(ok.all())

    def brake(self, horizon: int, previous_control: np.ndarray) -> np.ndarray:
        """Controls (N, 2) that slow to the smallest non-negative speed and stop turning."""
        target = np.zeros((horizon, 2)) + np.array([max(float(self.lower[0]), 0.0), 0.0])
        return self.project(target, previous_control)
