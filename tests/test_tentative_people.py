"""People the tracker has not confirmed yet constrain the plan (sqpnav.sim.tentative)."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.errors import ConfigError
from sqpnav.prediction import GaussianPrediction
from sqpnav.sim.adapters import sqp_policy
from sqpnav.sim.policy import Observation
from sqpnav.sim.sensing import SensingConfig, TrackerSensor
from sqpnav.sim.tentative import FAR, TentativePeople, append_obstacles
from sqpnav.tracking import Tracker

DT = 0.25


def _observation(x: np.ndarray, goal: np.ndarray, tracker: Tracker, det: np.ndarray, k: int):
    tracks, tent = tracker.tracks, tracker.tentative_tracks
    m, t = len(tracks), len(tent)
    return Observation(
        time=k * DT,
        step=k,
        dt=DT,
        robot_state=x.copy(),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.8,
        goal=goal,
        human_positions=np.array([tr.mean[:2] for tr in tracks]).reshape(m, 2),
        human_velocities=np.array([tr.mean[2:] for tr in tracks]).reshape(m, 2),
        human_radii=np.array([tr.radius for tr in tracks]).reshape(m),
        human_ids=np.array([tr.id for tr in tracks]).reshape(m),
        human_covariances=np.array([tr.covariance for tr in tracks]).reshape(m, 4, 4),
        detections=det,
        tentative_states=np.array([tr.mean for tr in tent]).reshape(t, 4),
        tentative_covariances=np.array([tr.covariance for tr in tent]).reshape(t, 4, 4),
        tentative_radii=np.array([tr.radius for tr in tent]).reshape(t),
    )


def test_tracker_reports_tentative_tracks_until_confirmed():
    trk = Tracker(dt=DT, confirm_hits=3, init_velocity_std=1.0, measurement_std=0.1)
    trk.update([[1.0, 2.0]], [0.4])
    (tent,) = trk.tentative_tracks
    assert tent.id == -1 and tent.hits == 1 and trk.tracks == []
    np.testing.assert_allclose(tent.mean, [1.0, 2.0, 0.0, 0.0])
    np.testing.assert_allclose(np.diag(tent.covariance), [0.01, 0.01, 1.0, 1.0])
    assert tent.radius == pytest.approx(0.4)
    trk.update([[1.25, 2.0]], [0.4])
    (tent,) = trk.tentative_tracks
    assert tent.hits == 2 and tent.mean[2] > 0.5  # a finite-difference velocity estimate
    trk.update([[1.5, 2.0]], [0.4])
    assert trk.tentative_tracks == [] and [t.id for t in trk.tracks] == [0]


def test_prediction_is_the_tracks_closed_form_and_is_cut_after_horizon_time():
    trk = Tracker(dt=DT)
    trk.update([[2.0, 0.5]], [0.3])
    x = np.array([0.0, 0.0, 0.0])
    obs = _observation(x, np.array([8.0, 0.0]), trk, np.array([[2.0, 0.5]]), 0)
    tp = TentativePeople(horizon_time=1.0, accel_std=0.2, robot_radius=0.3, robot_speed=1.0)
    pred = tp(obs, 10, DT)
    assert pred.num_obstacles == 1
    # one-step recursion of the constant-velocity model with a velocity random walk
    (tent,) = trk.tentative_tracks
    F = np.eye(4)
    F[0, 2] = F[1, 3] = DT
    q1 = 0.2**2 * np.array([[DT * DT, DT], [DT, 1.0]])
    Q = np.zeros((4, 4))
    Q[np.ix_([0, 2], [0, 2])] = q1
    Q[np.ix_([1, 3], [1, 3])] = q1
    mean, cov = tent.mean.copy(), tent.covariance.copy()
    for k in range(11):
        np.testing.assert_allclose(pred.covariances[0, k], cov[:2, :2], atol=1e-12)
        if k <= 4:  # constrained stages: the track's own mean
            np.testing.assert_allclose(pred.means[0, k], mean[:2], atol=1e-12)
        else:  # out of reach, away from the robot
            assert np.hypot(*pred.means[0, k]) > FAR
        mean, cov = F @ mean, F @ cov @ F.T + Q
    # a 1 m/s velocity prior: about 1 m of position spread 1 s ahead
    assert 0.9 < np.sqrt(pred.covariances[0, 4, 0, 0]) < 1.2
    # the swept-segment inflation of the crowd model
    r = 0.6
    assert pred.radii[0] == pytest.approx(0.3 + np.sqrt(r**2 + (0.5 * DT) ** 2) - r)


def test_duplicates_of_confirmed_tracks_and_no_tentative_tracks_add_nothing():
    trk = Tracker(dt=DT)
    for k in range(3):
        trk.update([[0.25 * k, 1.0]])
    # a detection outside the confirmed track's gate but next to it, and a new person
    trk.update([[0.75 + 0.45, 1.0], [3.0, -1.0]])
    x = np.zeros(3)
    obs = _observation(x, np.array([5.0, 0.0]), trk, np.zeros((0, 2)), 3)
    tp = TentativePeople()
    pos = [tuple(np.round(tr.mean[:2], 6)) for tr in trk.tentative_tracks]
    kept = tp.kept(obs)
    kept_pos = {pos[i] for i in kept}
    assert (3.0, -1.0) in kept_pos
    near = np.hypot(*(np.asarray(pos) - trk.tracks[0].mean[:2]).T)
    assert set(kept) == set(np.flatnonzero(near > tp.duplicate_distance))
    # ground truth sensing: no tentative tracks, the prediction is unchanged
    bare = Observation(
        time=0.0,
        step=0,
        dt=DT,
        robot_state=x,
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.8,
        goal=np.array([5.0, 0.0]),
        human_positions=np.zeros((0, 2)),
        human_velocities=np.zeros((0, 2)),
        human_radii=np.zeros(0),
    )
    assert tp(bare, 10, DT).num_obstacles == 0
    base = GaussianPrediction.empty(10)
    assert append_obstacles(base, tp(bare, 10, DT)) is base


def test_tracker_sensor_carries_tentative_tracks():
    sensor = TrackerSensor(SensingConfig(mode="tracker", detection_std=0.1))
    sensor.reset(DT, np.random.default_rng(0))
    pos = np.array([[1.0, 0.0], [np.nan, np.nan]])
    s = sensor.observe(pos, np.zeros((2, 2)), np.full(2, 0.3), np.zeros(2), np.zeros((0, 3)))
    assert s.positions.shape == (0, 2)
    assert s.tentative_states is not None and s.tentative_states.shape == (1, 4)
    assert np.hypot(*(s.tentative_states[0, :2] - pos[0])) < 0.5
    assert s.tentative_covariances is not None and s.tentative_covariances.shape == (1, 4, 4)


@pytest.mark.parametrize(
    "bad", [{"horizon_time": 0.0}, {"accel_std": -1.0}, {"duplicate_distance": float("nan")}]
)
def test_bad_settings_name_the_field(bad):
    name = next(iter(bad))
    with pytest.raises(ConfigError, match=name):
        TentativePeople(**bad)
    with pytest.raises(ConfigError, match="tentative_people"):
        sqp_policy(DT, 0.3, 1.0, 1.8, tentative_people="yes")


def _approach(tentative: bool, gap: float, speed: float, lateral: float, seed: int):
    """The robot drives at 1 m/s; a person appears ``gap`` m ahead walking at it.

    Returns the first command after the person appears and the smallest centre
    distance [m] over the episode (a collision below 0.6 m).
    """
    rng = np.random.default_rng(seed)
    policy = sqp_policy(
        DT, 0.3, 1.0, 1.8, tentative_people=tentative, robot_model="unicycle", time_budget_ms=None
    )
    policy.reset()
    trk = Tracker(dt=DT, measurement_std=0.1)
    x, goal = np.zeros(3), np.array([10.0, 0.0])
    person, first, closest = None, None, np.inf
    for k in range(24):
        if k == 4:
            person = np.array([x[0] + gap, lateral])
        det = np.zeros((0, 2)) if person is None else person[None] + 0.1 * rng.standard_normal(2)
        trk.update(det, np.full(len(det), 0.3))
        command = policy.act(_observation(x, goal, trk, det, k)).command
        if k == 4:
            first = command
        x[2] += command.w * DT  # rotate, then move
        x[:2] += command.v * DT * np.array([np.cos(x[2]), np.sin(x[2])])
        if person is not None:
            person = person + DT * np.array([-speed, 0.0])
            closest = min(closest, float(np.hypot(*(x[:2] - person))))
    return first, closest


@pytest.mark.parametrize(("gap", "speed", "lateral"), [(1.5, 0.0, 0.05), (2.2, 0.8, -0.2)])
def test_person_appearing_ahead_is_avoided_from_the_step_it_appears(gap, speed, lateral):
    first, closest = _approach(True, gap, speed, lateral, seed=1)
    assert first is not None and first.v <= 0.3 + 1e-9  # no longer driving on at 1 m/s
    assert closest > 0.6
    blind_first, _ = _approach(False, gap, speed, lateral, seed=1)
    assert blind_first is not None and blind_first.v > 0.9  # unseen: drives on


def test_walking_person_appearing_collides_only_on_confirmed_tracks():
    # 2.5 m ahead at 1.2 m/s (closing at 2.2 m/s): seen as a tentative track from the
    # first detection the robot gets out of the way; on confirmed tracks only (0.5 s
    # later) even the least-risk rule's fast turns (sprint_<φ>) come too late
    with_tent = [_approach(True, 2.5, 1.2, y, s)[1] for y, s in ((0.05, 0), (-0.2, 1))]
    blind = [_approach(False, 2.5, 1.2, y, s)[1] for y, s in ((0.05, 0), (-0.2, 1))]
    assert min(with_tent) > 0.6
    assert min(blind) < 0.6
