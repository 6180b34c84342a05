"""No plan meets every constraint: the least-risk rule (head-on people at 1.4 m/s)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from sqpnav.config import PlannerConfig
from sqpnav.errors import ConfigError
from sqpnav.planner import Planner
from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.no_safe_plan import (
    ESCAPE_HEADINGS,
    RISK_TOLERANCE,
    candidate_risk,
    escape_controls,
    least_risk_plan,
    union_risk,
)
from sqpnav.prediction import GaussianPrediction
from sqpnav.sim.geometry import swept_clearance
from sqpnav.sim.policy import UnicycleCommand
from sqpnav.sim.world import apply_command
from sqpnav.sqp import ConstraintData

SIGMA = 0.15


def _config(rule: str, v_lo: float = 0.0) -> PlannerConfig:
    return PlannerConfig(
        horizon=10,
        dt=0.25,
        robot_radius=0.3,
        v_bounds=(v_lo, 1.0),
        w_bounds=(-1.8, 1.8),
        a_max=4.0,
        no_safe_plan=rule,
    )


def _head_on(person: np.ndarray, speed: float = 1.4, n: int = 10) -> GaussianPrediction:
    t = np.arange(n + 1) * 0.25
    means = person[None, None, :] + t[None, :, None] * np.array([-speed, 0.0])
    covs = np.broadcast_to(SIGMA**2 * np.eye(2), (1, n + 1, 2, 2)).copy()
    return GaussianPrediction(means, covs, np.array([0.3]))


def test_candidate_risk_is_the_discounted_half_space_bound() -> None:
    pred = _head_on(np.array([3.0, 0.0]), speed=0.0, n=3)
    cons = ConstraintData(
        pred.means[:, 1:], pred.covariances[:, 1:], np.array([0.6]), np.full((3, 1), 2.33)
    )
    states = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    d = 3.0 - states[1:, 0]
    expected = max(0.9**k * norm.sf((d[k] - 0.6) / SIGMA) for k in range(3))
    assert candidate_risk(states, cons, states[0, :2], 0.9) == pytest.approx(expected, rel=1e-9)


def test_union_risk_is_the_discounted_union_of_half_space_bounds() -> None:
    # two standing people, one ahead on the line, one beside it (any direction n works)
    people = np.array([[1.6, 0.0], [1.0, 0.7]])
    n = 3
    means = np.broadcast_to(people[:, None, :], (2, n, 2)).copy()
    covs = np.broadcast_to(SIGMA**2 * np.eye(2), (2, n, 2, 2)).copy()
    cons = ConstraintData(means, covs, np.array([0.6, 0.6]), np.full((n, 2), 2.33))
    states = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    expected = 0.0
    for k in range(n):
        for j in range(2):
            d = float(np.hypot(*(states[k + 1, :2] - people[j])))  # along n = p - mu
            expected += 0.9**k * norm.sf((d - 0.6) / SIGMA)
    assert union_risk(states, cons, states[0, :2], 0.9) == pytest.approx(expected, rel=1e-9)
    assert expected > 1.0  # a union bound, not a probability: it does not saturate at 1
    assert candidate_risk(states, cons, states[0, :2], 0.9) <= expected


def test_risk_tells_apart_manoeuvres_that_all_start_inside_an_ellipse() -> None:
    # the robot is 0.5 m from a standing person (inside R = 0.6): stage 1 is at risk
    # about 1 for every manoeuvre; staying costs every stage, leaving only the first ones
    n = 10
    person = np.array([0.0, 0.5])
    cons = ConstraintData(
        np.broadcast_to(person, (1, n, 2)).copy(),
        np.broadcast_to(SIGMA**2 * np.eye(2), (1, n, 2, 2)).copy(),
        np.array([0.6]),
        np.full((n, 1), 2.33),
    )
    stay = np.zeros((n + 1, 3))
    leave = np.zeros((n + 1, 3))
    # turns on the spot for two stages, then straight away from the person at 1 m/s
    leave[:, 1] = -0.25 * np.maximum(np.arange(n + 1) - 2, 0)
    r_stay = union_risk(stay, cons, stay[0, :2], 0.9)
    r_leave = union_risk(leave, cons, leave[0, :2], 0.9)
    # the worst single term is the same (> 0.7) for both: it ties them
    worst = norm.sf((0.5 - 0.6) / SIGMA)
    assert worst > 0.7
    for states in (stay, leave):
        assert candidate_risk(states, cons, states[0, :2], 0.9) == pytest.approx(worst)
    assert r_stay == pytest.approx(worst * sum(0.9**k for k in range(n)), rel=1e-9)
    assert r_leave < (1 + RISK_TOLERANCE) ** -1 * r_stay  # beyond the tie tolerance


def _rule_choice(previous_control, goal):
    """The least-risk rule's choice when every candidate ties (nobody within reach)."""
    cfg = _config("least_risk")
    planner = Planner(cfg)
    x0 = np.array([0.0, 0.0, 0.0])
    far = _head_on(np.array([40.0, 30.0]), speed=0.0)
    res = planner.plan(x0, np.array([8.0, 0.0]), far, previous_control=previous_control)
    cons = ConstraintData(
        far.means[:, 1:], far.covariances[:, 1:], np.array([0.6]), np.full((10, 1), 2.33)
    )
    limits = ControlLimits.from_model(planner.model, cfg)
    out = least_risk_plan(
        res, x0, cons, np.asarray(previous_control, float), planner.model, cfg, limits, goal=goal
    )
    assert max(out.extras["no_safe_plan"].values()) < 1e-12  # every candidate ties
    return out


