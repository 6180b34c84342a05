"""Replay scenarios: a robot crossing recorded pedestrians (ETH/UCY format).

The people are replayed from the recording and do not react to the robot.
Episode ``i`` of a replay :class:`~sqpnav.sim.scenarios.Scenario` draws, with
``numpy.random.default_rng(seed_base + i)``:

1. a start time ``t0``, with probability proportional to the number of
   person-samples in the first ``busy_window`` seconds after it (busy moments
   are drawn more often);
2. a crossing point ``c``: a person-sample drawn uniformly among those between
   ``t0 + 2 s`` and ``t0 + 6 s`` (where people are when a robot at 1 m/s
   reaches the middle of its crossing);
3. a direction ``φ ~ U[0, 2π)``; start ``c − (L/2)(cos φ, sin φ)`` facing
   the goal ``c + (L/2)(cos φ, sin φ)``, ``L = crossing_length``.

A draw (of 2 and 3) is rejected when the start or the goal lies outside the
box of all annotated positions, when a person comes within ``r_robot +
r_person + discomfort_dist`` of the start during the first 2 s, or when a
person is that close to the goal during more than 20 % of the window. The
window holds ``max_steps + 2`` samples from ``t0`` (padded with absent people
past the end of the recording); only people present in it are kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.sim.recorded import RecordedScene, load_scene

__all__ = ["ReplayCrossing", "draw_replay_crossing", "replay_window"]

_MAX_TRIES = 2000
_START_CLEAR_S = 2.0
_GOAL_BUSY_SHARE = 0.2
_CROSS_T = (2.0, 6.0)


@dataclass(frozen=True, eq=False)
class ReplayCrossing:
    """One drawn replay episode.

    Robot ``start`` (3,) ``[x, y, θ]``, ``goal`` (2,) [m], and the people present in the
    window: ``positions``, ``velocities`` (M, T, 2) [m], [m/s], NaN while absent.
    """

    start: FloatArray
    goal: FloatArray
    positions: FloatArray
    velocities: FloatArray


def replay_window(scene: RecordedScene, t0: int, steps: int) -> tuple[FloatArray, FloatArray]:
    """Positions and velocities ``(P, steps, 2)`` from sample ``t0``, NaN-padded past the end."""
    pos = np.full((scene.num_people, steps, 2), np.nan)
    vel = np.full((scene.num_people, steps, 2), np.nan)
    n = max(0, min(steps, scene.num_steps - t0))
    pos[:, :n] = scene.positions[:, t0 : t0 + n]
    vel[:, :n] = scene.velocities[:, t0 : t0 + n]
    return pos, vel


def draw_replay_crossing(
    scene_name: str,
    dt: float,
    steps: int,
    clearance: float,
    crossing_length: float,
    busy_window: float,
    seed: int,
) -> ReplayCrossing | None:
    """Draw one replay episode (see the module docstring); None when every draw was rejected.

    Parameters
    ----------
    scene_name : str
        Built-in scene or file path (:func:`sqpnav.sim.recorded.load_scene`).
    dt : float
        Step [s].
    steps : int
        Samples in the episode window.
    clearance : float
        Rejection distance around the start and the goal [m].
    crossing_length, busy_window : float
        [m], [s] (see :class:`~sqpnav.sim.scenarios.Scenario`).
    seed : int
        Seeds ``numpy.random.default_rng``.
    """
    scene = load_scene(scene_name, dt)
    rng = np.random.default_rng(seed)
    count = scene.present.sum(axis=0).astype(np.float64)
    busy = max(1, round(busy_window / dt))
    csum = np.concatenate([[0.0], np.cumsum(count)])
    last_t0 = max(0, scene.num_steps - busy)
    weights = csum[busy : busy + last_t0 + 1] - csum[: last_t0 + 1]
    if weights.sum() <= 0:
        return None
    box = scene.bounds()
    half = 0.5 * crossing_length
    k_start = max(1, round(_START_CLEAR_S / dt))
    k_lo, k_hi = (round(t / dt) for t in _CROSS_T)
    for _ in range(_MAX_TRIES):
        t0 = int(rng.choice(weights.size, p=weights / weights.sum()))
        pos, vel = replay_window(scene, t0, steps)
        mid = pos[:, k_lo : k_hi + 1]
        cand = np.argwhere(np.isfinite(mid[..., 0]))
        if cand.shape[0] == 0:
            continue
        j, k = cand[rng.integers(cand.shape[0])]
        centre = mid[j, k]
        phi = float(rng.uniform(0.0, 2.0 * math.pi))
        u = np.array([math.cos(phi), math.sin(phi)])
        start, goal = centre - half * u, centre + half * u
        if np.any(np.minimum(start, goal) < box[0]) or np.any(np.maximum(start, goal) > box[1]):
            continue
        d_start = np.hypot(*(pos[:, :k_start] - start).transpose(2, 0, 1))
        if np.any(d_start < clearance):  # NaN compares False
            continue
        d_goal = np.hypot(*(pos - goal).transpose(2, 0, 1))
        if np.mean(np.any(d_goal < clearance, axis=0)) > _GOAL_BUSY_SHARE:
            continue
        keep = np.flatnonzero(np.any(np.isfinite(pos[..., 0]), axis=1))
        return ReplayCrossing(
            np.array([start[0], start[1], phi]), goal.copy(), pos[keep], vel[keep]
        )
    return None
