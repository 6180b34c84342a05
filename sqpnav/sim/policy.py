"""The robot-policy interface of the crowd simulator.

A policy sees an :class:`Observation` each control step and returns a
:class:`Decision` holding a :class:`UnicycleCommand` (``v``, ``ω``) or a
:class:`HolonomicCommand` (``vx``, ``vy``), plus optional planner
diagnostics (status, fallback flag, planned states, the prediction it used)
that the metrics and the renderer read when present.

Any planner with ``plan(state, goal, prediction)`` returning an object with
``.control`` (2,), ``.status`` (an Enum whose value ``"solved"`` means
success), ``.timings`` and ``.states`` plugs in through
:class:`sqpnav.sim.adapters.PlannerPolicy`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.prediction import GaussianPrediction
from sqpnav.sim.walls import WallMap

__all__ = [
    "Command",
    "Decision",
    "HolonomicCommand",
    "Kinematics",
    "Observation",
    "RobotPolicy",
    "UnicycleCommand",
]

Kinematics = Literal["unicycle", "holonomic"]


@dataclass(frozen=True)
class UnicycleCommand:
    """Unicycle command: forward speed ``v`` [m/s] and turn rate ``w`` [rad/s]."""

    v: float
    w: float


@dataclass(frozen=True)
class HolonomicCommand:
    """Holonomic command: world-frame velocity ``(vx, vy)`` [m/s]."""

    vx: float
    vy: float


Command = UnicycleCommand | HolonomicCommand


@dataclass(frozen=True, eq=False)
class Decision:
    """What a policy returns for one control step.

    Attributes
    ----------
    command : UnicycleCommand or HolonomicCommand
        The command to apply over the next step.
    status : str or None
        Planner status value (``"solved"`` on success) when the policy has one.
    fallback : bool
        True when the command is a fallback (e.g. the planner failed).
    planned_states : ndarray, shape (N+1, 3), optional
        The planned trajectory ``[x, y, θ]`` for rendering.
    prediction : GaussianPrediction, optional
        The prediction the planner used (for rendering 2σ ellipses).
    timings : dict[str, float]
        Planner-reported timings [ms].
    """

    command: Command
    status: str | None = None
    fallback: bool = False
    planned_states: FloatArray | None = None
    prediction: GaussianPrediction | None = None
    timings: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Observation:
    """What the robot knows at the start of a control step.

    Attributes
    ----------
    time : float
        Simulation time [s].
    step : int
        Step index.
    dt : float
        Control period [s].
    robot_state : ndarray, shape (3,)
        ``[x, y, θ]`` [m, m, rad].
    robot_velocity : ndarray, shape (2,)
        World-frame velocity over the last step [m/s].
    robot_radius : float
        [m].
    v_max, w_max : float
        Speed [m/s] and turn-rate [rad/s] limits of the robot.
    goal : ndarray, shape (2,)
        Goal position [m].
    human_positions, human_velocities : ndarray, shape (M, 2)
        Sensed human positions [m] and velocities [m/s] (ground truth or
        tracker estimates, depending on the sensing mode).
    human_radii : ndarray, shape (M,)
        [m].
    static_discs : ndarray, shape (K, 3)
        Static obstacles as discs ``[x, y, r]`` near the robot [m].
    walls : tuple of ndarray, shape (V, 2)
        Static obstacle polygons, counter-clockwise vertices [m] (for
        policies that take polygons, e.g. ORCA).
    static_map : WallMap, optional
        The walls as polygons and occupancy grid (:mod:`sqpnav.sim.walls`), for
        map-based planners; ``None`` without walls.
    route : ndarray, shape (K, 2), optional
        The robot's global route from its start to the goal on the map
        inflated by its radius + 0.1 m [m] (what a navigation stack's global
        planner hands the local planner); ``None`` without walls.
    predictor : callable ``(horizon, dt) -> GaussianPrediction``
        Prediction of the humans (then the static discs, zero velocity) over
        ``horizon`` steps of ``dt`` [s], from the sensing mode.
    human_ids : ndarray of int, shape (M,), optional
        Identity of each sensed human, stable across steps (track ids with
        the tracker, person indices with ground truth).
    human_covariances : ndarray, shape (M, 4, 4), optional
        Covariance of each sensed state ``[x, y, vx, vy]`` [m², m²/s, m²/s²].
    detections : ndarray, shape (D, 2), optional
        This step's raw position detections [m] (the true positions with
        ground truth), in no particular order.
    tentative_states : ndarray, shape (T, 4), optional
        The tracker's tentative tracks (people seen fewer than ``confirm_hits``
        times, not in ``human_*``): state estimates ``[x, y, vx, vy]`` [m, m/s];
        ``None`` when the sensing mode has none (ground truth).
    tentative_covariances : ndarray, shape (T, 4, 4), optional
        Their state covariances (wide: a new track's velocity is a prior).
    tentative_radii : ndarray, shape (T,), optional
        Their radii [m].
    """

    time: float
    step: int
    dt: float
    robot_state: FloatArray
    robot_velocity: FloatArray
    robot_radius: float
    v_max: float
    w_max: float
    goal: FloatArray
    human_positions: FloatArray
    human_velocities: FloatArray
    human_radii: FloatArray
    static_discs: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    walls: tuple[FloatArray, ...] = ()
    static_map: WallMap | None = None
    route: FloatArray | None = None
    predictor: Callable[[int, float], GaussianPrediction] | None = None
    human_ids: np.ndarray | None = None
    human_covariances: FloatArray | None = None
    detections: FloatArray | None = None
    tentative_states: FloatArray | None = None
    tentative_covariances: FloatArray | None = None
    tentative_radii: FloatArray | None = None

    def predict(self, horizon: int, dt: float) -> GaussianPrediction:
        """Prediction over ``horizon`` steps of ``dt`` [s] (see :attr:`predictor`)."""
        if self.predictor is None:
            return GaussianPrediction.empty(horizon)
        return self.predictor(horizon, dt)


@runtime_checkable
class RobotPolicy(Protocol):
    """A robot controller run by the simulator.

    Attributes
    ----------
    name : str
        Short name used in reports.
    kinematics : "unicycle" or "holonomic"
        Which command type :meth:`act` returns and how the robot moves.
    """

    name: str
    kinematics: Kinematics

    def reset(self) -> None:
        """Forget everything from the previous episode."""

    def act(self, observation: Observation) -> Decision:
        """Return the command for the next step."""
        ...
