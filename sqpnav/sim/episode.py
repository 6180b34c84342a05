"""What one episode starts from: :class:`EpisodeInit` (and :class:`ScenarioError`).

Shared by the scenario generators (:mod:`sqpnav.sim.scenarios`,
:mod:`sqpnav.sim.wall_scenarios`) and the simulator (:mod:`sqpnav.sim.world`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import SqpnavError
from sqpnav.sim.walls import WallMap

__all__ = ["EpisodeInit", "ScenarioError"]


class ScenarioError(SqpnavError):
    """A scenario cannot generate an episode (e.g. rejection sampling gave up)."""


@dataclass(frozen=True, eq=False)
class EpisodeInit:
    """Initial conditions of one episode.

    Attributes
    ----------
    seed : int
        The seed the episode was drawn with.
    robot_start : ndarray, shape (3,)
        ``[x, y, θ]`` [m, m, rad].
    robot_goal : ndarray, shape (2,)
        [m].
    human_positions, human_velocities : ndarray, shape (M, 2)
        [m], [m/s].
    human_waypoints : list of ndarray, shape (K_i, 2)
        Targets of each human, the last is its goal [m].
    human_radii, human_v_pref : ndarray, shape (M,)
        [m], [m/s].
    walls : list of ndarray, shape (V, 2)
        Static obstacle polygons (counter-clockwise) [m].
    wall_discs : ndarray, shape (K, 3)
        The walls as discs ``[x, y, r]`` handed to prediction-based planners as
        zero-velocity people [m]: only with ``Scenario.walls_as_discs`` (the
        representation before maps; empty otherwise).
    static_map : WallMap, optional
        The walls as polygons and occupancy grid (:mod:`sqpnav.sim.walls`), for
        map-based planners; ``None`` without walls.
    robot_route : ndarray, shape (K, 2), optional
        The robot's global route from start to goal on the map inflated by its
        radius + 0.1 m [m]; ``None`` without walls.
    human_trajectories, human_trajectory_velocities : ndarray, shape (M, T, 2), optional
        Replay layouts only: the recorded positions [m] and velocities [m/s]
        at steps ``0 … T−1`` of the episode, NaN while a person is absent.
    """

    seed: int
    robot_start: FloatArray
    robot_goal: FloatArray
    human_positions: FloatArray
    human_velocities: FloatArray
    human_waypoints: list[FloatArray]
    human_radii: FloatArray
    human_v_pref: FloatArray
    walls: list[FloatArray] = field(default_factory=list)
    wall_discs: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    human_trajectories: FloatArray | None = None
    human_trajectory_velocities: FloatArray | None = None
    static_map: WallMap | None = None
    robot_route: FloatArray | None = None

    @property
    def human_goals(self) -> FloatArray:
        """Final goal of each human (M, 2) [m]."""
        return np.array([w[-1] for w in self.human_waypoints]).reshape(-1, 2)
