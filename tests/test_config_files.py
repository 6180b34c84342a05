"""Configuration files: YAML/TOML round trips, one-line errors naming the key, --config/--set."""

from __future__ import annotations

import dataclasses
import json

import pytest

from sqpnav.baselines.sampling import SamplingConfig
from sqpnav.cli import main
from sqpnav.cli.main import build_parser
from sqpnav.cli.parameters import _commands
from sqpnav.config import CostWeights, PlannerConfig, SQPSettings
from sqpnav.config_files import (
    config_from_dict,
    config_to_dict,
    dump_parameters,
    load_config,
    load_parameters,
    parse_set_options,
    save_config,
)
from sqpnav.errors import ConfigError
from sqpnav.risk.allocation import RiskConfig
from sqpnav.sim.adapters import CrowdMotionModel
from sqpnav.sim.crowd import OrcaParams, SocialForceParams
from sqpnav.sim.guarantee import GuaranteeConfig
from sqpnav.sim.scenarios import get_scenario
from sqpnav.sim.sensing import SensingConfig
from sqpnav.tracking.kalman import ProcessNoise
from sqpnav.tracking.tracker import TrackerConfig

#: a planner config far from the defaults in every kind of field
CUSTOM = PlannerConfig(
    horizon=17,
    dt=0.2,
    delta=0.003,
    v_bounds=(-0.25, 0.9),
    a_max=None,
    alpha_max=3.5,
    solver="osqp",
    solver_mode="session",
    tolerance="high",
    weights=CostWeights(position=2.5, control=(0.1, 0.2), slack_linear=123.0),
    sqp=SQPSettings(line_search=False, backtracking=(1.0, 0.3), multistart_backoff=4),
    risk_allocation="geometric",
    delta_total=0.05,
    risk_gamma=1.1,
    max_obstacles=7,
    prune_unreachable=False,
)

#: a default instance of every config dataclass (each built by its constructor)
DEFAULTS = [
    PlannerConfig(),
    CostWeights(),
    SQPSettings(),
    RiskConfig(),
    SensingConfig(),
    GuaranteeConfig(),
    get_scenario("circle_crossing"),
    get_scenario("corridor"),
    SamplingConfig(),
    TrackerConfig(),
    ProcessNoise(),
    OrcaParams(),
    SocialForceParams(),
    CrowdMotionModel(),
]


def _perturbed(cfg):
    """A copy with every float field scaled by 1.25 and every flag flipped, where valid."""
    out = cfg
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        for new in [not v] if isinstance(v, bool) else [v * 1.25] if isinstance(v, float) else []:
            try:
                out = dataclasses.replace(out, **{f.name: new})
            except (ConfigError, ValueError):
                pass
    return out


@pytest.mark.parametrize("suffix", [".yaml", ".toml"])
def test_custom_planner_config_round_trips_identically(tmp_path, suffix):
    path = tmp_path / f"planner{suffix}"
    save_config(CUSTOM, path, "planner")
    back = load_config(PlannerConfig, path, "planner")
    assert back == CUSTOM
    assert back.a_max is None and back.sqp.line_search is False
    assert isinstance(back.v_bounds, tuple) and isinstance(back.sqp.backtracking, tuple)
    assert config_to_dict(back) == config_to_dict(CUSTOM)


@pytest.mark.parametrize("suffix", [".yaml", ".toml"])
@pytest.mark.parametrize("cfg", DEFAULTS, ids=lambda c: type(c).__name__)
def test_every_config_dataclass_round_trips(tmp_path, suffix, cfg):
    changed = _perturbed(cfg)
    for value in (cfg, changed):
        path = tmp_path / f"c{suffix}"
        save_config(value, path, "section")
        assert load_config(type(value), path, "section") == value
    if type(cfg) is not ProcessNoise:  # ProcessNoise has no float or flag that may change alone
        assert changed != cfg  # the perturbation really exercised the fields


