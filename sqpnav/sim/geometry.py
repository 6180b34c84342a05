"""Vectorized planar geometry for the simulator: swept distances and segments."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import FloatArray

__all__ = ["point_to_segment_distance", "segment_segment_distance", "swept_clearance"]


def point_to_segment_distance(point: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance from ``point`` to the segment ``[a, b]`` (broadcasting over leading axes).

    Parameters
    ----------
    point, a, b : array, shape (..., 2)
        Query point and segment end points [m]. A zero-length segment
        (``a == b``) is the point ``a``.

    Returns
    -------
    ndarray, shape (...)
        Euclidean distance [m].
    """
    p = np.asarray(point, dtype=np.float64)
    a_ = np.asarray(a, dtype=np.float64)
    b_ = np.asarray(b, dtype=np.float64)
    d = b_ - a_
    dd = np.sum(d * d, axis=-1)
    safe = np.where(dd > 0.0, dd, 1.0)
    u = np.where(dd > 0.0, np.sum((p - a_) * d, axis=-1) / safe, 0.0)
    u = np.clip(u, 0.0, 1.0)
    closest = a_ + u[..., None] * d
    diff = closest - p
    return np.asarray(np.sqrt(np.sum(diff * diff, axis=-1)))


def swept_clearance(
    relative_position: ArrayLike,
    relative_velocity: ArrayLike,
    dt: float,
    radii_sum: ArrayLike,
) -> FloatArray:
    """CrowdNav's collision clearance over one step, before moving.

    The other agent's position relative to the robot moves along the segment
    from ``r`` to ``r + v_rel·dt``; the clearance is the distance of that
    segment from the origin minus the sum of both radii. A negative value is a
    collision.

    Parameters
    ----------
    relative_position : array, shape (M, 2)
        ``p_other − p_robot`` at the start of the step [m].
    relative_velocity : array, shape (M, 2)
        ``v_other − v_robot`` over the step [m/s].
    dt : float
        Step length [s].
    radii_sum : array, shape (M,)
        ``r_other + r_robot`` [m].

    Returns
    -------
    ndarray, shape (M,)
        Surface clearance [m] (negative = overlap during the step).
    """
    r = np.asarray(relative_position, dtype=np.float64)
    e = r + np.asarray(relative_velocity, dtype=np.float64) * dt
    return point_to_segment_distance(np.zeros_like(r), r, e) - np.asarray(radii_sum)


def segment_segment_distance(
    p0: ArrayLike, p1: ArrayLike, q0: ArrayLike, q1: ArrayLike
) -> FloatArray:
    """Minimum distance between segments ``[p0, p1]`` and ``[q0, q1]`` (broadcasting).

    Parameters
    ----------
    p0, p1, q0, q1 : array, shape (..., 2)
        Segment end points [m].

    Returns
    -------
    ndarray, shape (...)
        Distance [m]; zero when the segments intersect.
    """
    p0_ = np.asarray(p0, dtype=np.float64)
    p1_ = np.asarray(p1, dtype=np.float64)
    q0_ = np.asarray(q0, dtype=np.float64)
    q1_ = np.asarray(q1, dtype=np.float64)
    d = np.minimum(
        np.minimum(
            point_to_segment_distance(p0_, q0_, q1_), point_to_segment_distance(p1_, q0_, q1_)
        ),
        np.minimum(
            point_to_segment_distance(q0_, p0_, p1_), point_to_segment_distance(q1_, p0_, p1_)
        ),
    )

    def cross(u: FloatArray, v: FloatArray) -> FloatArray:
        return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])

    r = p1_ - p0_
    s = q1_ - q0_
    c1 = cross(r, q0_ - p0_)
    c2 = cross(r, q1_ - p0_)
    c3 = cross(s, p0_ - q0_)
    c4 = cross(s, p1_ - q0_)
    intersect = (c1 * c2 < 0) & (c3 * c4 < 0)
    return np.asarray(np.where(intersect, 0.0, d))


def swept_inflation(
    radii: np.ndarray, speeds: np.ndarray, robot_radius: float, robot_speed: float, dt: float
) -> np.ndarray:
    """Radius inflation ``a = sqrt(R² + (d/2)²) − R`` (M,) [m] of the chord bound.

    ``R`` = radii (M,) [m] + ``robot_radius``; ``d = (robot_speed + speeds)·dt``
    (the most a person at ``speeds`` (M,) [m/s] and the robot can close in one
    step of ``dt`` [s]): samples at least ``R + a`` apart keep the swept segment
    between them at least ``R`` apart. ``robot_speed = 0``: no inflation.
    """
    if robot_speed == 0.0:
        return np.zeros_like(radii)
    r = radii + robot_radius
    half = 0.5 * (robot_speed + speeds) * dt
    return np.asarray(np.sqrt(r**2 + half**2) - r)


def velocity_walk_noise(dt: float, accel_std: float) -> np.ndarray:
    """Per-step process noise (4, 4) of ``[x, y, vx, vy]`` for a velocity random walk.

    Each step the velocity changes by ``N(0, accel_std² I)`` [m/s] and the
    position moves with the new velocity over ``dt`` [s]: per axis
    ``accel_std² [[dt², dt], [dt, 1]]``.
    """
    q1 = accel_std**2 * np.array([[dt * dt, dt], [dt, 1.0]])
    q = np.zeros((4, 4))
    q[np.ix_([0, 2], [0, 2])] = q1
    q[np.ix_([1, 3], [1, 3])] = q1
    return q
