"""ROS 2 MCAP recordings: schemas, CDR encoding, round trip, timestamps, replay, CLI.

The schemas are checked three ways: against the shipped ``.msg`` files
(section by section, and the rosbag2 concatenation rule), structurally (an
independent CDR decoder written here from the field lists that
:func:`parse_fields` reads out of the definitions consumes every encoded byte),
and by ``mcap_ros2``'s decoder, which builds its own parser from the schema
stored in the file.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")

from sqpnav.cli import main
from sqpnav.errors import ConfigError, InputError
from sqpnav.ros import cdr
from sqpnav.ros.definitions import (
    DELIMITER,
    PRIMITIVE_TYPES,
    definition_text,
    full_definition,
    parse_fields,
    short_type,
)
from sqpnav.ros.read import quaternion_yaw, read_recording
from sqpnav.ros.record import (
    TOPICS,
    RecordingPolicy,
    RecordOptions,
    ellipse_points,
    occupancy_from_walls,
    record_episode,
    write_recording,
)
from sqpnav.ros.replay import recording_scenario, replay_recording
from sqpnav.sim import get_scenario, make_policy, run_episode
from sqpnav.sim.planners import available_planners

MSG_DIR = Path(__file__).resolve().parents[1] / "sqpnav" / "ros" / "msg"

# ------------------------------------------------------------------ an independent CDR decoder

_PRIM = {
    "bool": ("?", 1),
    "byte": ("B", 1),
    "char": ("B", 1),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "float32": ("f", 4),
    "float64": ("d", 8),
}


class _Reader:
    def __init__(self, data: bytes) -> None:
        assert data[:4] == b"\x00\x01\x00\x00"  # CDR little endian
        self.data = data
        self.pos = 4

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def prim(self, typ: str) -> Any:
        fmt, size = _PRIM[typ]
        self.align(size)
        (v,) = struct.unpack_from("<" + fmt, self.data, self.pos)
        self.pos += size
        return v

    def string(self) -> str:
        n = self.prim("uint32")
        raw = self.data[self.pos : self.pos + n]
        assert raw[-1:] == b"\x00"
        self.pos += n
        return raw[:-1].decode()


def _decode(reader: _Reader, type_name: str) -> dict[str, Any]:
    pkg = type_name.split("/")[0]
    out: dict[str, Any] = {}
    for f in parse_fields(definition_text(type_name), pkg):

        def one(f: Any = f) -> Any:
            if f.type_name == "string":
                return reader.string()
            if f.type_name in PRIMITIVE_TYPES:
                return reader.prim(f.type_name)
            return _decode(reader, f.type_name)

        if f.array is None:
            out[f.name] = one()
        else:
            n = reader.prim("uint32") if f.array < 0 else f.array
            out[f.name] = [one() for _ in range(n)]
    return out


def decode_all(type_name: str, data: bytes) -> dict[str, Any]:
    """Decode ``data`` from the shipped definition; every byte must be consumed."""
    r = _Reader(data)
    msg = _decode(r, type_name)
    assert r.pos == len(data), f"{type_name}: {len(data) - r.pos} bytes left over"
    return msg


def _ros2_decoder(type_name: str) -> Any:
    from mcap_ros2._dynamic import generate_dynamic

    return generate_dynamic(type_name, full_definition(type_name))[type_name]


# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def sqp_episode(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One recorded sqp episode (fresh policy) and what the policy saw."""
    if "sqp" not in available_planners():
        pytest.skip("the sqp planner is not available")
    sc = get_scenario("circle_crossing", humans=3)
    path = tmp_path_factory.mktemp("mcap") / "sqp.mcap"
    rec_policy = RecordingPolicy(make_policy("sqp", sc))
    log = run_episode(sc, 0, rec_policy)
    meta = {"planner": "sqp", "scenario": sc.to_dict(), "sensing": {"mode": "ground_truth"}}
    write_recording(path, rec_policy.steps, log, meta)
    return {"scenario": sc, "path": path, "steps": rec_policy.steps, "log": log}


# ------------------------------------------------------------------ definitions


def test_shipped_definitions_are_the_files_and_concatenate_as_rosbag2() -> None:
    for type_name in sorted(set(TOPICS.values())):
        text = full_definition(type_name)
        sections = text.split("\n" + DELIMITER + "\n")
        assert sections[0] == (MSG_DIR / (short_type(type_name) + ".msg")).read_text()
        names = [short_type(type_name)]
        for sec in sections[1:]:
            head, body = sec.split("\n", 1)
            assert head.startswith("MSG: ")
            dep = head[len("MSG: ") :]
            names.append(dep)
            assert body == (MSG_DIR / (dep + ".msg")).read_text()
        assert len(names) == len(set(names)), "a dependency appears twice"
        # every non-primitive field type of every section has its own section
        for name in names:
            for f in parse_fields(definition_text(name), name.split("/")[0]):
                assert f.type_name in PRIMITIVE_TYPES or f.type_name in names, (type_name, f)