def test_yaml_file_written_by_hand(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(
        "planner:\n"
        "  horizon: 30\n"
        "  a_max: null\n"
        "  v_bounds: [0, 1.0]\n"
        "  weights:\n"
        "    terminal: 1e-1\n"  # PyYAML reads 1e-1 as a string: converted for a float field
        "  sqp:\n"
        "    multistart: false\n"
    )
    cfg = load_config(PlannerConfig, path, "planner")
    assert cfg == PlannerConfig(
        horizon=30,
        a_max=None,
        v_bounds=(0.0, 1.0),
        weights=CostWeights(terminal=0.1),
        sqp=SQPSettings(multistart=False),
    )


def test_instance_base_is_overridden_field_by_field():
    sc = config_from_dict(get_scenario("square_crossing"), {"humans": 9}, "scenario")
    assert sc == get_scenario("square_crossing", humans=9)
    nested = config_from_dict(CUSTOM, {"weights": {"terminal": 2.0}}, "planner")
    assert nested.weights == dataclasses.replace(CUSTOM.weights, terminal=2.0)
    assert nested.horizon == CUSTOM.horizon


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"delta": 0.7}, "planner.delta: must be in (0, 0.5], got 0.7"),
        ({"dleta": 0.1}, "unknown key 'planner.dleta' (did you mean 'planner.delta'?)"),
        ({"horizon": 0}, "planner.horizon: must be a positive integer, got 0"),
        ({"weights": {"position": -1}}, "planner.weights.position: must be >= 0, got -1"),
        ({"weights": {"postion": 1}}, "(did you mean 'planner.weights.position'?)"),
        ({"sqp": {"backtracking": [2.0]}}, "planner.sqp.backtracking: must be a non-empty"),
        ({"sqp": 3}, "planner.sqp: must be an SQPSettings, got 3"),
        ({"solver_mode": "fast"}, "planner.solver_mode: must be 'auto', 'session' or"),
        ({"dt": "abc"}, "planner.dt: must be a number, got 'abc'"),
        ({"risk_allocation": "uniform"}, "planner.delta_total: is required for allocation"),
    ],
)
def test_bad_key_or_value_is_one_line_naming_it(data, message):
    with pytest.raises(ConfigError) as err:
        config_from_dict(PlannerConfig, data, "planner")
    text = str(err.value)
    assert message in text
    assert "\n" not in text


