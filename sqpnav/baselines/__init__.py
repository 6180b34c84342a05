"""Baseline planners (below the simulator: they know nothing of it).

- :mod:`sqpnav.baselines.sampling`: the sampling MPC baseline, vectorized
  (:class:`SamplingMPCPlanner`), with the planner's ``plan(state, goal, prediction)``.

The simulator's own robot policies (CrowdNav's ORCA robot, straight to the goal)
and the adapters that run the planners inside the simulator live in
:mod:`sqpnav.sim` (``orca_robot``, ``straight``, ``adapters``).
"""

from sqpnav.baselines.sampling import SamplingConfig, SamplingMPCPlanner, SamplingResult

__all__ = ["SamplingConfig", "SamplingMPCPlanner", "SamplingResult"]
