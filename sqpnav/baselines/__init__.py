"""Baseline planners and robot policies for benchmarking.

- :mod:`sqpnav.baselines.sampling`: the seed's sampling MPC, vectorized
  (:class:`SeedSamplingPlanner`);
- :class:`sqpnav.baselines.orca.OrcaRobotPolicy`: CrowdNav's holonomic ORCA robot;
- :class:`sqpnav.baselines.straight.StraightToGoalPolicy`: ignores everyone;
- :mod:`sqpnav.baselines.adapters`: :class:`PlannerPolicy` and the
  ``sqp`` / ``deterministic`` / ``sampling`` policy factories.
"""

from sqpnav.baselines.sampling import SamplingConfig, SamplingResult, SeedSamplingPlanner

__all__ = ["SamplingConfig", "SamplingResult", "SeedSamplingPlanner"]
