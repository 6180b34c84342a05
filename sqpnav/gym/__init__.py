"""Gymnasium environment over sqpnav's crowd simulator (optional extra ``gym``).

Importing this module registers ``sqpnav/Crowd-v0`` with gymnasium::

    import gymnasium
    import sqpnav.gym  # registers sqpnav/Crowd-v0

    env = gymnasium.make("sqpnav/Crowd-v0", scenario="circle_crossing", humans=5)

(``gymnasium.make("sqpnav.gym:sqpnav/Crowd-v0")`` imports it for you.) See
:mod:`sqpnav.gym.env` for the spaces and the reward, :func:`run_policy` for
running sqpnav's own policies through it, and docs/gym.md.
"""

import gymnasium

from sqpnav.gym.env import CrowdEnv, RewardConfig, command_from_action
from sqpnav.gym.policies import EnvEpisode, action_from_command, run_policy

__all__ = [
    "ENV_ID",
    "CrowdEnv",
    "EnvEpisode",
    "RewardConfig",
    "action_from_command",
    "command_from_action",
    "register_envs",
    "run_policy",
]

#: the id :func:`register_envs` registers
ENV_ID = "sqpnav/Crowd-v0"


def register_envs() -> None:
    """Register ``sqpnav/Crowd-v0`` (entry point :class:`CrowdEnv`; idempotent).

    No ``max_episode_steps``: the scenario's time limit ends every episode
    (CrowdNav's ``time_limit − 1`` s timeout, reported as truncation).
    """
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="sqpnav.gym.env:CrowdEnv")


register_envs()
