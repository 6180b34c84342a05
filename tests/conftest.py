"""Shared fixtures and helpers for the sqpnav tests."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import GaussianPrediction

SOLVERS = ("osqp", "clarabel", "proxqp", "piqp")


def corridor_prediction(
    horizon: int = 25, dt: float = 0.1, q_vel: float = 0.05
) -> GaussianPrediction:
    """The two crossing pedestrians of ``sqpnav demo`` as a CV prediction."""
    P0 = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
    states = np.array([[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]])
    return GaussianPrediction.constant_velocity(
        states, [P0, P0], [0.35, 0.35], horizon, dt, q_pos=0.05, q_vel=q_vel
    )


def random_covariances(rng: np.random.Generator, shape: tuple[int, ...], scale: float = 0.1):
    """Random correlated, rotated 2×2 covariances of the given leading shape."""
    ang = rng.uniform(0, np.pi, shape)
    sx = rng.uniform(0.2, 1.0, shape) * scale
    sy = rng.uniform(0.05, 1.0, shape) * scale
    c, s = np.cos(ang), np.sin(ang)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    D = np.zeros((*shape, 2, 2))
    D[..., 0, 0] = sx**2
    D[..., 1, 1] = sy**2
    return R @ D @ np.swapaxes(R, -1, -2)


def frozen_clock() -> float:
    """A clock that never advances [s] (module level: planners holding it pickle)."""
    return 0.0


@pytest.fixture(autouse=True)
def _frozen_planner_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    """Planners built without a clock, or with the CPU clock, read one that never advances.

    ``PlannerConfig.time_budget_ms`` defaults to half of ``dt``: on a loaded
    machine a wall clock would make plans depend on timing. Tests of the
    deadline pass their own fake clock (``Planner(config, clock=...)``).
    """
    import sqpnav.planner.deadline as deadline

    monkeypatch.setattr(deadline, "wall_clock", frozen_clock)
    monkeypatch.setattr(deadline, "cpu_clock", frozen_clock)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
