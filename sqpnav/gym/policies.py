"""sqpnav's own policies through the gymnasium environment.

:func:`run_policy` runs any :class:`~sqpnav.sim.policy.RobotPolicy` (the
``sqp``, ``deterministic``, ``sampling``, ``orca`` and ``straight`` policies of
:func:`sqpnav.sim.make_policy`, or your own) through a :class:`CrowdEnv`: each
step the policy gets the simulator's observation (``env.last_observation``),
its command becomes the action, and the environment steps. The episode is the
one the crowd benchmark runs for the same seed (tests/test_gym_env.py checks
that the states are identical), so an RL agent and sqpnav's planners can be
compared on identical episodes through the same interface.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError
from sqpnav.gym.env import CrowdEnv
from sqpnav.sim.policy import HolonomicCommand, RobotPolicy, UnicycleCommand

__all__ = ["EnvEpisode", "action_from_command", "run_policy"]


@dataclass(eq=False)
class EnvEpisode:
    """One episode run through the environment.

    Attributes
    ----------
    outcome : str
        ``success``, ``collision`` or ``timeout``.
    steps : int
    time : float
        [s].
    total_reward : float
        Sum of the rewards (CrowdNav's reward, undiscounted).
    rewards : ndarray, shape (T,)
    robot_states : ndarray, shape (T+1, 3)
        ``[x, y, θ]`` [m, m, rad] after each step (the first row: the start).
    human_positions : ndarray, shape (T+1, M, 2)
        [m] (true positions).
    actions : ndarray, shape (T, 2)
    statuses : list of (str or None)
        The policy's planner status per step.
    """

    outcome: str
    steps: int
    time: float
    total_reward: float
    rewards: FloatArray
    robot_states: FloatArray
    human_positions: FloatArray
    actions: FloatArray
    statuses: list[str | None] = field(default_factory=list)


def action_from_command(command: Any) -> FloatArray:
    """The action array (2,) of a simulator command (``[v, ω]`` or ``[vx, vy]``)."""
    if isinstance(command, UnicycleCommand):
        return np.array([command.v, command.w], dtype=np.float64)
    if isinstance(command, HolonomicCommand):
        return np.array([command.vx, command.vy], dtype=np.float64)
    raise ConfigError(f"command must be a UnicycleCommand or HolonomicCommand, got {command!r}")


def run_policy(env: Any, policy: RobotPolicy, seed: int | None = None) -> EnvEpisode:
    """Run ``policy`` through ``env`` (a :class:`CrowdEnv`, wrapped or not) for one episode.

    ``seed`` as in ``env.reset(seed=...)`` (``1000 + i``: test case ``i``). The
    policy is reset after the environment, as the benchmark does. Raises
    :class:`~sqpnav.errors.ConfigError` when the policy's kinematics is not the
    environment's.
    """
    base = env.unwrapped
    if not isinstance(base, CrowdEnv):
        raise ConfigError(f"env must be a CrowdEnv, got {type(base).__name__}")
    if policy.kinematics != base.kinematics:
        raise ConfigError(
            f"policy {policy.name!r} is {policy.kinematics}, the environment {base.kinematics}: "
            f"make it with CrowdEnv(kinematics={policy.kinematics!r})"
        )
    _, info = env.reset(seed=seed)
    info = dict(info)
    policy.reset()
    assert base.sim is not None
    states = [base.sim.robot_state.copy()]
    humans = [base.sim.state.positions.copy()]
    rewards: list[float] = []
    actions: list[FloatArray] = []
    statuses: list[str | None] = []
    outcome = None
    while outcome is None:
        assert base.last_observation is not None
        decision = policy.act(base.last_observation)
        action = action_from_command(decision.command)
        _, reward, terminated, truncated, info = env.step(action)
        states.append(base.sim.robot_state.copy())
        humans.append(base.sim.state.positions.copy())
        rewards.append(reward)
        actions.append(action)
        statuses.append(decision.status)
        if terminated or truncated:
            outcome = info["outcome"]
    m = humans[0].shape[0]
    return EnvEpisode(
        outcome=str(outcome),
        steps=len(rewards),
        time=float(info["time"]),
        total_reward=float(np.sum(rewards)),
        rewards=np.array(rewards),
        robot_states=np.array(states),
        human_positions=np.array(humans).reshape(len(humans), m, 2),
        actions=np.array(actions).reshape(-1, 2),
        statuses=statuses,
    )