def test_at_rest_waiting_loses_ties_to_progress() -> None:
    # at rest, the command closest to the last control is always `brake`: with that tie
    # rule alone a stopped robot waits whenever the risks tie
    goal = np.array([8.0, 0.0])
    assert _rule_choice([0.0, 0.0], None).start == "least_risk:brake"
    out = _rule_choice([0.0, 0.0], goal)
    assert out.start != "least_risk:brake"
    gain = np.hypot(*goal) - np.hypot(*(out.states[-1, :2] - goal))
    assert gain > 0.3 * 0.25  # more than one slow step nearer the goal
    # a goal behind: progress means turning round
    behind = _rule_choice([0.0, 0.0], np.array([-8.0, 0.0]))
    assert behind.states[-1, 0] < -0.075
    # moving, the manoeuvre under way is kept (closest to the last control)
    assert _rule_choice([0.3, 1.8], goal).start == "least_risk:yield_left"


def test_head_on_person_no_safe_plan_least_risk() -> None:
    x0 = np.array([0.0, 0.0, 0.0])
    pred = _head_on(np.array([1.6, 0.0]))
    keep = Planner(_config("keep")).plan(x0, np.array([8.0, 0.0]), pred, previous_control=[1, 0])
    assert keep.status.value == "constraints_violated"
    res = Planner(_config("least_risk")).plan(
        x0, np.array([8.0, 0.0]), pred, previous_control=[1.0, 0.0]
    )
    assert res.status.value == "constraints_violated"
    assert res.start.startswith("least_risk:")
    risks = res.extras["no_safe_plan"]
    chosen = res.start.split(":", 1)[1]
    # the documented rule: within the relative tolerance of the least risk ...
    assert risks[chosen] <= (1 + RISK_TOLERANCE) * min(risks.values()) + 1e-9
    assert set(risks) >= {"brake", "slow_plan", "yield_left", "yield_right"}
    assert {f"escape_{d}" for d in ESCAPE_HEADINGS} <= set(risks)
    assert {f"sprint_{d}" for d in ESCAPE_HEADINGS if d != 0} <= set(risks)
    assert not any(n.startswith("dodge_") for n in risks)  # not for a velocity unicycle
    if not chosen.startswith(("sprint", "escape")):
        assert abs(res.control[0]) <= 0.3 + 1e-9  # a slack plan is never run at speed
    # the returned plan is the candidate's own rollout, with its margins
    assert np.isfinite(res.control).all()
    assert res.states.shape == (11, 3) and res.margins.shape == (10, 1)
    # backing up becomes a candidate only when v_min < 0
    back = Planner(_config("least_risk", v_lo=-0.5)).plan(
        x0, np.array([8.0, 0.0]), pred, previous_control=[1.0, 0.0]
    )
    assert "back_off" in back.extras["no_safe_plan"]
    assert "back_off" not in risks