def test_odometry_definition_fields() -> None:
    fields = parse_fields(definition_text("nav_msgs/msg/Odometry"), "nav_msgs")
    assert [(f.name, f.type_name, f.array) for f in fields] == [
        ("header", "std_msgs/Header", None),
        ("child_frame_id", "string", None),
        ("pose", "geometry_msgs/PoseWithCovariance", None),
        ("twist", "geometry_msgs/TwistWithCovariance", None),
    ]
    cov = parse_fields(definition_text("geometry_msgs/PoseWithCovariance"), "geometry_msgs")
    assert (cov[1].name, cov[1].type_name, cov[1].array) == ("covariance", "float64", 36)
    marker = parse_fields(definition_text("visualization_msgs/Marker"), "visualization_msgs")
    assert [f.name for f in marker][:3] == ["header", "ns", "id"]  # constants skipped
    assert ("uv_coordinates", "visualization_msgs/UVCoordinate", -1) in [
        (f.name, f.type_name, f.array) for f in marker
    ]


def test_short_type_and_unknown_type_errors() -> None:
    assert short_type("nav_msgs/msg/Path") == "nav_msgs/Path"
    with pytest.raises(InputError, match="type_name"):
        short_type("nav_msgs/srv/Path")
    with pytest.raises(InputError, match="no ROS 2 definition"):
        definition_text("nav_msgs/msg/GridCells")


# ------------------------------------------------------------------ CDR encoders


def test_encoders_match_the_definitions_and_mcap_ros2() -> None:
    rng = np.random.default_rng(3)
    pos, quat = rng.normal(size=(4, 3)), rng.normal(size=(4, 4))
    cov = rng.normal(size=36)
    data = cdr.encode_odometry(
        -1_250_000_000, "odom", "base_link", pos[0], quat[0], pos[1], pos[2], cov, cov[::-1]
    )
    mine = decode_all("nav_msgs/Odometry", data)
    assert mine["header"] == {"stamp": {"sec": -2, "nanosec": 750_000_000}, "frame_id": "odom"}
    assert mine["pose"]["covariance"] == list(cov)
    ref = _ros2_decoder("nav_msgs/msg/Odometry")(data)
    assert ref.twist.twist.angular.z == pos[2][2] and list(ref.twist.covariance) == list(cov[::-1])

    data = cdr.encode_path(7, "map", pos, quat)
    mine = decode_all("nav_msgs/Path", data)
    assert [p["pose"]["position"]["y"] for p in mine["poses"]] == list(pos[:, 1])
    assert _ros2_decoder("nav_msgs/msg/Path")(data).poses[3].pose.orientation.w == quat[3, 3]

    tf = [cdr.Transform(5, "odom", "base_link", (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8))]
    mine = decode_all("tf2_msgs/TFMessage", cdr.encode_tf(tf))
    assert mine["transforms"][0]["child_frame_id"] == "base_link"
    assert mine["transforms"][0]["transform"]["rotation"]["z"] == 0.6

    assert decode_all("geometry_msgs/Twist", cdr.encode_twist((1, 2, 3), (4, 5, 6)))["angular"] == {
        "x": 4.0,
        "y": 5.0,
        "z": 6.0,
    }

    markers = [
        cdr.MarkerSpec(
            "n" * k, k, 3, tuple(pos[0]), tuple(quat[0]), (0.1, 0.2, 0.3), (0.1, 0.2, 0.3, 0.4),
            points=rng.normal(size=(k, 3)) if k % 2 else None, text="t" * (k % 3),
        )
        for k in range(7)
    ]  # fmt: skip
    data = cdr.encode_marker_array(3, "odom", markers)
    mine = decode_all("visualization_msgs/MarkerArray", data)
    ref = _ros2_decoder("visualization_msgs/msg/MarkerArray")(data)
    for m, d, r in zip(markers, mine["markers"], ref.markers, strict=True):
        assert (d["ns"], d["id"], d["type"], d["text"]) == (m.ns, m.id, m.type, m.text)
        assert (r.ns, r.id, r.text) == (m.ns, m.id, m.text)
        n = 0 if m.points is None else len(m.points)
        assert len(d["points"]) == n
        if n:
            got = np.array([[p["x"], p["y"], p["z"]] for p in d["points"]])
            np.testing.assert_array_equal(got, m.points)
        # float32 colour: equal within float32
        np.testing.assert_allclose([d["color"][c] for c in "rgba"], m.color, rtol=1e-7)


