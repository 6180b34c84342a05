"""Holonomic robot: world-frame velocity inputs under a speed limit (CrowdNav's holonomic robot)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from sqpnav._validation import FloatArray, positive_int
from sqpnav.errors import ConfigError
from sqpnav.models._velocity import clip_sequence, next_waypoint
from sqpnav.models.base import ModelLimits

if TYPE_CHECKING:
    from sqpnav.config import PlannerConfig

__all__ = ["Holonomic", "speed_polygon"]


def speed_polygon(speed: float, sides: int) -> tuple[FloatArray, FloatArray]:
    """The regular ``sides``-gon inscribed in the disc ``‖u‖ ≤ speed``, as ``G u ≤ h``.

    Vertices at angles ``2πi/sides`` on the circle (so the axis directions keep
    the full speed); edge ``i`` has the outward normal at angle
    ``2π(i + ½)/sides`` and lies ``speed·cos(π/sides)`` from the origin: every
    velocity the rows allow has ``‖u‖ ≤ speed``, and every ``‖u‖ ≤
    speed·cos(π/sides)`` is allowed (16 sides: 98.1 %).

    Returns
    -------
    G : (sides, 2)
    h : (sides,) [m/s]
    """
    ang = 2.0 * np.pi * (np.arange(sides) + 0.5) / sides
    G = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    h = np.full(sides, speed * math.cos(math.pi / sides))
    return G, h


def _into_polygon(u: FloatArray, limits: ModelLimits) -> FloatArray:
    """``u`` (2,) scaled toward 0 until ``G u ≤ h`` (the polygon contains the origin)."""
    if limits.n_polygon == 0:
        return u
    t = float(np.max(limits.polygon_normals @ u / limits.polygon_offsets))
    return u / t if t > 1.0 else u


class Holonomic:
    """Holonomic robot ``x = [px, py]`` [m], ``u = [vx, vy]`` [m/s] (world frame).

    ``f(x, u) = x + dt·u``: CrowdNav's holonomic robot (``ActionXY``) moves
    ``dt·(vx, vy)``. Limits read from :class:`~sqpnav.config.PlannerConfig`: the
    speed limit ``‖u‖ ≤ v_bounds[1]`` (> 0), which the QP needs as linear rows:
    the inscribed regular ``sides``-gon of :func:`speed_polygon` (an inner
    approximation, so every planned velocity meets the limit), plus the box
    ``|vx|, |vy| ≤ v_bounds[1]``; ``|Δvx|, |Δvy| ≤ a_max·dt`` per step. There is
    no heading (``heading_index = None``: no heading cost), so the planner
    takes the state ``[px, py]``. Registry name ``"holonomic"``.

    Parameters
    ----------
    sides : int
        Sides of the speed polygon (>= 4; default 16).
    """

    name = "holonomic"
    nx = 2
    nu = 2
    state_names: tuple[str, ...] = ("px", "py")
    control_names: tuple[str, ...] = ("vx", "vy")
    heading_index: int | None = None
    integrators: tuple[tuple[int, int], ...] = ()

    def __init__(self, sides: int = 16) -> None:
        self.sides = positive_int("sides", sides)
        if self.sides < 4:
            raise ConfigError(f"sides must be >= 4, got {sides!r}")

    def __repr__(self) -> str:
        return f"Holonomic(sides={self.sides})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Holonomic) and other.sides == self.sides

    def __hash__(self) -> int:
        return hash((Holonomic, self.sides))

    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next positions (..., 2) for positions (..., 2) and velocities (..., 2)."""
        return np.asarray(np.asarray(x, dtype=np.float64) + dt * np.asarray(u, dtype=np.float64))

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """Positions (..., N+1, 2) from ``x0`` (..., 2) under velocities (..., N, 2)."""
        x0 = np.asarray(x0, dtype=np.float64)
        u = np.asarray(controls, dtype=np.float64)
        lead = np.broadcast_shapes(x0.shape[:-1], u.shape[:-2])
        n = u.shape[-2]
        out = np.empty((*lead, n + 1, 2))
        out[..., 0, :] = x0[..., None, :][..., 0, :]
        out[..., 1:, :] = x0[..., None, :] + dt * np.cumsum(u, axis=-2)
        return out

    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """``A = I`` (..., 2, 2) and ``B = dt·I`` (..., 2, 2)."""
        lead = np.broadcast_shapes(np.shape(x)[:-1], np.shape(u)[:-1])
        A = np.broadcast_to(np.eye(2), (*lead, 2, 2)).copy()
        B = np.broadcast_to(dt * np.eye(2), (*lead, 2, 2)).copy()
        return A, B

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``A``."""
        return ((0, 0), (1, 1))

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``B``."""
        return ((0, 0), (1, 1))

    def limits(self, config: PlannerConfig) -> ModelLimits:
        """Speed polygon and box from ``v_bounds[1]``, rate limits from ``a_max``."""
        speed = config.v_bounds[1]
        if not speed > 0:
            raise ConfigError(
                f"v_bounds[1] is the holonomic speed limit and must be > 0, got {speed!r}"
            )
        G, h = speed_polygon(speed, self.sides)
        rate = config.a_max * config.dt if config.a_max is not None else np.inf
        return ModelLimits(
            u_lower=np.full(2, -speed),
            u_upper=np.full(2, speed),
            rate=np.full(2, rate),
            x_lower=np.full(2, -np.inf),
            x_upper=np.full(2, np.inf),
            polygon_normals=G,
            polygon_offsets=h,
        )

    def project(
        self,
        x0: FloatArray,
        controls: FloatArray,
        previous_control: FloatArray,
        dt: float,
        limits: ModelLimits,
    ) -> FloatArray:
        """Velocities (N, 2): rate limits from the last one, the box, then scaled into the polygon.

        Scaling toward 0 keeps a velocity inside the box and, from a previous
        velocity inside the polygon, never breaks a rate limit that the
        unscaled velocity met only when the polygon bound is active; the
        speed limit has priority.
        """
        out = clip_sequence(controls, previous_control, limits)
        for k in range(out.shape[0]):
            out[k] = _into_polygon(out[k], limits)
        return out

    def brake(
        self,
        x0: FloatArray,
        previous_control: FloatArray,
        dt: float,
        horizon: int,
        limits: ModelLimits,
    ) -> FloatArray:
        """Each velocity component shrinks toward 0 by its rate limit per step.

        The polygon is symmetric about both axes, so shrinking components keeps
        a velocity inside it.
        """
        out = np.empty((horizon, 2))
        last = _into_polygon(np.clip(previous_control, limits.u_lower, limits.u_upper), limits)
        for k in range(horizon):
            last = out[k] = np.sign(last) * np.maximum(np.abs(last) - limits.rate, 0.0)
        return out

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
        """Velocities (N, 2) straight at each way point in turn, at most ``speed`` [m/s].

        Capped so as not to overshoot the way point in one step, then the rate
        limits, the box and the polygon.
        """
        px, py = float(x0[0]), float(x0[1])
        last = np.asarray(previous_control, dtype=np.float64)
        pts = [(float(t[0]), float(t[1])) for t in targets]
        out = np.empty((horizon, 2))
        ti = 0
        for k in range(horizon):
            ti = next_waypoint(pts, ti, px, py)
            dx, dy = pts[ti][0] - px, pts[ti][1] - py
            dist = math.hypot(dx, dy)
            sp = min(speed, dist / dt)
            want = np.array([dx, dy]) * (sp / dist) if dist > 1e-12 else np.zeros(2)
            u = np.clip(want, last - limits.rate, last + limits.rate)
            u = _into_polygon(np.clip(u, limits.u_lower, limits.u_upper), limits)
            last = out[k] = u
            px += dt * float(u[0])
            py += dt * float(u[1])
        return out