def test_head_on_closed_loop_never_drives_a_slack_plan_at_speed() -> None:
    # a person walks at the robot at 1.4 m/s, first seen 2.3 m ahead (no plan meets
    # every constraint); the robot drives at 1 m/s
    pl = Planner(_config("least_risk"))
    x, p = np.array([0.0, 0.0, 0.0]), np.array([2.3, 0.1])
    v_h, u_prev = np.array([-1.4, 0.0]), np.array([1.0, 0.0])
    violated = 0
    for _ in range(12):
        pred = _head_on(p)
        res = pl.plan(x, np.array([8.0, 0.0]), pred, previous_control=u_prev)
        u = res.control
        if res.status.value == "constraints_violated":
            violated += 1
            if not res.start.startswith(("least_risk:sprint", "least_risk:escape")):
                assert abs(u[0]) <= 0.3 + 1e-9
        x_next, vel, _ = apply_command(x, UnicycleCommand(*u), 0.25, 1.0, 1.8)
        gap = swept_clearance((p - x[:2])[None], (v_h - vel)[None], 0.25, np.array([0.6]))[0]
        assert gap >= 0.0, "collision"
        x, p, u_prev = x_next, p + 0.25 * v_h, u
    assert violated >= 1


def test_no_safe_plan_config_errors() -> None:
    with pytest.raises(ConfigError, match="no_safe_plan must be"):
        PlannerConfig(no_safe_plan="pray")
    with pytest.raises(ConfigError, match="risk_discount must be in"):
        PlannerConfig(risk_discount=0.0)
    with pytest.raises(ConfigError, match="slack_speed"):
        PlannerConfig(slack_speed=-1.0)


def test_escape_controls_turn_then_drive_straight() -> None:
    u = escape_controls(np.pi / 2, 10, 0.25, 0.3, 1.0, 1.8)
    # π/2 at 1.8 rad/s over 0.25 s steps: 3 full steps (1.35 rad) and 0.2208 rad left
    np.testing.assert_allclose(u[:3], [[0.3, 1.8]] * 3)
    assert u[3, 1] == pytest.approx((np.pi / 2 - 3 * 0.45) / 0.25)
    np.testing.assert_allclose(u[4:], [[1.0, 0.0]] * 6)
    assert np.sum(u[:, 1]) * 0.25 == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(escape_controls(0.0, 4, 0.25, 0.3, 1.0, 1.8), [[1.0, 0.0]] * 4)


def _from_behind_closed_loop(person_x: float, person_speed: float, steps: int = 24):
    """A person walks along the robot's line from behind, faster than the robot."""
    pl = Planner(_config("least_risk"))
    x, p = np.array([0.0, 0.0, 0.0]), np.array([person_x, 0.02])
    v_h, u_prev = np.array([person_speed, 0.0]), np.array([1.0, 0.0])
    chosen, min_gap = [], np.inf
    for _ in range(steps):
        t = np.arange(11) * 0.25
        means = p[None, None, :] + t[None, :, None] * v_h
        covs = np.broadcast_to(SIGMA**2 * np.eye(2), (1, 11, 2, 2)).copy()
        res = pl.plan(
            x,
            np.array([20.0, 0.0]),
            GaussianPrediction(means, covs, np.array([0.3])),
            previous_control=u_prev,
        )
        chosen.append(res.start)
        u = res.control
        x_next, vel, _ = apply_command(x, UnicycleCommand(*u), 0.25, 1.0, 1.8)
        gap = swept_clearance((p - x[:2])[None], (v_h - vel)[None], 0.25, np.array([0.6]))[0]
        min_gap = min(min_gap, gap)
        x, p, u_prev = x_next, p + 0.25 * v_h, u
    return chosen, min_gap


def test_person_from_behind_faster_than_the_robot_is_escaped() -> None:
    # first seen 3 m behind at 1.6 m/s: driving on at 1 m/s it catches up in 5 s; braking
    # or arcs at ω_max leave the robot in its path; a straight escape across it does not
    chosen, min_gap = _from_behind_closed_loop(-3.0, 1.6)
    assert min_gap >= 0.0, f"collision: {chosen}"
    assert any(c.startswith("least_risk:") for c in chosen)