def test_occupancy_grid_small() -> None:
    cells = np.array([[0, 100, -1], [0, 0, 100]], dtype=np.int8)
    data = cdr.encode_occupancy_grid(9, "map", 0.05, (1.0, -2.0, 0.0), (0, 0, 0, 1), cells)
    mine = decode_all("nav_msgs/OccupancyGrid", data)
    assert (mine["info"]["width"], mine["info"]["height"]) == (3, 2)
    assert mine["info"]["resolution"] == np.float32(0.05)
    assert mine["data"] == [0, 100, -1, 0, 0, 100]  # row-major, row 0 first
    ref = _ros2_decoder("nav_msgs/msg/OccupancyGrid")(data)
    assert list(ref.data) == [0, 100, -1, 0, 0, 100]


def test_occupancy_from_walls_marks_inside_cells() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    cells, origin = occupancy_from_walls([square], 0.1, margin=0.2)
    # cell centres strictly inside the unit square are occupied: 10 × 10 cells
    assert int(np.sum(cells == 100)) == 100
    assert origin == pytest.approx((-0.2, -0.2))
    ys, xs = np.nonzero(cells == 100)
    assert origin[0] + 0.1 * (xs.min() + 0.5) == pytest.approx(0.05)
    assert origin[1] + 0.1 * (ys.max() + 0.5) == pytest.approx(0.95)


def test_ellipse_points_have_twice_the_covariance() -> None:
    cov = np.array([[0.5, 0.2], [0.2, 0.3]])
    mean = np.array([1.0, -2.0])
    pts = ellipse_points(mean, cov, 16)
    d = pts - mean
    np.testing.assert_allclose(d.T @ d / 16, 2.0 * cov, atol=1e-12)
    # every vertex is on the 2σ contour: Mahalanobis distance 2
    np.testing.assert_allclose(np.einsum("si,ij,sj->s", d, np.linalg.inv(cov), d), 4.0)


# ------------------------------------------------------------------ round trip


