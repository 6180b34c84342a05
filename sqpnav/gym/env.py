"""``sqpnav/Crowd-v0``: a gymnasium environment over sqpnav's crowd simulator.

One episode is one episode of a :class:`~sqpnav.sim.Scenario`, run by the
same :class:`~sqpnav.sim.world.Simulation` the crowd benchmark uses, so
``reset(seed=1000 + i)`` gives CrowdNav's test case ``i`` (the scenario's
``seed_base + index`` rule; ``options={"index": i}`` says the same) and
sqpnav's own policies, run through :func:`run_policy`, reproduce the
benchmark's episodes exactly.

Observation (a ``Dict`` space, float64):

``robot`` (9,)
    CrowdNav's full state ``[px, py, vx, vy, radius, gx, gy, v_pref, theta]``
    [m, m, m/s, m/s, m, m, m, m/s, rad]: position, velocity over the last
    step, radius, goal, speed limit, heading.
``humans`` (max_humans, 5)
    CrowdNav's observable states ``[px, py, vx, vy, radius]`` of the people the
    sensing mode reports (ground truth or tracker estimates), nearest first,
    zero-padded; ``humans_mask`` (max_humans,) is 1 for real rows.

There is no map crop: the scenarios have no occupancy map (walls are polygons
the simulator checks).

Action (a ``Box``, float64): ``[v, ω]`` [m/s, rad/s] for the unicycle robot
(``|v| ≤ v_max``, ``|ω| ≤ w_max``), ``[vx, vy]`` [m/s] for the holonomic one
(speed clipped to ``v_max`` by the simulator).

Reward: CrowdNav's (``crowd_sim/envs/crowd_sim.py``): ``success_reward`` (1) on
reaching the goal, ``collision_penalty`` (−0.25) on a collision,
``(dmin − discomfort_dist)·discomfort_penalty_factor·dt`` when the closest
swept clearance ``dmin`` of the step is below ``discomfort_dist`` (0.2 m;
factor 0.5), else 0; the timeout gives 0 and *truncates* the episode (success
and collision terminate it), with CrowdNav's priority timeout > collision >
success > discomfort. ``info``: ``outcome`` (``"success"``, ``"collision"``,
``"timeout"`` or ``None``), ``clearance`` [m], ``time`` [s], ``step``,
``index`` (the episode) and ``replaced`` (a non-finite action replaced by a
stop). :attr:`CrowdEnv.last_observation` is the simulator's
:class:`~sqpnav.sim.policy.Observation` behind the latest observation (what
sqpnav's policies take).

``render_mode``: ``"rgb_array"`` (an (H, W, 3) uint8 frame) or ``"human"``
(a matplotlib window).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from sqpnav._validation import FloatArray, finite, nonnegative
from sqpnav.errors import ConfigError
from sqpnav.sim.policy import Command, HolonomicCommand, Kinematics, Observation, UnicycleCommand
from sqpnav.sim.scenarios import Scenario, get_scenario
from sqpnav.sim.sensing import SensingConfig
from sqpnav.sim.world import Simulation

__all__ = ["CrowdEnv", "RewardConfig", "command_from_action"]


@dataclass(frozen=True)
class RewardConfig:
    """CrowdNav's reward (its ``env.config`` ``[reward]`` section and names).

    Attributes
    ----------
    success_reward : float
    collision_penalty : float
    discomfort_dist : float
        [m], ≥ 0.
    discomfort_penalty_factor : float
        [1/(m·s)], ≥ 0.
    """

    success_reward: float = 1.0
    collision_penalty: float = -0.25
    discomfort_dist: float = 0.2
    discomfort_penalty_factor: float = 0.5

    def __post_init__(self) -> None:
        for name in ("success_reward", "collision_penalty"):
            object.__setattr__(self, name, finite(name, getattr(self, name)))
        for name in ("discomfort_dist", "discomfort_penalty_factor"):
            object.__setattr__(self, name, nonnegative(name, getattr(self, name)))

    def reward(self, outcome: str | None, dmin: float, dt: float) -> float:
        """The reward of a step that ended with ``outcome`` and closest clearance ``dmin`` [m]."""
        if outcome == "timeout":
            return 0.0
        if outcome == "collision":
            return self.collision_penalty
        if outcome == "success":
            return self.success_reward
        if dmin < self.discomfort_dist:
            return (dmin - self.discomfort_dist) * self.discomfort_penalty_factor * dt
        return 0.0


def command_from_action(action: Any, kinematics: Kinematics) -> Command:
    """The simulator command of an action array (2,): ``[v, ω]`` or ``[vx, vy]``."""
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.shape != (2,):
        raise ConfigError(f"action must have 2 entries, got shape {np.shape(action)}")
    if kinematics == "holonomic":
        return HolonomicCommand(float(a[0]), float(a[1]))
    return UnicycleCommand(float(a[0]), float(a[1]))


class CrowdEnv(gymnasium.Env[dict[str, np.ndarray], np.ndarray]):
    """The crowd simulator as a gymnasium environment (see the module docstring).

    Parameters
    ----------
    scenario : str or Scenario
        A registered scenario name (``circle_crossing``, ``square_crossing``,
        ``corridor``, ``narrow_passage``) or a :class:`~sqpnav.sim.Scenario`.
    humans : int, optional
        Override the scenario's number of people.
    kinematics : {"unicycle", "holonomic"}
        The robot's action.
    sensing : SensingConfig, optional
        What the observation reports of the people (default ground truth).
    reward : RewardConfig, optional
    max_humans : int, optional
        Rows of ``humans`` (default: the scenario's number of people, at least 1).
    render_mode : {"rgb_array", "human"}, optional
    scenario_overrides : dict, optional
        Further :class:`~sqpnav.sim.Scenario` fields (``{"human_model": "social_force"}``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Scenario = "circle_crossing",
        humans: int | None = None,
        kinematics: Kinematics = "unicycle",
        sensing: SensingConfig | None = None,
        reward: RewardConfig | None = None,
        max_humans: int | None = None,
        render_mode: str | None = None,
        scenario_overrides: dict[str, Any] | None = None,
    ) -> None:
        over = dict(scenario_overrides or {})
        if humans is not None:
            over["humans"] = humans
        base = get_scenario(scenario) if isinstance(scenario, str) else scenario
        if not isinstance(base, Scenario):
            raise ConfigError(f"scenario must be a name or a Scenario, got {scenario!r}")
        self.scenario = base.with_overrides(**over) if over else base
        if kinematics not in ("unicycle", "holonomic"):
            raise ConfigError(f"kinematics must be 'unicycle' or 'holonomic', got {kinematics!r}")
        self.kinematics: Kinematics = kinematics
        self.sensing = sensing if sensing is not None else SensingConfig()
        self.reward_config = reward if reward is not None else RewardConfig()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be 'human' or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.scenario.dt)}
        m = max(1, self.scenario.humans) if max_humans is None else int(max_humans)
        if m < 1:
            raise ConfigError(f"max_humans must be >= 1, got {max_humans!r}")
        self.max_humans = m
        sc = self.scenario
        inf = np.inf
        self.observation_space = spaces.Dict(  # type: ignore[assignment]
            {
                "robot": spaces.Box(-inf, inf, shape=(9,), dtype=np.float64),
                "humans": spaces.Box(-inf, inf, shape=(m, 5), dtype=np.float64),
                "humans_mask": spaces.MultiBinary(m),
            }
        )
        if kinematics == "unicycle":
            low, high = np.array([-sc.v_max, -sc.w_max]), np.array([sc.v_max, sc.w_max])
        else:
            low, high = np.full(2, -sc.v_max), np.full(2, sc.v_max)
        self.action_space = spaces.Box(low, high, dtype=np.float64)
        self.sim: Simulation | None = None
        self.index = 0
        self.last_observation: Observation | None = None
        self._outcome: str | None = None
        self._trail: list[FloatArray] = []
        self._figure: Any = None

    # ------------------------------------------------------------ gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start episode ``seed − seed_base`` (``options["index"]`` wins; no seed: a random one).

        ``reset(seed=1000 + i)`` is the benchmark's (and CrowdNav's) test case ``i``
        of the CrowdNav layouts (``seed_base`` 1000).
        """
        super().reset(seed=seed)
        sc = self.scenario
        if options and "index" in options:
            index = int(options["index"])
        elif seed is not None:
            index = int(seed) - sc.seed_base
        else:
            index = int(self.np_random.integers(0, 2**31 - 1 - sc.seed_base))
        if sc.seed(index) < 0:
            raise ConfigError(f"seed must be >= 0, got {sc.seed(index)}")
        self.index = index
        self.sim = Simulation(sc, sc.generate(index), self.sensing)
        self._outcome = None
        self._trail = [self.sim.robot_state[:2].copy()]
        obs = self._observe()
        return obs, self._info(None, math.inf, False)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one step of ``dt``; CrowdNav's reward (module docstring)."""
        if self.sim is None:
            raise ConfigError("call reset() before step()")
        if self._outcome is not None:
            raise ConfigError(f"the episode has ended ({self._outcome}); call reset()")
        command = command_from_action(action, self.kinematics)
        outcome, clearance, replaced = self.sim.step(command)
        self._outcome = outcome
        self._trail.append(self.sim.robot_state[:2].copy())
        reward = self.reward_config.reward(outcome, clearance, self.scenario.dt)
        obs = self._observe()
        terminated = outcome in ("success", "collision")
        truncated = outcome == "timeout"
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, self._info(outcome, clearance, replaced)

    def _observe(self) -> dict[str, np.ndarray]:
        assert self.sim is not None
        o = self.sim.observation()
        self.last_observation = o
        robot = np.array(
            [
                o.robot_state[0],
                o.robot_state[1],
                o.robot_velocity[0],
                o.robot_velocity[1],
                o.robot_radius,
                o.goal[0],
                o.goal[1],
                o.v_max,
                o.robot_state[2],
            ],
            dtype=np.float64,
        )
        pos = np.asarray(o.human_positions, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(o.human_velocities, dtype=np.float64).reshape(-1, 2)
        rad = np.asarray(o.human_radii, dtype=np.float64).reshape(-1)
        order = np.argsort(np.hypot(*(pos - o.robot_state[:2]).T), kind="stable")
        order = order[: self.max_humans]
        humans = np.zeros((self.max_humans, 5))
        k = order.size
        humans[:k, :2], humans[:k, 2:4], humans[:k, 4] = pos[order], vel[order], rad[order]
        mask = np.zeros(self.max_humans, dtype=np.int8)
        mask[:k] = 1
        return {"robot": robot, "humans": humans, "humans_mask": mask}

    def _info(self, outcome: str | None, clearance: float, replaced: bool) -> dict[str, Any]:
        assert self.sim is not None
        return {
            "outcome": outcome,
            "clearance": float(clearance),
            "time": float(self.sim.time),
            "step": int(self.sim.step_index),
            "index": self.index,
            "replaced": bool(replaced),
        }

    # ------------------------------------------------------------ rendering

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the current frame (H, W, 3) uint8; ``human``: draw it in a window."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: pass render_mode='rgb_array'")
            return None
        if self.sim is None:
            raise ConfigError("call reset() before render()")
        import matplotlib

        if self.render_mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(5, 5), dpi=80)
            FigureCanvasAgg(fig)
            self._draw(fig)
            fig.canvas.draw()
            canvas: Any = fig.canvas
            frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
            return frame
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            self._figure = plt.figure(figsize=(6, 6))
        self._figure.clf()
        self._draw(self._figure)
        if matplotlib.get_backend().lower() != "agg":
            plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def _draw(self, fig: Any) -> None:
        from matplotlib.patches import Circle, Polygon

        assert self.sim is not None
        sim, sc = self.sim, self.scenario
        ax = fig.add_subplot(1, 1, 1)
        span = max(sc.circle_radius + 1.5, 5.0) if "crossing" in sc.layout else 6.0
        if sc.layout == "square_crossing":
            span = 0.5 * sc.square_width + 1.0
        x, y, th = sim.robot_state
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax.set_aspect("equal")
        for wall in sim.init.walls:
            ax.add_patch(Polygon(wall, closed=True, color="0.5"))
        for j, (p, r) in enumerate(zip(sim.state.positions, sim.state.radii, strict=True)):
            ax.add_patch(Circle(tuple(p), r, fill=False, color="tab:blue"))
            ax.text(p[0], p[1], str(j), ha="center", va="center", fontsize=7)
        trail = np.array(self._trail)
        ax.plot(trail[:, 0], trail[:, 1], "-", color="gold", lw=1)
        ax.add_patch(Circle((x, y), sc.robot_radius, color="gold"))
        ax.plot(
            [x, x + sc.robot_radius * math.cos(th)], [y, y + sc.robot_radius * math.sin(th)], "k-"
        )
        goal = sim.init.robot_goal
        ax.plot(goal[0], goal[1], "r*", ms=12)
        status = f"  {self._outcome}" if self._outcome else ""
        ax.set_title(f"{sc.name} #{self.index}  t = {sim.time:.2f} s{status}", fontsize=9)

    def close(self) -> None:
        """Close the ``human`` window."""
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