def test_a_fast_turn_out_of_the_path_of_a_person_from_behind() -> None:
    # 2 m behind at 1.8 m/s (faster than the robot's 1 m/s): turning slowly first
    # (escape_<φ>) leaves the robot in the person's path for the turn, a slow arc
    # (yield_*) stays in it; turning at full speed, then straight (sprint_<φ>),
    # opens the gap soonest: it is the least-risk candidate, by more than the tolerance
    t = np.arange(11) * 0.25
    means = np.array([-2.0, 0.0])[None, None, :] + t[None, :, None] * np.array([1.8, 0.0])
    covs = np.broadcast_to(SIGMA**2 * np.eye(2), (1, 11, 2, 2)).copy()
    pred = GaussianPrediction(means, covs, np.array([0.3]))
    res = Planner(_config("least_risk")).plan(
        np.zeros(3), np.array([20.0, 0.0]), pred, previous_control=[1.0, 0.0]
    )
    assert res.status.value == "constraints_violated"
    risks = res.extras["no_safe_plan"]
    assert {f"sprint_{d}" for d in ESCAPE_HEADINGS if d != 0} <= set(risks)
    assert res.start.startswith("least_risk:sprint_"), res.start
    sprint = min(r for n, r in risks.items() if n.startswith("sprint_"))
    others = min(r for n, r in risks.items() if n.startswith(("escape_", "yield_")))
    assert (1 + RISK_TOLERANCE) * sprint < others
    # the first command turns at full speed (ω_max within the rate limit from the last
    # control), to the side of the chosen heading
    assert res.control[0] == pytest.approx(1.0)
    deg = int(res.start.rsplit("_", 1)[1])
    assert np.sign(res.control[1]) == np.sign(deg) and abs(res.control[1]) >= 1.0


def test_least_risk_keeps_the_manoeuvre_under_way() -> None:
    # a head-on person exactly on the robot's line: left and right are equally risky;
    # the side of the turn under way (the last control) is kept, whichever it is
    x0 = np.array([0.0, 0.0, 0.0])
    pred = _head_on(np.array([2.0, 0.0]))
    for w_prev in (1.0, -1.0):
        res = Planner(_config("least_risk")).plan(
            x0, np.array([8.0, 0.0]), pred, previous_control=[0.8, w_prev]
        )
        assert res.start.startswith("least_risk:"), res.start
        risks = res.extras["no_safe_plan"]
        chosen = res.start.split(":", 1)[1]
        assert risks[chosen] <= (1 + RISK_TOLERANCE) * min(risks.values()) + 1e-9
        assert np.sign(res.control[1]) == np.sign(w_prev), (chosen, risks)


def test_least_risk_manoeuvres_never_trade_the_walls_for_people() -> None:
    # a 1.6 m corridor (walls |y| >= 0.8 m), the robot turned 0.5 rad toward a wall: the
    # head-on person leaves no safe plan, and without the map the least-risk manoeuvre
    # drives on across the corridor, into the wall
    from sqpnav.maps import ObstacleCells, OccupancyGrid

    walls = [[(-5.0, 0.8), (9.0, 0.8), (9.0, 1.0), (-5.0, 1.0)]]
    walls.append([(-5.0, -1.0), (9.0, -1.0), (9.0, -0.8), (-5.0, -0.8)])
    grid = OccupancyGrid.from_polygons(walls, 0.05, (-5.0, -2.0, 9.0, 2.0))
    cells = ObstacleCells(grid)
    x0 = np.array([0.0, 0.2, 0.5])
    pred = _head_on(np.array([1.2, 0.2]))
    free = Planner(_config("least_risk")).plan(
        x0, np.array([8.0, 0.0]), pred, previous_control=[1.0, 0.0]
    )
    assert free.start.startswith("least_risk:")
    assert cells.clearance(free.states[1:, :2]).min() < 0.0  # in the wall
    planner = Planner(_config("least_risk"), static_map=grid)
    res = planner.plan(x0, np.array([8.0, 0.0]), pred, previous_control=[1.0, 0.0])
    assert res.status.value == "constraints_violated"
    # every stage keeps the static term's clearance (exact distance to the cell squares)
    stage_clearance = planner._static.clearance
    assert cells.clearance(res.states[1:, :2]).min() >= stage_clearance - 1e-6
    if res.start.startswith("least_risk:"):  # the manoeuvres it chose among kept the walls
        kept = set(res.extras["no_safe_plan"])
        assert kept and kept <= set(free.extras["no_safe_plan"])
        assert free.start.split(":", 1)[1] not in kept
