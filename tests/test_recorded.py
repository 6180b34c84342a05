"""Recorded people: the ETH/UCY loader, replay episodes, sensing range/misses, collision kinds."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from sqpnav.errors import ConfigError, InputError
from sqpnav.sim import SensingConfig, get_scenario, run_episode
from sqpnav.sim.policy import Decision, Observation, UnicycleCommand
from sqpnav.sim.recorded import BUILTIN_SCENES, builtin_scene_path, load_recorded, load_scene
from sqpnav.sim.scenarios import replay_scenario
from sqpnav.sim.sensing import make_sensor
from sqpnav.sim.world import collision_kind

# frame ids every 10 per 0.4 s. Person 1: frames 0..40 walking +x at 1 m/s (0.4 m per
# annotation), one annotation (frame 20) missing: bridged. Person 2: frames 10, 20, then
# 60, 70 (three annotations missing: a gap, absent in between). Lines out of order.
HAND = """\
10\t1\t0.4\t0.0
0\t1\t0.0\t0.0
30\t1\t1.2\t0.0
40\t1\t1.6\t0.0
10\t2\t5.0\t1.0
20\t2\t5.0\t1.4
60\t2\t5.0\t3.0
70\t2\t5.0\t3.4
"""


@pytest.fixture
def hand_file(tmp_path: Path) -> Path:
    p = tmp_path / "hand.txt"
    p.write_text(HAND)
    return p


def test_loader_frames_ids_and_interpolation(hand_file: Path) -> None:
    sc = load_recorded(hand_file, dt=0.2)
    assert list(sc.ids) == [1, 2]
    # frame 70 = 7 annotation steps = 2.8 s: 15 samples at 0.2 s
    assert sc.num_steps == 15
    t = np.arange(sc.num_steps) * 0.2
    p1 = sc.positions[0]
    # person 1 from 0 to 1.6 s, x = t (1 m/s), across the missing frame 20
    inside = t <= 1.6 + 1e-9
    np.testing.assert_allclose(p1[inside, 0], t[inside], atol=1e-12)
    np.testing.assert_allclose(p1[inside, 1], 0.0)
    assert np.all(np.isnan(p1[~inside]))
    np.testing.assert_allclose(sc.velocities[0, inside][:-1], [[1.0, 0.0]] * 8, atol=1e-9)


def test_loader_gap_means_absent(hand_file: Path) -> None:
    sc = load_recorded(hand_file, dt=0.2)
    t = np.arange(sc.num_steps) * 0.2
    p2 = sc.positions[1]
    first = (t >= 0.4 - 1e-9) & (t <= 0.8 + 1e-9)
    second = (t >= 2.4 - 1e-9) & (t <= 2.8 + 1e-9)
    assert np.all(np.isfinite(p2[first | second, 0]))
    assert np.all(np.isnan(p2[~(first | second), 0]))
    # y from 1.0 at 0.4 s to 1.4 at 0.8 s: 1 m/s; then 3.0 at 2.4 s
    np.testing.assert_allclose(p2[first, 1], 1.0 + (t[first] - 0.4), atol=1e-12)
    np.testing.assert_allclose(p2[second, 1], 3.0 + (t[second] - 2.4), atol=1e-12)
    # a longer max_gap bridges it: linear from (5, 1.4) at 0.8 s to (5, 3.0) at 2.4 s
    bridged = load_recorded(hand_file, dt=0.2, max_gap=2.0).positions[1]
    mid = (t > 0.8) & (t < 2.4)
    np.testing.assert_allclose(bridged[mid, 1], 1.4 + (t[mid] - 0.8) * 1.6 / 1.6, atol=1e-12)


def test_loader_frame_step_and_time_scale(hand_file: Path, tmp_path: Path) -> None:
    # the same walk with 6 frame ids per 0.4 s (as eth.txt): same times after inference
    six = tmp_path / "six.txt"
    lines = []
    for line in HAND.splitlines():
        f, pid, x, y = line.split("\t")
        lines.append(f"{int(f) * 6 // 10} {pid} {x} {y}")
    six.write_text("\n".join(lines) + "\n")
    a, b = load_recorded(hand_file, dt=0.2), load_recorded(six, dt=0.2)
    np.testing.assert_array_equal(np.isnan(a.positions), np.isnan(b.positions))
    np.testing.assert_allclose(a.positions, b.positions, equal_nan=True)
    # an explicit frame_step of 5 ids per 0.4 s plays the file twice as slowly
    slow = load_recorded(hand_file, dt=0.2, frame_step=5)
    assert slow.num_steps == 29
    np.testing.assert_allclose(slow.velocities[0, 0], [0.5, 0.0], atol=1e-9)


def test_loader_errors_name_the_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 0.0 0.0\n10 1 x 0.0\n")
    with pytest.raises(InputError, match=r"bad.txt:2: non-numeric"):
        load_recorded(bad)
    bad.write_text("0 1 0.0\n")
    with pytest.raises(InputError, match=r"bad.txt:1: expected 4 columns"):
        load_recorded(bad)
    bad.write_text("0 1 0 0\n10 1 1 0\n10 1 2 0\n")
    with pytest.raises(InputError, match="annotated twice in frame 10"):
        load_recorded(bad)
    with pytest.raises(InputError, match="no such file"):
        load_recorded(tmp_path / "missing.txt")
    with pytest.raises(ConfigError, match="dt must be"):
        load_recorded(bad, dt=0.0)


def test_builtin_scenes_ship_with_their_checksums() -> None:
    sums = (builtin_scene_path("eth").parent / "SOURCES.md").read_text()
    for name in BUILTIN_SCENES:
        digest = hashlib.sha256(builtin_scene_path(name).read_bytes()).hexdigest()
        assert f"{digest}  {name}.txt" in sums


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_builtin_walking_speeds_are_human(name: str) -> None:
    # eth read with 6 frame ids per 0.4 s walks at ~1.47 m/s (10 ids would give ~2.45)
    sc = load_scene(name, 0.4)
    speed = np.hypot(*sc.velocities[sc.present].T)
    assert 1.0 < float(np.median(speed)) < 1.6


def _clear_of_people(init, k_steps: int, dist: float) -> bool:
    pos = init.human_trajectories[:, :k_steps]
    d = np.hypot(*(pos - init.robot_start[:2]).transpose(2, 0, 1))
    return bool(np.all(np.isnan(d) | (d >= dist)))


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_replay_episodes_cross_the_crowd_deterministically(name: str) -> None:
    sc = get_scenario(name)
    for i in range(3):
        a, b = sc.generate(i), sc.generate(i)
        np.testing.assert_array_equal(a.robot_start, b.robot_start)
        np.testing.assert_array_equal(a.human_trajectories, b.human_trajectories)
        goal_dist = math.hypot(*(a.robot_goal - a.robot_start[:2]))
        assert goal_dist == pytest.approx(sc.crossing_length)
        heading = np.array([math.cos(a.robot_start[2]), math.sin(a.robot_start[2])])
        np.testing.assert_allclose(heading * goal_dist, a.robot_goal - a.robot_start[:2])
        assert _clear_of_people(a, 8, sc.robot_radius + sc.human_radius + sc.discomfort_dist)
        # somebody is within 1.5 m of the crossing's midpoint between 2 s and 6 s
        mid = 0.5 * (a.robot_start[:2] + a.robot_goal)
        near = np.hypot(*(a.human_trajectories[:, 8:25] - mid).transpose(2, 0, 1))
        assert np.nanmin(near) < 1.5
        assert a.human_trajectories.shape[1] == sc.max_steps + 2


def test_replay_scenario_from_a_user_file(hand_file: Path, tmp_path: Path) -> None:
    # four people walking back and forth across a 10 m square for 40 s
    walk = tmp_path / "walk.txt"
    rows = []
    for k in range(101):
        for pid, (x0, y0, vx, vy) in enumerate(
            [(0, 2, 1, 0), (10, 8, -1, 0), (3, 0, 0, 1), (7, 10, 0, -1)]
        ):
            t = 0.4 * k
            s = (t % 20.0) if (t // 20.0) % 2 == 0 else 20.0 - (t % 20.0)
            rows.append(f"{10 * k} {pid + 1} {x0 + vx * s / 2:.4f} {y0 + vy * s / 2:.4f}")
    walk.write_text("\n".join(rows) + "\n")
    sc = replay_scenario(str(walk))
    init = sc.generate(0)
    assert init.human_trajectories.shape[0] == 4
    speeds = np.hypot(*init.human_trajectory_velocities[:, :-1].transpose(2, 0, 1))
    assert np.all(speeds[np.isfinite(speeds)] <= 0.5 + 1e-9)
    with pytest.raises(ConfigError, match="humans must be 0"):
        replay_scenario(str(hand_file), humans=3)
    with pytest.raises(ConfigError, match="needs human_model 'replay'"):
        replay_scenario(str(hand_file), human_model="orca")


class _Still:
    name = "still"
    kinematics = "unicycle"

    def reset(self) -> None:
        pass

    def act(self, observation: Observation) -> Decision:
        return Decision(UnicycleCommand(0.0, 0.0))


def test_replayed_people_move_as_recorded_and_absent_ones_are_ignored() -> None:
    sc = get_scenario("zara1")
    log = run_episode(sc, 0, _Still())
    init = sc.generate(0)
    n = log.human_positions.shape[0]
    np.testing.assert_allclose(
        log.human_positions, init.human_trajectories[:, :n].transpose(1, 0, 2), equal_nan=True
    )
    assert np.all(np.isfinite(log.clearances))
    if log.outcome == "collision":
        assert log.collision == "at_rest"


def test_sensing_range_and_misses() -> None:
    pos = np.array([[1.0, 0.0], [5.0, 0.0], [np.nan, np.nan], [0.0, 7.0]])
    vel = np.zeros((4, 2))
    rad = np.full(4, 0.3)
    gt = make_sensor(SensingConfig(detection_range=6.0))
    gt.reset(0.25, np.random.default_rng(0))
    seen = gt.observe(pos, vel, rad, np.zeros(2), np.zeros((0, 3)))
    assert list(seen.ids) == [0, 1]
    cfg = SensingConfig(mode="tracker", detection_range=6.0, miss_probability=0.3)
    tr = make_sensor(cfg)
    tr.reset(0.25, np.random.default_rng(1))
    counts = []
    for _ in range(400):
        counts.append(tr.observe(pos, vel, rad, np.zeros(2), np.zeros((0, 3))).detections.shape[0])
    # two people in range, each missed with probability 0.3: mean 1.4 detections
    assert np.mean(counts) == pytest.approx(1.4, abs=0.1)
    assert max(counts) == 2
    with pytest.raises(ConfigError, match="miss_probability"):
        SensingConfig(miss_probability=1.0)
    with pytest.raises(ConfigError, match="detection_range"):
        SensingConfig(detection_range=0.0)


def test_collision_kinds() -> None:
    state = np.array([0.0, 0.0, 0.0])  # facing +x
    behind, ahead = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    assert collision_kind(state, np.zeros(2), ahead, np.zeros(2), 1.0) == "at_rest"
    fast_from_behind = np.array([1.4, 0.0])
    v = np.array([1.0, 0.0])
    assert collision_kind(state, v, behind, fast_from_behind, 1.0) == "from_behind"
    # slower than the robot's top speed from behind: the robot could have driven away
    assert collision_kind(state, v, behind, np.array([0.9, 0.0]), 1.0) == "avoidable"
    assert collision_kind(state, v, ahead, np.array([-1.4, 0.0]), 1.0) == "avoidable"


def test_bench_crowd_runs_replay_scenes_and_files(tmp_path: Path, hand_file: Path, capsys) -> None:
    import json

    from sqpnav.cli import main

    out = tmp_path / "r.json"
    argv = ["bench", "crowd", "--scenario", "zara1", "--episodes", "2", "--planner", "straight"]
    argv += ["--sensing", "tracker", "--detection-range", "6", "--miss-probability", "0.05"]
    assert main([*argv, "--workers", "1", "--no-progress", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    row = rep["summary"][0]
    assert row["scenario"] == "zara1" and row["episodes"] == 2
    assert row["collision"] == pytest.approx(row["unavoidable"] + row["avoidable_collision"])
    assert rep["config"]["sensing"]["detection_range"] == 6.0
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 0 0\n10 1 nope 0\n")
    code = main(["bench", "crowd", "--replay-file", str(bad), "--episodes", "1"])
    assert code == 2
    assert "bad.txt:2: non-numeric" in capsys.readouterr().err


def _appearing_person(first_step: int, gap: float, speed: float) -> str | None:
    """Collision kind of a robot driving at 1 m/s along +x into a person who is
    absent before ``first_step`` and then walks at it (−x) at ``speed`` [m/s]
    from ``gap`` [m] (centre distance) ahead of the robot's position then."""
    from sqpnav.sim.crowd import ReplayCrowd
    from sqpnav.sim.episode import EpisodeInit
    from sqpnav.sim.world import Simulation

    sc = get_scenario("zara1")
    dt, steps = sc.dt, 40
    t = np.arange(steps + 1)
    x = first_step * dt * 1.0 + gap - (t - first_step) * dt * speed
    traj = np.stack([x, np.zeros_like(x)], axis=-1)[None].copy()
    traj[0, :first_step] = np.nan
    nan2 = np.full((1, 2), np.nan)
    init = EpisodeInit(
        seed=0,
        robot_start=np.array([0.0, 0.0, 0.0]),
        robot_goal=np.array([20.0, 0.0]),
        human_positions=traj[:, 0].copy() if first_step == 0 else nan2,
        human_velocities=np.array([[-speed, 0.0]]) if first_step == 0 else nan2,
        human_waypoints=[np.zeros((0, 2))],
        human_radii=np.array([0.3]),
        human_v_pref=np.array([speed]),
    )
    sim = Simulation(sc, init, crowd=ReplayCrowd(traj))
    for _ in range(steps):
        outcome, _, _ = sim.step(UnicycleCommand(1.0, 0.0))
        if outcome is not None:
            return sim.collision if outcome == "collision" else outcome
    return None


def test_a_person_who_appears_overlapping_the_robot_is_an_unavoidable_collision() -> None:
    from sqpnav.sim.world import UNAVOIDABLE_KINDS

    # first annotated 0.4 m from the robot's centre (radii sum 0.6 m): already overlapping
    assert _appearing_person(6, 0.4, 1.0) == "appeared"
    assert "appeared" in UNAVOIDABLE_KINDS
    # first annotated 1.5 m ahead, walking at the robot: the robot had a step to react
    assert _appearing_person(6, 1.5, 1.5) == "avoidable"
    # present from the start on the same line: an ordinary head-on collision
    assert _appearing_person(0, 4.0, 1.0) == "avoidable"
    state = np.array([0.0, 0.0, 0.0])
    v = np.array([1.0, 0.0])
    ahead = np.array([0.3, 0.0])
    assert collision_kind(state, v, ahead, np.zeros(2), 1.0, appeared_in_contact=True) == "appeared"
    assert collision_kind(state, v, ahead, np.zeros(2), 1.0) == "avoidable"