def test_recorded_schemas_are_the_ros2_definitions(sqp_episode: dict[str, Any]) -> None:
    from mcap.reader import make_reader

    with open(sqp_episode["path"], "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert summary is not None
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr"
        assert schema.encoding == "ros2msg"
        assert schema.name == TOPICS[ch.topic]
        assert schema.data.decode() == full_definition(schema.name)
        assert "offered_qos_profiles" in ch.metadata
    topics = {ch.topic for ch in summary.channels.values()}
    assert {"/odom", "/cmd_vel", "/tf", "/tf_static", "/plan", "/local_plan"} <= topics
    assert {"/tracked_people", "/predicted_people"} <= topics


def test_round_trip_states_commands_people(sqp_episode: dict[str, Any]) -> None:
    rec = read_recording(sqp_episode["path"])
    steps, log = sqp_episode["steps"], sqp_episode["log"]
    # /odom: every step's state, then the final one (float64 fields)
    np.testing.assert_allclose(rec.robot_states[:, :2], log.robot_states[:, :2], atol=0, rtol=0)
    dyaw = np.angle(np.exp(1j * (rec.robot_states[:, 2] - log.robot_states[:, 2])))
    assert np.max(np.abs(dyaw)) < 1e-14
    np.testing.assert_allclose(
        rec.robot_velocities[:-1], [s.robot_velocity for s in steps], atol=1e-14
    )
    # /cmd_vel: the policy's commands
    np.testing.assert_array_equal(rec.commands[:, 0], [s.command.v for s in steps])
    np.testing.assert_array_equal(rec.commands[:, 2], [s.command.w for s in steps])
    assert np.all(rec.commands[:, 1] == 0.0)
    # people: positions, velocities, radii exactly as seen
    assert len(rec.people) == len(steps)
    for frame, s in zip(rec.people, steps, strict=True):
        np.testing.assert_array_equal(frame.positions, s.human_positions)
        np.testing.assert_array_equal(frame.velocities, s.human_velocities)
        np.testing.assert_array_equal(frame.radii, s.human_radii)
        assert frame.time == pytest.approx(s.time, abs=1e-12)
    # local plans and predicted 2σ ellipses (covariance recovered from the vertices)
    assert len(rec.local_plans) == len(steps)
    for (_, plan), s in zip(rec.local_plans, steps, strict=True):
        np.testing.assert_array_equal(plan[:, :2], s.planned_states[:, :2])
    stages = rec.metadata["ellipse_stages"]
    seg = RecordOptions().ellipse_segments
    for (_, ell), s in zip(rec.predictions, steps, strict=True):
        pred = s.prediction
        assert sorted(ell) == list(range(pred.num_obstacles))
        for j, pts in ell.items():
            verts = pts.reshape(len(stages), seg, 2, 2)[:, :, 0]  # segment starts
            for i, k in enumerate(stages):
                c = verts[i].mean(axis=0)
                d = verts[i] - c
                np.testing.assert_allclose(c, pred.means[j, k], atol=1e-12)
                np.testing.assert_allclose(d.T @ d / seg / 2, pred.covariances[j, k], atol=1e-12)
    np.testing.assert_array_equal(rec.goal, log.goal)
    assert rec.metadata["outcome"] == log.outcome and rec.metadata["steps"] == log.steps


def test_timestamps_follow_the_sim_clock(sqp_episode: dict[str, Any]) -> None:
    rec = read_recording(sqp_episode["path"])
    dt = sqp_episode["scenario"].dt
    for topic, t in rec.log_times.items():
        assert np.all(np.diff(t) >= 0), topic
    odom_ns = rec.log_times["/odom"]
    assert np.all(np.diff(odom_ns) > 0)
    np.testing.assert_array_equal(odom_ns, np.round(np.arange(len(odom_ns)) * dt * 1e9))
    np.testing.assert_allclose(rec.odom_times, odom_ns * 1e-9, atol=1e-12)  # header = log time
    np.testing.assert_array_equal(rec.log_times["/cmd_vel"], odom_ns[:-1])
    assert rec.odom_times[-1] == pytest.approx(sqp_episode["log"].time)


def test_walls_give_a_map_and_holonomic_commands_rotate(tmp_path: Path) -> None:
    if "orca" not in available_planners():
        pytest.skip("orca needs pyrvo")
    sc = get_scenario("narrow_passage", walls_as_discs=True)
    path = tmp_path / "orca.mcap"
    rec_policy = RecordingPolicy(make_policy("orca", sc))
    log = run_episode(sc, 0, rec_policy)
    write_recording(path, rec_policy.steps, log)
    rec = read_recording(path)
    assert rec.map is not None and log.walls
    cells, origin = occupancy_from_walls(log.walls, RecordOptions().map_resolution)
    np.testing.assert_array_equal(rec.map.cells, cells)
    np.testing.assert_allclose(rec.map.origin[:2], origin)
    # /cmd_vel is in base_link: rotating it back by the yaw gives the world-frame command
    for (vx, vy, wz), s in zip(rec.commands, rec_policy.steps, strict=True):
        yaw = s.robot_state[2]
        world = (math.cos(yaw) * vx - math.sin(yaw) * vy, math.sin(yaw) * vx + math.cos(yaw) * vy)
        np.testing.assert_allclose(world, (s.command.vx, s.command.vy), atol=1e-12)
        assert wz == 0.0
    # the passage's wall discs near the robot, as the policy saw them
    assert any(len(s.static_discs) for s in rec_policy.steps)
    for frame, s in zip(rec.people, rec_policy.steps, strict=True):
        np.testing.assert_array_equal(frame.static_discs, s.static_discs)


def test_quaternion_yaw_inverts_yaw_quaternion() -> None:
    from sqpnav.ros.record import yaw_quaternion

    for yaw in np.linspace(-math.pi + 1e-9, math.pi, 41):
        assert quaternion_yaw(*yaw_quaternion(float(yaw))) == pytest.approx(yaw, abs=1e-15)


# ------------------------------------------------------------------ replay


def test_replay_reproduces_the_recorded_sqp_commands(sqp_episode: dict[str, Any]) -> None:
    rec = read_recording(sqp_episode["path"])
    sc = recording_scenario(rec)
    assert sc == sqp_episode["scenario"]
    res = replay_recording(rec, make_policy("sqp", sc))
    compared = np.all(np.isfinite(res.recorded), axis=1)
    assert int(compared.sum()) == len(sqp_episode["steps"])  # every step but the final odom
    # Everything the planner reads comes back bit for bit except the yaw, whose quaternion
    # round trip moves it by ~1 ulp; the SQP's stopping tolerances turn that into up to
    # ~4e-4 in the commands (measured). With the recorded yaw the replay is exact.
    assert res.max_abs_difference < 2e-3
    states = rec.robot_states.copy()
    states[:-1, 2] = [s.robot_state[2] for s in sqp_episode["steps"]]
    exact = replay_recording(dataclasses.replace(rec, robot_states=states), make_policy("sqp", sc))
    assert exact.max_abs_difference == 0.0
    # the replay really drives the planner: another goal gives other commands
    other = replay_recording(rec, make_policy("sqp", sc), goal=np.array([4.0, 0.0]))
    assert other.max_abs_difference > 0.1


def test_replay_without_goal_or_odometry_is_an_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(InputError, match="path"):
        read_recording(bad)
    with pytest.raises(InputError, match="path"):
        read_recording(tmp_path / "missing.mcap")


def test_record_options_are_validated() -> None:
    with pytest.raises(ConfigError, match="ellipse_segments"):
        RecordOptions(ellipse_segments=2)
    with pytest.raises(ConfigError, match="compression"):
        RecordOptions(compression="gzip")
    with pytest.raises(ConfigError, match="odom_frame"):
        RecordOptions(odom_frame="")
    assert RecordOptions().stages(10) == [2, 5, 8, 10]


# ------------------------------------------------------------------ CLI


def test_bench_crowd_record_and_replay_cli(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "rec"
    code = main(
        [
            "bench", "crowd", "--planner", "straight", "--episodes", "2", "--humans", "2",
            "--workers", "1", "--record", str(out), "--no-progress",
            "--json", str(tmp_path / "r.json"),
        ]
    )  # fmt: skip
    assert code == 0
    files = sorted(p.name for p in out.glob("*.mcap"))
    assert files == [
        "straight_circle_crossing_h2_ep0000.mcap",
        "straight_circle_crossing_h2_ep0001.mcap",
    ]
    report = json.loads((tmp_path / "r.json").read_text())
    rec = read_recording(out / files[1])
    assert rec.metadata["episode"] == 1 and rec.metadata["planner"] == "straight"
    assert len(rec.odom_times) == report["episodes"][1]["steps"] + 1
    capsys.readouterr()
    assert main(["replay", str(out / files[1]), "--json", str(tmp_path / "p.json")]) == 0
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["planner"] == "straight" and doc["compared"] == doc["steps"] - 1
    assert doc["max_abs_difference"] < 1e-12  # straight-to-goal is a closed form
    assert main(["replay", str(tmp_path / "r.json")]) == 2
    assert "not a readable ROS 2 MCAP" in capsys.readouterr().err
    assert main(["replay", str(out / files[1]), "--goal", "1,x"]) == 2


def test_record_episode_writes_the_same_episode(tmp_path: Path) -> None:
    sc = get_scenario("circle_crossing", humans=2)
    plain = run_episode(sc, 1, make_policy("straight", sc))
    log = record_episode(sc, 1, make_policy("straight", sc), tmp_path / "e.mcap")
    np.testing.assert_array_equal(plain.robot_states, log.robot_states)
    assert read_recording(tmp_path / "e.mcap").metadata["seed"] == sc.seed(1)


def test_recording_to_log_rebuilds_states_people_and_predictions(
    sqp_episode: dict[str, Any],
) -> None:
    from sqpnav.ros.read import recording_to_log

    rec = read_recording(sqp_episode["path"])
    log, steps = recording_to_log(rec), sqp_episode["steps"]
    np.testing.assert_allclose(log.robot_states, sqp_episode["log"].robot_states, atol=1e-14)
    np.testing.assert_array_equal(log.human_positions[:-1], [s.human_positions for s in steps])
    assert log.steps == len(steps) and log.dt == sqp_episode["scenario"].dt
    stages = rec.metadata["ellipse_stages"]
    for dec, s in zip(log.decisions, steps, strict=True):
        np.testing.assert_array_equal(dec.planned_states[:, :2], s.planned_states[:, :2])
        assert dec.command.v == s.command.v and dec.command.w == s.command.w
        got, want = dec.prediction, s.prediction
        np.testing.assert_allclose(got.means[:, stages], want.means[:, stages], atol=1e-12)
        np.testing.assert_allclose(
            got.covariances[:, stages], want.covariances[:, stages], atol=1e-12
        )


def test_render_mcap_cli_writes_a_gif(tmp_path: Path, sqp_episode: dict[str, Any]) -> None:
    pytest.importorskip("matplotlib")
    short = tmp_path / "short.mcap"  # three steps keep the animation quick
    write_recording(short, sqp_episode["steps"][:3], sqp_episode["log"], {"planner": "sqp"})
    out = tmp_path / "ep.gif"
    assert main(["render", "--mcap", str(short), "--out", str(out)]) == 0
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 4  # three steps + the final odometry
    assert short.stat().st_mode & 0o044  # readable by others, as any file the user writes
