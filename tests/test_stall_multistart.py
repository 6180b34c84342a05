"""A plan at rest face to face with a standing person: the stall multistart gets out.

Linearized at ``v = 0`` a turn has no first-order effect on the position, and a
robot stopped with (almost) zero margin in front of a person cannot move forward
at any heading within 90° of them without closing in: SQP warm-started at rest
stays at rest, although a safe way round exists. ``SQPSettings.stall_multistart``
tries the turn-on-the-spot starts (:func:`sqpnav.planner.starts.stalled_starts`).
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import Planner, PlannerConfig, SQPSettings
from sqpnav.models import make_model
from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.multistart import stalled, waits_at_rest
from sqpnav.planner.starts import pass_points, stalled_starts
from sqpnav.prediction import GaussianPrediction
from sqpnav.sqp import ConstraintData

DT, N = 0.25, 10
STD = 0.05  # [m] position standard deviation of the standing people


def standing(points: list[tuple[float, float]]) -> GaussianPrediction:
    """People standing at ``points`` (radius 0.3 m) over the horizon."""
    m = len(points)
    means = np.repeat(np.asarray(points, dtype=float)[:, None, :], N + 1, axis=1)
    covs = np.broadcast_to(STD**2 * np.eye(2), (m, N + 1, 2, 2)).copy()
    return GaussianPrediction(means, covs, np.full(m, 0.3))


def config(stall: bool) -> PlannerConfig:
    return PlannerConfig(
        horizon=N,
        dt=DT,
        robot_radius=0.3,
        v_bounds=(0.0, 1.0),
        a_max=4.0,
        time_budget_ms=None,
        sqp=SQPSettings(stall_multistart=stall),
    )


def cornered_run(stall: bool, model: str, person: tuple[float, float], goal, steps: int = 12):
    """Stop the robot among people, then leave only ``person``; positions and results."""
    planner = Planner(config(stall), model=make_model(model))
    x = np.array([0.0, 0.0, 0.0])
    crowd = [person, (0.75, 0.7), (0.75, -0.7), (0.0, 0.75), (0.0, -0.75)]
    first = planner.plan(x, goal, standing(crowd))
    x = planner.model.rollout(x, first.controls[:1], DT)[1]
    results, xs = [], [x]
    for _ in range(steps):
        r = planner.plan(x, goal, standing([person]))
        x = planner.model.rollout(x, r.controls[:1], DT)[1]
        results.append(r)
        xs.append(x)
    return np.array(xs), results


@pytest.mark.parametrize("model", ["unicycle", "crowdnav_unicycle"])
def test_a_robot_cornered_at_rest_turns_and_goes_round(model):
    goal = np.array([5.0, 0.0])
    person = (0.75, 0.0)
    xs_off, res_off = cornered_run(False, model, person, goal)
    xs_on, res_on = cornered_run(True, model, person, goal)
    d_goal = lambda xs: np.hypot(*(goal - xs[:, :2]).T)  # noqa: E731
    # without it the robot stays where it stopped (every plan at rest, constraints met)
    assert np.ptp(xs_off[:, :2], axis=0).max() < 1e-6
    assert all(r.status.value == "solved" and abs(r.control[0]) < 1e-6 for r in res_off[1:])
    # with it: a turn_* start wins once, and the robot gets round the person
    assert any(r.start.startswith("turn_") for r in res_on)
    assert d_goal(xs_on)[-1] < d_goal(xs_off)[-1] - 1.0
    # ... meeting every chance constraint on the way
    assert all(r.status.value == "solved" for r in res_on)
    assert all(r.margins.min() >= -1e-6 for r in res_on)
    # and the robot's disc never touches the person's
    gap = np.hypot(*(xs_on[:, :2] - np.array(person)).T) - 0.6
    assert gap.min() > 0.0


def test_turn_starts_turn_on_the_spot_to_the_pass_points_then_drive():
    model = make_model("unicycle")
    # no acceleration limits: the projection does not reshape the start
    cfg = PlannerConfig(
        horizon=N, dt=DT, robot_radius=0.3, v_bounds=(0.0, 1.0), a_max=None, alpha_max=None
    )
    limits = ControlLimits.from_model(model, cfg)
    x0 = np.array([0.0, 0.0, 0.3])
    goal = np.array([5.0, 0.0])
    pred = standing([(0.9, 0.0)])
    z = 2.33
    cons = ConstraintData(
        pred.means[:, 1:], pred.covariances[:, 1:], np.array([0.6]), np.full((N, 1), z)
    )
    margins = np.zeros((N, 1))
    points = dict(pass_points(x0, goal, cons, margins, limits))
    starts = dict(stalled_starts(x0, goal, np.zeros(2), cons, margins, limits, DT))
    assert set(starts) == {"turn_left", "turn_right"}
    # beside the person, across the direction to the goal (+x): safety radius + z·σ + 0.3 m
    assert np.allclose(points["left"], [0.9, 0.6 + z * STD + 0.3])
    assert np.allclose(points["right"], [0.9, -(0.6 + z * STD + 0.3)])
    w_max = cfg.w_bounds[1]
    for side, point in points.items():
        u = starts[f"turn_{side}"]
        moving = np.flatnonzero(u[:, 0] > 0)
        turning = u[: moving[0]]
        assert np.all(turning[:, 0] == 0.0)  # no move before the heading is right
        assert np.all(np.abs(turning[:, 1]) <= w_max + 1e-12)
        heading = x0[2] + DT * turning[:, 1].sum()
        d = point - x0[:2]
        assert np.cos(heading - np.arctan2(d[1], d[0])) == pytest.approx(1.0, abs=1e-9)
        assert np.allclose(u[moving[0] :], [limits.speed, 0.0])
    # a model without a heading gets the pursuit starts (no turn to make)
    holo = make_model("holonomic")
    hl = ControlLimits.from_model(holo, PlannerConfig(horizon=N, dt=DT, v_bounds=(0.0, 1.0)))
    names = [n for n, _ in stalled_starts(x0[:2], goal, np.zeros(2), cons, margins, hl, DT)]
    assert names == ["left", "right"]


class _Run:
    """What :func:`stalled` reads of an SQP run."""

    def __init__(self, margins: np.ndarray, qp_ok: bool = True) -> None:
        self.margins, self.qp_ok = margins, qp_ok


def test_stalled_needs_a_plan_at_rest_that_meets_its_constraints_far_from_the_goal():
    cfg = config(True)
    x0 = np.array([0.0, 0.0, 0.0])
    ok = np.zeros((N, 1))
    far, near = np.array([5.0, 0.0]), np.array([0.2, 0.0])  # reach = 0.1 * 10 * 0.25 = 0.25 m
    assert stalled(_Run(ok), x0, far, 1, cfg)
    assert not stalled(_Run(ok), x0, near, 1, cfg)
    assert not stalled(_Run(ok - 0.01), x0, far, 1, cfg)  # violated: the multistart's case
    assert not stalled(_Run(ok, qp_ok=False), x0, far, 1, cfg)
    assert not stalled(_Run(ok), x0, far, 0, cfg)  # nothing to pass
    assert not stalled(_Run(ok), x0, far, 1, config(False))
    no_multistart = PlannerConfig(horizon=N, dt=DT, sqp=SQPSettings(multistart=False))
    assert not stalled(_Run(ok), x0, far, 1, no_multistart)


class _Plan:
    """The part of an SQP run that :func:`waits_at_rest` reads."""

    def __init__(self, controls):
        self.controls = np.asarray(controls, dtype=float)


@pytest.mark.parametrize("model", ["unicycle", "crowdnav_unicycle"])
def test_waits_at_rest_is_a_robot_at_rest_told_to_wait_this_step(model):
    m = make_model(model)
    later = [[0.05, 0.3], [0.6, 0.0], [1.0, 0.0]]  # waits now, drives later
    assert waits_at_rest(_Plan(later), np.array([0.0, 0.0]), 0.1, m)
    assert waits_at_rest(_Plan(later), np.array([0.09, 1.0]), 0.1, m)
    # a robot under way, or a plan that drives now, is not waiting at rest
    assert not waits_at_rest(_Plan(later), np.array([0.2, 0.0]), 0.1, m)
    assert not waits_at_rest(_Plan([[0.2, 0.0], [1.0, 0.0]]), np.array([0.0, 0.0]), 0.1, m)


def test_waits_at_rest_reads_speeds_by_model():
    # holonomic controls are a velocity: its norm is the speed
    hol = make_model("holonomic")
    assert waits_at_rest(_Plan([[0.05, 0.05], [1.0, 0.0]]), np.array([0.0, 0.05]), 0.1, hol)
    assert not waits_at_rest(_Plan([[0.0, 0.5], [1.0, 0.0]]), np.array([0.0, 0.0]), 0.1, hol)
    # velocity-state models: a control is an acceleration, never read as a speed
    acc = make_model("unicycle_accel")
    assert not waits_at_rest(_Plan([[0.0, 0.0], [1.0, 0.0]]), np.array([0.0, 0.0]), 0.1, acc)