def test_file_errors_name_file_and_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("planner:\n  delta: 0.7\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: planner.delta: must be in \(0, 0.5\]"):
        load_config(PlannerConfig, path, "planner")
    path.write_text("planner: [1, 2\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_parameters(path)
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must be a mapping of sections, got list"):
        load_parameters(path)
    toml = tmp_path / "bad.toml"
    toml.write_text("[planner\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_parameters(toml)
    with pytest.raises(ConfigError, match="unknown format"):
        load_parameters(tmp_path / "x.json")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ConfigError, match="no section 'planner'"):
        load_config(PlannerConfig, empty, "planner")
    assert load_config(PlannerConfig, empty, "planner", strict=False) == PlannerConfig()


def test_set_items_are_yaml_values():
    doc = parse_set_options(
        ["planner.delta=0.02", "planner.sqp.multistart=false", "planner.a_max=null",
         "planner.v_bounds=[0, 0.8]", "sensing.mode=tracker", "planner.delta=1e-3"]
    )  # fmt: skip
    assert doc == {
        "planner": {
            "delta": "1e-3",  # YAML 1.1 reads 1e-3 as a string; the float field converts it
            "sqp": {"multistart": False},
            "a_max": None,
            "v_bounds": [0, 0.8],
        },
        "sensing": {"mode": "tracker"},
    }
    assert config_from_dict(PlannerConfig, doc["planner"], "planner").delta == 1e-3
    for bad in ("planner.delta", "=3", "planner..delta=1"):
        with pytest.raises(ConfigError, match="--set: expected KEY=VALUE"):
            parse_set_options([bad])


def test_dump_parameters_toml_spells_none(tmp_path):
    path = tmp_path / "p.toml"
    dump_parameters({"planner": {"a_max": None}}, path)
    assert 'a_max = "none"' in path.read_text()
    assert load_config(PlannerConfig, path, "planner").a_max is None


# ---------------------------------------------------------------- the command line


def test_every_command_takes_config_and_set():
    commands = _commands(build_parser())
    assert {("demo",), ("bench", "qp"), ("bench", "plan"), ("bench", "crowd")} <= set(commands)
    for path, parser in commands.items():
        dests = {a.dest for a in parser._actions}
        assert {"config_file", "set_items"} <= dests, path


def _one_line_error(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err, err
    assert len(err.splitlines()) == 1


def test_precedence_defaults_file_set_explicit(tmp_path, capsys):
    path = tmp_path / "p.yaml"
    path.write_text("planner: {horizon: 12, delta: 0.02}\ndemo: {max_steps: 2, q_vel: 0.1}\n")
    out = tmp_path / "d.json"
    argv = ["demo", "--quiet", "--config", str(path), "--json", str(out)]
    main([*argv, "--set", "planner.delta=0.03", "--set", "demo.max_steps=3", "--horizon", "8"])
    cfg = json.loads(out.read_text())["config"]
    assert cfg["planner"]["horizon"] == 8  # explicit option > file
    assert cfg["planner"]["delta"] == 0.03  # --set > file
    assert cfg["options"]["max_steps"] == 3 and cfg["options"]["q_vel"] == 0.1
    assert cfg["planner"]["weights"] == config_to_dict(CostWeights())  # defaults
    assert cfg["options"]["horizon"] == 8 and cfg["options"]["delta"] == 0.03
    assert json.loads(out.read_text())["steps"] == 3
    assert cfg["config_file"] == str(path) and cfg["set"][0] == "planner.delta=0.03"


def test_demo_set_reaches_the_planner(tmp_path, capsys):
    out = tmp_path / "d.json"
    base = ["demo", "--quiet", "--max-steps", "1", "--json", str(out)]
    main([*base, "--set", "planner.weights.terminal=7.5", "--set", "planner.sqp.multistart=no"])
    cfg = json.loads(out.read_text())["config"]["planner"]
    assert cfg["weights"]["terminal"] == 7.5 and cfg["sqp"]["multistart"] is False
    _one_line_error(capsys, [*base, "--set", "planner.delta=0.7"], "planner.delta: must be in")
    _one_line_error(capsys, [*base, "--set", "demo.max_step=3"], "(did you mean 'demo.max_steps'?)")
    _one_line_error(capsys, [*base, "--set", "plannr.delta=3"], "(did you mean 'planner'?)")
    _one_line_error(capsys, [*base, "--set", "demo.max_steps=0"], "demo.max_steps: must be an")


def test_bench_plan_set(tmp_path, capsys):
    out = tmp_path / "p.json"
    argv = ["bench", "plan", "--steps", "2", "--mode", "rti", "--obstacles", "2", "--horizon",
            "10", "--no-progress", "--json", str(out)]  # fmt: skip
    sets = ["--set", "planner.sqp.line_search=false", "--set", "planner.delta=0.05"]
    assert main([*argv, *sets]) == 0
    doc = json.loads(out.read_text())
    assert doc["config"]["planner"]["sqp"]["line_search"] is False
    assert doc["config"]["options"]["line_search"] == "off"
    assert doc["config"]["planner"]["delta"] == 0.05
    _one_line_error(capsys, [*argv, "--set", "planner.sqp.armijo=-1"], "planner.sqp.armijo: must")
    _one_line_error(capsys, [*argv, "--set", "bench.plan.steps=0"], "bench.plan.steps: must be")


def test_bench_plan_base_config_reaches_the_planner():
    from sqpnav.bench.plan import time_closed_loop

    rows = [
        time_closed_loop(10, 2, 1, 1, prune=False, base=PlannerConfig(delta=d), record=True)
        for d in (0.01, 0.2)
    ]
    # the first QP differs only by z = Φ⁻¹(1 − δ)·s in the chance rows' lower bounds
    (qp_a, _, _), (qp_b, _, _) = rows[0]["calls"][0], rows[1]["calls"][0]
    assert (qp_a.q == qp_b.q).all() and qp_a.c_lower.shape == qp_b.c_lower.shape
    assert (qp_a.c_lower >= qp_b.c_lower).all() and (qp_a.c_lower > qp_b.c_lower).any()


def test_bench_qp_set(tmp_path, capsys):
    out = tmp_path / "q.json"
    argv = ["bench", "qp", "--no-progress", "--no-cross-check", "--json", str(out)]
    code = main(
        [*argv, "--set", "bench.qp.quick=true", "--set", "bench.qp.solver=[piqp]",
         "--set", "bench.qp.preset=default", "--set", "bench.qp.limit=1"]
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    assert {r["solver"] for r in doc["results"]} == {"piqp"} and len(doc["results"]) == 1
    assert doc["config"]["options"]["limit"] == 1 and doc["config"]["options"]["quick"] is True
    _one_line_error(capsys, [*argv, "--set", "bench.qp.limit=0"], "bench.qp.limit: must be")
    _one_line_error(capsys, [*argv, "--set", "bench.qp.quick=3"], "must be true or false")


def test_bench_crowd_set(tmp_path, capsys):
    out = tmp_path / "c.json"
    argv = ["bench", "crowd", "--episodes", "1", "--no-progress", "--json", str(out)]
    code = main(
        [*argv, "--planner", "sqp", "--set", "scenario.humans=2", "--set", "sensing.q_pos=0.07",
         "--set", "planner.delta=0.05", "--set", "bench.crowd.workers=1"]
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    cfg = doc["config"]
    assert doc["summary"][0]["humans"] == 2 and cfg["scenarios"][0]["humans"] == 2
    assert cfg["sensing"]["q_pos"] == 0.07
    (pc,) = cfg["planner_configs"].values()
    assert pc["delta"] == 0.05 and pc["dt"] == 0.25  # the scenario's dt is kept
    _one_line_error(capsys, [*argv, "--set", "sensing.q_pos=-1"], "sensing.q_pos: must be >= 0")
    _one_line_error(capsys, [*argv, "--set", "scenario.humanz=2"], "'scenario.humans'")
    _one_line_error(capsys, [*argv, "--set", "planner.horizon=0"], "planner.horizon: must be")


def test_bench_guarantee_set(tmp_path, capsys):
    out = tmp_path / "g.json"
    argv = ["bench", "guarantee", "--no-progress", "--json", str(out)]
    small = ["--set", "guarantee.episodes=1", "--set", "guarantee.max_steps=2",
             "--set", "guarantee.samples=10", "--set", "guarantee.humans=1"]  # fmt: skip
    main([*argv, *small])
    doc = json.loads(out.read_text())
    assert doc["config"]["max_steps"] == 2 and doc["config"]["guarantee"]["samples"] == 10
    assert doc["episodes"] == 1
    _one_line_error(capsys, [*argv, "--set", "guarantee.delta=0.9"], "guarantee.delta: must be")


def test_render_set(tmp_path, capsys):
    argv = ["render", "--planner", "straight", "--out", str(tmp_path / "e.gif")]
    _one_line_error(capsys, [*argv, "--set", "scenario.dt=-1"], "scenario.dt: must be > 0")
    _one_line_error(capsys, [*argv, "--set", "render.fps=0"], "render.fps: must be an integer")


def test_replay_set(tmp_path, capsys):
    pytest.importorskip("mcap_ros2")
    rec = tmp_path / "rec"
    argv = ["bench", "crowd", "--planner", "straight", "--episodes", "1", "--humans", "1",
            "--workers", "1", "--record", str(rec), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    (mcap,) = rec.glob("*.mcap")
    out = tmp_path / "p.json"
    replay = ["replay", str(mcap), "--planner", "sqp", "--json", str(out)]
    assert main([*replay, "--set", "planner.delta=0.05", "--set", "replay.dt=0.25"]) == 0
    cfg = json.loads(out.read_text())["config"]
    assert cfg["planner"]["delta"] == 0.05 and cfg["options"]["dt"] == 0.25
    _one_line_error(capsys, [*replay, "--set", "planner.delta=0.9"], "planner.delta: must be")
