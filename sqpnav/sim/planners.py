"""Registry of robot policies by name, built for a scenario.

========================  =================================================
name                      policy
========================  =================================================
``sqp``                   chance-constrained SQP planner (``sqpnav.planner``)
``deterministic``         the SQP with δ → 0.5 (z = 0), mean-only avoidance
``sampling``              the sampling MPC baseline (vectorized)
``orca``                  CrowdNav's holonomic ORCA robot
``straight``              straight to the goal, ignoring everyone
========================  =================================================
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sqpnav.errors import ConfigError
from sqpnav.sim.policy import RobotPolicy
from sqpnav.sim.scenarios import WALL_LAYOUTS, Scenario

__all__ = [
    "PLANNER_NAMES",
    "RECORDED_MODELS",
    "available_planners",
    "make_policy",
    "parse_planners",
]

PLANNER_NAMES = ("sqp", "deterministic", "sampling", "orca", "straight")
#: ``motion_model`` names of the recorded-people predictions (see :func:`_motion_model`)
RECORDED_MODELS = ("recorded", "recorded_fit", "recorded_motion")


def _motion_model(sc: Scenario, opts: dict[str, Any]) -> dict[str, Any]:
    """Resolve the recorded-people models (:data:`RECORDED_MODELS`).

    ``recorded``: :class:`~sqpnav.sim.calibrated.CalibratedCrowdModel` fitted on the
    shipped recorded scenes except the scenario's own (leave-one-scene-out), with
    online calibration; ``recorded_fit``: the same without the online part;
    ``recorded_motion``: the fitted mean prediction
    (:class:`~sqpnav.prediction.fitted.FittedMotion`, same scenes) instead of
    constant velocity, its own residual fit, online calibration. All three widen the
    young tracks (``velocity_reference``: :func:`~sqpnav.sim.calibrated.recorded_velocity_reference`
    of the same scenes).
    """
    name = opts.get("motion_model")
    if name not in RECORDED_MODELS:
        return opts
    from sqpnav.sim.adapters import default_horizon
    from sqpnav.sim.calibrated import (
        CalibratedCrowdModel,
        recorded_motion,
        recorded_step_noise,
        recorded_velocity_reference,
    )

    horizon = int(opts.get("horizon", default_horizon(sc.dt)))
    exclude = sc.replay_scene if sc.layout == "replay" else ""
    fitted = name == "recorded_motion"
    noise = recorded_step_noise(exclude, sc.dt, horizon, mean="fitted" if fitted else "cv")
    model = CalibratedCrowdModel(
        noise,
        online=name != "recorded_fit",
        robot_radius=sc.robot_radius,
        robot_speed=sc.v_max,
        motion=recorded_motion(exclude, sc.dt, horizon) if fitted else None,
        velocity_reference=recorded_velocity_reference(exclude, sc.dt, horizon),
    )
    return {**opts, "motion_model": model}


def _wall_motion_model(sc: Scenario, opts: dict[str, Any]) -> dict[str, Any]:
    """On the wall scenes, the default prediction narrowed across fast walkers' velocity.

    ``CrowdMotionModel(cross_ratio=WALL_CROSS_RATIO, growth_time=WALL_GROWTH_TIME)``
    unless ``motion_model`` is given (see :class:`~sqpnav.sim.adapters.CrowdMotionModel`'s
    notes): narrowed across a walker's velocity, and the covariances held after a
    ``WALL_GROWTH_TIME`` lead.
    """
    if sc.layout not in WALL_LAYOUTS or opts.get("motion_model", "default") != "default":
        return opts
    from sqpnav.sim.adapters import WALL_CROSS_RATIO, WALL_GROWTH_TIME, CrowdMotionModel

    model = CrowdMotionModel(
        robot_radius=sc.robot_radius,
        robot_speed=sc.v_max,
        cross_ratio=WALL_CROSS_RATIO,
        growth_time=WALL_GROWTH_TIME,
    )
    return {**opts, "motion_model": model}


def _sqp(sc: Scenario, opts: dict[str, Any]) -> RobotPolicy:
    from sqpnav.sim.adapters import sqp_policy

    opts = _wall_motion_model(sc, {"robot_model": sc.robot_model, **opts})
    if sc.layout in WALL_LAYOUTS:  # people who see the robot give way: predict it (WALL_REACTIVE)
        from sqpnav.sim.adapters import WALL_REACTIVE

        opts = {"reactive": WALL_REACTIVE, **opts}
    return sqp_policy(sc.dt, sc.robot_radius, sc.v_max, sc.w_max, **_motion_model(sc, opts))


def _deterministic(sc: Scenario, opts: dict[str, Any]) -> RobotPolicy:
    from sqpnav.sim.adapters import deterministic_policy

    opts = _wall_motion_model(sc, {"robot_model": sc.robot_model, **opts})
    return deterministic_policy(
        sc.dt, sc.robot_radius, sc.v_max, sc.w_max, **_motion_model(sc, opts)
    )


def _sampling(sc: Scenario, opts: dict[str, Any]) -> RobotPolicy:
    from sqpnav.sim.adapters import sampling_policy

    return sampling_policy(sc.dt, sc.robot_radius, sc.v_max, sc.w_max, **opts)


def _orca(sc: Scenario, opts: dict[str, Any]) -> RobotPolicy:
    from sqpnav.sim.crowd import OrcaParams
    from sqpnav.sim.orca_robot import OrcaRobotPolicy

    return OrcaRobotPolicy(OrcaParams(**opts)) if opts else OrcaRobotPolicy()


def _straight(sc: Scenario, opts: dict[str, Any]) -> RobotPolicy:
    from sqpnav.sim.straight import StraightToGoalPolicy

    if opts:
        raise ConfigError(f"planner 'straight' takes no options, got {sorted(opts)}")
    return StraightToGoalPolicy()


_FACTORIES: dict[str, Callable[[Scenario, dict[str, Any]], RobotPolicy]] = {
    "sqp": _sqp,
    "deterministic": _deterministic,
    "sampling": _sampling,
    "orca": _orca,
    "straight": _straight,
}


def _importable(name: str) -> bool:
    if name in ("sqp", "deterministic"):
        try:
            import sqpnav.planner  # noqa: F401
        except ImportError:
            return False
    if name == "orca":
        try:
            import pyrvo  # noqa: F401
        except ImportError:
            return False
    return True


def available_planners() -> list[str]:
    """Planner names that can be built in this installation."""
    return [n for n in PLANNER_NAMES if _importable(n)]


def make_policy(
    name: str, scenario: Scenario, options: dict[str, Any] | None = None
) -> RobotPolicy:
    """Build the policy ``name`` for ``scenario`` (with optional planner ``options``)."""
    avail = available_planners()
    if name not in _FACTORIES or name not in avail:
        why = "unknown" if name not in _FACTORIES else "not available in this installation"
        raise ConfigError(f"planner {name!r} is {why}; available planners: {', '.join(avail)}")
    return _FACTORIES[name](scenario, dict(options or {}))


def parse_planners(spec: str) -> list[str]:
    """Split a comma-separated planner list and check every name is available."""
    names = [s.strip() for s in spec.split(",") if s.strip()]
    if not names:
        raise ConfigError("planner list is empty")
    avail = available_planners()
    bad = [n for n in names if n not in avail]
    if bad:
        raise ConfigError(
            f"unknown or unavailable planner(s) {', '.join(bad)}; "
            f"available planners: {', '.join(avail)}"
        )
    return names
