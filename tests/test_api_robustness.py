"""Robustness of the public API: bad input, no mutation, no aliasing, solver failures.

Every test here states a behaviour a user relies on and can fail: errors name
the field and the value before any solver runs; inputs (read-only ones
included) are never modified; returned arrays are the caller's own; a solver
that raises, fails or returns garbage gives a fallback status and a finite
control.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import corridor_prediction

from sqpnav import (
    ConfigError,
    CostWeights,
    GaussianPrediction,
    InputError,
    MixturePrediction,
    Planner,
    PlannerConfig,
    PlanStatus,
    SQPSettings,
)
from sqpnav.models import Unicycle
from sqpnav.planner import PlannerMemory
from sqpnav.solvers import QPResult, SolveStatus

N = 10  # a short horizon keeps these tests fast
GOAL = np.array([5.0, 0.0])


def _read_only(a) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _planner(**kw) -> Planner:
    return Planner(PlannerConfig(horizon=kw.pop("horizon", N), **kw))


class _Recorder:
    """Wraps a backend and counts its solves and resets."""

    def __init__(self, inner):
        self.inner, self.name, self.persistent = inner, inner.name, inner.persistent
        self.solves = self.resets = 0

    def solve(self, qp, warm=None):
        self.solves += 1
        return self.inner.solve(qp, warm)

    def reset(self):
        self.resets += 1
        self.inner.reset()


class _Raising:
    name, persistent = "raising", True

    def __init__(self):
        self.resets = 0

    def solve(self, qp, warm=None):
        raise RuntimeError("solver exploded")

    def reset(self):
        self.resets += 1


class _Returning:
    """A backend that claims success with a given (bad) solution."""

    name, persistent = "returning", False

    def __init__(self, make):
        self.make = make

    def solve(self, qp, warm=None):
        return self.make(qp)

    def reset(self):
        pass


def _nan_solution(qp):
    return QPResult(np.full(qp.n, np.nan), SolveStatus.SOLVED, "nan")


def _one_inf(qp):
    z = np.zeros(qp.n)
    z[qp.n // 2] = np.inf
    return QPResult(z, SolveStatus.SOLVED_INACCURATE, "inf")


def _wrong_size(qp):
    return QPResult(np.zeros(3), SolveStatus.SOLVED, "short")


def _missing(qp):
    return QPResult(None, SolveStatus.SOLVED, "missing")


def _not_a_result(qp):
    return {"x": np.zeros(qp.n)}


# ------------------------------------------------------------------ solver failures
@pytest.mark.parametrize("max_iterations", [1, 10])
def test_a_backend_that_raises_gives_the_shifted_plan_and_the_error_text(max_iterations):
    planner = _planner(max_iterations=max_iterations)
    pred = corridor_prediction(horizon=N)
    first = planner.plan(np.zeros(3), GOAL, pred)
    assert first.status is PlanStatus.SOLVED
    real, broken = planner.backend, _Raising()
    planner.backend = broken
    res = planner.plan(first.states[1], GOAL, pred)
    assert res.status is PlanStatus.FALLBACK_SHIFTED
    np.testing.assert_array_equal(res.control, first.controls[1])
    assert res.qp_status is SolveStatus.NUMERICAL_ERROR
    assert "RuntimeError: solver exploded" in res.extras["qp_error"]
    assert broken.resets >= 1  # the session is reset after it raised
    # the plan is the shifted one, rolled out from the current state
    np.testing.assert_allclose(
        res.states, Unicycle().rollout(first.states[1], res.controls, planner.config.dt)
    )
    planner.backend = real  # the planner recovers once the solver works again
    again = planner.plan(res.states[1], GOAL, pred)
    assert again.status is PlanStatus.SOLVED and "qp_error" not in again.extras


def test_a_backend_that_raises_on_the_first_call_brakes_within_the_rate_limit():
    cfg = PlannerConfig(horizon=N, a_max=1.0, alpha_max=2.0)
    planner = Planner(cfg)
    planner.backend = _Raising()
    res = planner.plan(
        np.zeros(3), GOAL, corridor_prediction(horizon=N), previous_control=[0.9, -0.5]
    )
    assert res.status is PlanStatus.FALLBACK_BRAKE
    # braking: v and ω each move toward 0 by at most the acceleration limit per step
    np.testing.assert_allclose(res.control, [0.9 - 1.0 * cfg.dt, -0.5 + 2.0 * cfg.dt])
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.margins))
    assert res.slacks.shape == (N, 2) and not res.slacks.any()


@pytest.mark.parametrize(
    ("make", "why"),
    [
        (_nan_solution, "non-finite solution"),
        (_one_inf, "non-finite solution"),
        (_wrong_size, "shape (3,)"),
        (_missing, "no solution"),
        (_not_a_result, "not a QPResult"),
    ],
)
@pytest.mark.parametrize("max_iterations", [1, 10])
def test_garbage_from_a_backend_is_rejected_and_a_finite_fallback(make, why, max_iterations):
    planner = _planner(max_iterations=max_iterations)
    pred = corridor_prediction(horizon=N)
    first = planner.plan(np.zeros(3), GOAL, pred)
    planner.backend = _Returning(make)
    res = planner.plan(first.states[1], GOAL, pred)
    assert res.status.is_fallback
    assert res.qp_status is SolveStatus.REJECTED
    assert why in res.extras["qp_error"]
    assert np.all(np.isfinite(res.control)) and np.all(np.isfinite(res.controls))
    # a second failing step still has a plan to fall back on, never NaN
    res2 = planner.plan(res.states[1], GOAL, pred)
    assert res2.status.is_fallback and np.all(np.isfinite(res2.control))


# ------------------------------------------------------------------ aliasing
@pytest.mark.parametrize("solver", ["osqp", "proxqp", "clarabel", "piqp"])
@pytest.mark.parametrize("max_iterations", [1, 10])
def test_mutating_a_result_does_not_change_the_next_plan(solver, max_iterations):
    """In RTI the controls were a view of the QP solution kept as the warm start."""
    pred = corridor_prediction(horizon=N)
    a = _planner(solver=solver, max_iterations=max_iterations)
    b = _planner(solver=solver, max_iterations=max_iterations)
    ra, rb = a.plan(np.zeros(3), GOAL, pred), b.plan(np.zeros(3), GOAL, pred)
    x1 = rb.states[1].copy()
    for arr in (ra.control, ra.states, ra.controls, ra.margins, ra.deltas, ra.slacks):
        arr[...] = 123.0
    ra.timings.clear()
    na, nb = a.plan(x1, GOAL, pred), b.plan(x1, GOAL, pred)
    np.testing.assert_array_equal(na.controls, nb.controls)
    np.testing.assert_array_equal(na.margins, nb.margins)


def test_a_result_does_not_change_when_the_planner_plans_again():
    planner = _planner(solver="osqp", max_iterations=1)
    pred = corridor_prediction(horizon=N)
    res = planner.plan(np.zeros(3), GOAL, pred)
    kept = {k: getattr(res, k).copy() for k in ("control", "states", "controls", "margins")}
    x = res.states[1]
    for _ in range(3):
        x = planner.plan(x, GOAL, pred).states[1]
    for k, v in kept.items():
        np.testing.assert_array_equal(getattr(res, k), v)


def test_memory_snapshots_are_frozen_and_restore_copies():
    planner = _planner(solver="osqp")  # OSQP sessions warm start from the kept solution
    pred = corridor_prediction(horizon=N)
    planner.plan(np.zeros(3), GOAL, pred)
    snap = planner.memory()
    prev = snap.previous_controls.copy()
    assert not snap.previous_controls.flags.writeable
    assert not snap.previous_control.flags.writeable
    assert snap.warm_start is not None  # an OSQP session keeps its QP solution
    z = snap.warm_start.z.copy()
    planner.plan(np.array([0.05, 0.0, 0.0]), GOAL, pred)  # later plans leave the snapshot alone
    np.testing.assert_array_equal(snap.previous_controls, prev)
    assert not snap.warm_start.z.flags.writeable
    np.testing.assert_array_equal(snap.warm_start.z, z)
    # a hand-built memory: changing its arrays after restore changes nothing
    mine = np.tile([0.5, 0.0], (N, 1))
    u = np.array([0.5, 0.0])
    planner = _planner()  # fresh solver sessions on both sides
    planner.restore(PlannerMemory(mine, u, None))
    ref = _planner()
    ref.restore(PlannerMemory(mine.copy(), u.copy(), None))
    mine[:] = 9.0
    u[:] = 9.0
    x = np.array([0.1, 0.0, 0.0])
    np.testing.assert_array_equal(
        planner.plan(x, GOAL, pred).controls, ref.plan(x, GOAL, pred).controls
    )


@pytest.mark.parametrize(
    ("memory", "match"),
    [
        (
            PlannerMemory(np.zeros((N + 1, 2)), np.zeros(2), None),
            r"previous_controls must have shape \(10, 2\)",
        ),
        (
            PlannerMemory(np.full((N, 2), np.nan), np.zeros(2), None),
            "previous_controls must be finite",
        ),
        (PlannerMemory(None, np.zeros(3), None), r"previous_control must have shape \(2,\)"),
        (
            PlannerMemory(None, np.zeros(2), "warm"),
            "memory.warm_start must be a WarmStart or None, got str",
        ),
    ],
)
def test_restore_rejects_a_malformed_memory(memory, match):
    with pytest.raises(InputError, match=match):
        _planner().restore(memory)


# ------------------------------------------------------------------ inputs
def test_read_only_inputs_are_accepted_and_nothing_is_mutated():
    pred = corridor_prediction(horizon=N)
    args = {
        "state": _read_only([0.1, -0.1, 0.05]),
        "goal": _read_only(GOAL),
        "reference": _read_only(np.linspace([0.0, 0.0], GOAL, N + 1)),
        "previous_control": _read_only([0.3, 0.0]),
        "robot_covariance": _read_only(np.diag([0.01, 0.02])),
        "deltas": _read_only(np.full((N, 2), 0.02)),
    }
    before = {k: v.copy() for k, v in args.items()}
    means, covs = pred.means.copy(), pred.covariances.copy()
    res = _planner().plan(prediction=pred, **args)
    assert res.status is PlanStatus.SOLVED
    for k, v in args.items():
        np.testing.assert_array_equal(v, before[k])
        assert not v.flags.writeable
    np.testing.assert_array_equal(pred.means, means)
    np.testing.assert_array_equal(pred.covariances, covs)
    np.testing.assert_array_equal(res.deltas, 0.02)
    # the result is the same as from writable copies
    again = _planner().plan(prediction=pred, **{k: v.copy() for k, v in before.items()})
    np.testing.assert_array_equal(res.controls, again.controls)


def test_read_only_prediction_inputs_are_accepted_and_copied():
    base = corridor_prediction(horizon=N)
    means, covs, radii = (_read_only(a) for a in (base.means, base.covariances, base.radii))
    pred = GaussianPrediction(means, covs, radii)
    assert pred.means is not means and pred.means.base is not means
    w = _read_only([[0.6, 0.4], [1.0, 0.0]])
    mix = MixturePrediction(
        w, np.stack([means, means + 0.1], axis=1), np.stack([covs, covs], axis=1), radii
    )
    np.testing.assert_array_equal(mix.weights, w)
    res = _planner().plan(np.zeros(3), GOAL, mix)
    assert res.status is PlanStatus.SOLVED and res.margins.shape == (N, 2)


def _empty_mixture(strategy):
    return MixturePrediction(
        np.zeros((0, 2)), np.zeros((0, 2, N + 1, 2)), np.zeros((0, 2, N + 1, 2, 2)), []
    )


@pytest.mark.parametrize(
    "prediction",
    [
        lambda: None,
        lambda: GaussianPrediction.empty(N),
        lambda: GaussianPrediction(np.zeros((0, N + 1, 2)), np.zeros((0, N + 1, 2, 2)), []),
        lambda: GaussianPrediction.constant_velocity(
            np.zeros((0, 4)), np.zeros((0, 4, 4)), [], N, 0.1
        ),
        lambda: corridor_prediction(horizon=N).subset(np.zeros(2, dtype=bool)),
        lambda: _empty_mixture("envelope"),
    ],
)
def test_no_obstacles_plans_the_same_as_no_prediction(prediction):
    ref = _planner().plan(np.zeros(3), GOAL, None)
    res = _planner().plan(np.zeros(3), GOAL, prediction())
    assert res.status is PlanStatus.SOLVED
    assert res.margins.shape == res.deltas.shape == res.slacks.shape == (N, 0)
    assert res.min_margin == float("inf")
    np.testing.assert_array_equal(res.controls, ref.controls)
    assert res.control[0] > 0.0  # free space: it drives toward the goal


@pytest.mark.parametrize("strategy", ["envelope", "modes", "budget"])
def test_an_empty_mixture_works_with_every_strategy(strategy):
    res = _planner(mixture_strategy=strategy).plan(np.zeros(3), GOAL, _empty_mixture(strategy))
    assert res.status is PlanStatus.SOLVED and res.margins.shape == (N, 0)
    assert res.extras["mixture"]["modes"] == []


def test_no_obstacles_with_explicit_empty_deltas():
    res = _planner().plan(np.zeros(3), GOAL, None, deltas=np.zeros((N, 0)))
    assert res.status is PlanStatus.SOLVED and res.deltas.shape == (N, 0)


def test_horizon_one_with_a_single_obstacle():
    """N = 1, M = 1: the smallest problem; the margin is the documented closed form."""
    from scipy.stats import norm

    cfg = PlannerConfig(horizon=1, delta=0.05)
    pred = corridor_prediction(horizon=1).subset([0])
    res = Planner(cfg).plan(np.zeros(3), GOAL, pred)
    assert res.status is PlanStatus.SOLVED
    assert res.states.shape == (2, 3) and res.controls.shape == (1, 2)
    assert res.margins.shape == res.deltas.shape == (1, 1)
    d = res.states[1, :2] - pred.means[0, 1]
    n = d / np.linalg.norm(d)
    want = np.linalg.norm(d) - pred.radii[0] - cfg.robot_radius
    want -= norm.ppf(0.95) * np.sqrt(n @ pred.covariances[0, 1] @ n)
    assert res.margins[0, 0] == pytest.approx(want, abs=1e-12)


def test_a_longer_prediction_is_used_over_the_planner_horizon_only():
    long = corridor_prediction(horizon=3 * N)
    res = _planner().plan(np.zeros(3), GOAL, long)
    ref = _planner().plan(np.zeros(3), GOAL, long.truncated(N))
    np.testing.assert_array_equal(res.controls, ref.controls)
    np.testing.assert_array_equal(res.margins, ref.margins)


def test_mismatched_horizons_are_named():
    planner = _planner()
    with pytest.raises(InputError, match=f"prediction covers 4 steps but the horizon is {N}"):
        planner.plan(np.zeros(3), GOAL, corridor_prediction(horizon=4))
    mix = MixturePrediction.from_gaussian(corridor_prediction(horizon=4))
    with pytest.raises(InputError, match=f"prediction covers 4 steps but the horizon is {N}"):
        planner.plan(np.zeros(3), GOAL, mix)
    # constraints built for another planner's horizon carry deltas of the wrong length
    rows = MixturePrediction.from_gaussian(corridor_prediction(horizon=2 * N)).as_constraints(
        PlannerConfig(horizon=2 * N)
    )
    with pytest.raises(InputError, match=r"prediction.deltas must have shape \(10, 2\)"):
        planner.plan(np.zeros(3), GOAL, rows)


_BAD_PLAN_INPUTS = [
    ({"state": [0.0, np.nan, 0.0]}, r"state must be finite, got nan at index \(1,\)"),
    ({"state": [np.inf, 0.0, 0.0]}, "state must be finite, got inf"),
    ({"state": np.zeros(4)}, r"state must have shape \(3,\), got \(4,\)"),
    ({"state": [True, False, True]}, "state must be numeric"),
    ({"state": "origin"}, "state must be numeric"),
    ({"goal": [1.0, -np.inf]}, "goal must be finite"),
    ({"goal": np.zeros((1, 2))}, r"goal must have shape \(2,\)"),
    ({"reference": np.full((N, 2), np.nan)}, "reference must be finite"),
    ({"reference": np.zeros((N - 1, 2))}, r"reference must have shape \(10, 2\) or \(11, 2\)"),
    ({"previous_control": [0.1]}, r"previous_control must have shape \(2,\)"),
    ({"previous_control": [np.nan, 0.0]}, "previous_control must be finite"),
    ({"robot_covariance": [[1.0, 0.5], [0.0, 1.0]]}, r"robot_covariance\[0\] must be symmetric"),
    ({"robot_covariance": [[1.0, 2.0], [2.0, 1.0]]}, "robot_covariance.* positive semidefinite"),
    ({"robot_covariance": np.eye(3)}, "robot_covariance must have shape"),
    ({"robot_covariance": [[np.nan, 0], [0, 1]]}, "robot_covariance must be finite"),
    (
        {"deltas": np.full((N, 2), 0.7)},
        r"deltas\[0, 0\] \(stage 1, obstacle 0\) must be in \(0, 0.5\], got 0.7",
    ),
    (
        {"deltas": np.r_[np.full((N - 1, 2), 0.1), [[0.1, 0.0]]]},
        r"deltas\[9, 1\] \(stage 10, obstacle 1\) must be in",
    ),
    ({"deltas": np.full((N, 2), np.nan)}, "deltas must be finite"),
    ({"deltas": np.full((N, 3), 0.1)}, r"deltas must have shape \(10, 2\)"),
    ({"prediction": "people"}, "prediction must be a GaussianPrediction"),
]


@pytest.mark.parametrize(("kwargs", "match"), _BAD_PLAN_INPUTS)
def test_bad_plan_inputs_are_named_before_any_solve(kwargs, match):
    planner = _planner()
    rec = _Recorder(planner.backend)
    planner.backend = rec
    args = {"state": np.zeros(3), "goal": GOAL, "prediction": corridor_prediction(horizon=N)}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        planner.plan(**args)
    assert rec.solves == 0
    # and the planner is still usable, its memory untouched by the failed call
    assert planner.memory().previous_controls is None
    assert planner.plan(np.zeros(3), GOAL, None).status is PlanStatus.SOLVED


# ------------------------------------------------------------------ configuration
def test_numpy_scalars_are_accepted_and_stored_as_python_numbers():
    cfg = PlannerConfig(
        horizon=np.int64(8),
        dt=np.float32(0.125),
        delta=np.float64(0.05),
        robot_radius=np.int32(0),
        a_max=np.float32(2.0),
        max_iterations=np.int16(3),
        v_bounds=np.array([0.0, 1.0]),
    )
    assert type(cfg.horizon) is int and type(cfg.max_iterations) is int
    assert type(cfg.dt) is float and cfg.dt == 0.125
    assert type(cfg.delta) is float and type(cfg.a_max) is float
    assert cfg.v_bounds == (0.0, 1.0) and all(type(v) is float for v in cfg.v_bounds)
    assert cfg == PlannerConfig(
        horizon=8,
        dt=0.125,
        delta=0.05,
        robot_radius=0.0,
        a_max=2.0,
        max_iterations=3,
        v_bounds=(0.0, 1.0),
    )
    # the risk config is validated the same way
    assert (
        PlannerConfig(risk_allocation="uniform", delta_total=np.float32(0.25)).risk.delta_total
        == 0.25
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": True}, "horizon must be a positive integer, got True"),
        ({"horizon": -3}, "horizon must be a positive integer, got -3"),
        ({"horizon": 10.0}, "horizon must be a positive integer, got 10.0"),
        ({"max_iterations": True}, "max_iterations must be a positive integer, got True"),
        ({"max_obstacles": True}, "max_obstacles must be a positive integer, got True"),
        ({"max_obstacles": False}, "max_obstacles must be a positive integer, got False"),
        ({"max_obstacles": -1}, "max_obstacles must be a positive integer, got -1"),
        ({"dt": True}, "dt must be a number, got True"),
        ({"dt": "0.1"}, "dt must be a number, got '0.1'"),
        ({"dt": float("inf")}, "dt must be finite, got inf"),
        ({"robot_radius": -0.1}, "robot_radius must be >= 0, got -0.1"),
        ({"delta": True}, r"delta must be in \(0, 0.5\], got True"),
        ({"delta": "0.01"}, r"delta must be in \(0, 0.5\], got '0.01'"),
        ({"delta": float("nan")}, r"delta must be in \(0, 0.5\], got nan"),
        ({"delta": 0.5000001}, r"delta must be in \(0, 0.5\]"),
        (
            {"risk_allocation": "uniform", "delta_total": "0.1"},
            r"delta_total must be in \(0, 0.5\], got '0.1'",
        ),
        (
            {"risk_allocation": "uniform", "delta_total": 0.0},
            r"delta_total must be in \(0, 0.5\], got 0.0",
        ),
        ({"risk_gamma": True}, "gamma must be a number, got True"),
        ({"split_obstacles": "yes"}, "split_obstacles must be True or False, got 'yes'"),
        ({"prune_unreachable": 1}, "prune_unreachable must be True or False, got 1"),
        ({"a_max": True}, "a_max must be a number, got True"),
        ({"v_bounds": ("a", 1.0)}, r"v_bounds must be a \(low, high\) pair of numbers"),
        ({"v_bounds": 1.0}, r"v_bounds must be a \(low, high\) pair"),
        ({"w_bounds": (-1.0, float("inf"))}, "w_bounds must be finite"),
        ({"tolerance": ["low"]}, "tolerance must be one of"),
        ({"sqp": SQPSettings}, "sqp must be an SQPSettings"),
    ],
)
def test_bad_config_values_are_named_with_their_value(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PlannerConfig(**kwargs)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: CostWeights(control=5), "weights.control must be a pair, got 5"),
        (lambda: CostWeights(rate=(0.1, "x")), "weights.rate must be a number"),
        (lambda: CostWeights(position=np.nan), "weights.position must be finite"),
        (lambda: CostWeights(heading=True), "weights.heading must be a number, got True"),
        (lambda: SQPSettings(backtracking=5), "sqp.backtracking must be a non-empty sequence"),
        (lambda: SQPSettings(backtracking="ab"), "sqp.backtracking must be a non-empty sequence"),
        (lambda: SQPSettings(backtracking=()), "sqp.backtracking must be a non-empty sequence"),
        (lambda: SQPSettings(backtracking=(1.0, np.nan)), "sqp.backtracking"),
        (lambda: SQPSettings(multistart="no"), "sqp.multistart must be True or False, got 'no'"),
        (lambda: SQPSettings(line_search=1), "sqp.line_search must be None, True or False, got 1"),
        (lambda: SQPSettings(tolerance=-1e-3), "sqp.tolerance must be > 0"),
    ],
)
def test_bad_weights_and_sqp_settings_are_named(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_config_values_are_normalized_but_equal():
    w = CostWeights(control=np.array([0.1, 0.2]), position=np.float32(2.0))
    assert w.control == (0.1, 0.2) and type(w.position) is float
    s = SQPSettings(backtracking=np.array([1.0, 0.5]), line_search=np.bool_(False))
    assert s.backtracking == (1.0, 0.5) and s.line_search is False


def test_replace_names_unknown_fields():
    cfg = PlannerConfig()
    with pytest.raises(ConfigError, match=r"unknown PlannerConfig field\(s\) \['horizn'\]"):
        cfg.replace(horizn=3)
    assert cfg.replace(delta=np.float32(0.25)).delta == 0.25


def test_delta_one_half_is_the_deterministic_constraint():
    """δ = 0.5 is allowed: z = 0, the margin is the distance to the mean minus R."""
    pred = corridor_prediction(horizon=N)
    res = _planner(delta=0.5).plan(np.zeros(3), GOAL, pred)
    d = np.linalg.norm(res.states[1:, None, :2] - np.swapaxes(pred.means[:, 1:], 0, 1), axis=-1)
    np.testing.assert_allclose(res.margins, d - (pred.radii + 0.25), atol=1e-12)


# ------------------------------------------------------------------ risk allocation
def test_allocate_risk_validates_its_sizes_and_handles_no_obstacles():
    from sqpnav.risk import RiskConfig, allocate_risk

    cfg = RiskConfig(allocation="geometric", delta_total=0.1, gamma=0.5, split_obstacles=True)
    assert allocate_risk(cfg, 4, 0).shape == (4, 0)
    d = allocate_risk(cfg, 4, np.int64(2))
    np.testing.assert_allclose(d.sum(), 0.1)
    np.testing.assert_allclose(d[:, 0], 0.05 * np.array([8, 4, 2, 1]) / 15)
    for bad, match in [
        ((cfg, 0, 2), "horizon must be a positive integer, got 0"),
        ((cfg, True, 2), "horizon must be a positive integer, got True"),
        ((cfg, 4, -1), "num_obstacles must be an integer >= 0, got -1"),
        ((cfg, 4, 1.5), "num_obstacles must be an integer >= 0, got 1.5"),
        (({"delta": 0.1}, 4, 2), "config must be a RiskConfig, got dict"),
    ]:
        with pytest.raises(ConfigError, match=match):
            allocate_risk(*bad)


@pytest.mark.parametrize("gamma", [1e-6, 1e6])
def test_a_geometric_ratio_that_over_or_underflows_is_an_error_not_a_zero_risk(gamma):
    from sqpnav.risk import RiskConfig, allocate_risk

    cfg = RiskConfig(allocation="geometric", delta_total=0.1, gamma=gamma)
    assert np.all(allocate_risk(cfg, 20, 1) > 0)  # 1e±120: still representable
    with pytest.raises(ConfigError, match=rf"gamma={gamma!r} over horizon=200 stages"):
        allocate_risk(cfg, 200, 1)


# ------------------------------------------------------------------ predictions
def _mixture(horizon=N):
    a = corridor_prediction(horizon=horizon)
    b = GaussianPrediction(a.means + np.array([0.0, 0.4]), 2.0 * a.covariances, a.radii)
    return MixturePrediction.from_components([a, b], [[0.7, 0.3], [0.5, 0.5]])


def test_subset_selects_rows_and_rejects_bad_indices():
    pred = corridor_prediction(horizon=N)
    one = pred.subset(1)  # a scalar index keeps the obstacle axis
    assert one.means.shape == (1, N + 1, 2)
    np.testing.assert_array_equal(one.means[0], pred.means[1])
    rev = pred.subset([1, 0, 1])
    np.testing.assert_array_equal(rev.covariances, pred.covariances[[1, 0, 1]])
    np.testing.assert_array_equal(rev.radii, pred.radii[[1, 0, 1]])
    assert pred.subset([]).num_obstacles == 0
    assert pred.subset(np.array([False, True])).num_obstacles == 1
    assert not rev.means.flags.writeable
    for bad, match in [
        ([2], "index 2 is out of range for 2 obstacles"),
        ([True], r"a boolean index must have shape \(2,\)"),
        ([0.5], "index must be integer obstacle indices"),
        ("a", "index must be integer obstacle indices"),
    ]:
        with pytest.raises(InputError, match=match):
            pred.subset(bad)


@pytest.mark.parametrize("make", [lambda: corridor_prediction(horizon=N), _mixture])
def test_truncated_and_sample_validate_their_arguments(make):
    pred = make()
    short = pred.truncated(0)
    assert short.horizon == 0 and short.num_obstacles == 2
    np.testing.assert_array_equal(short.means[..., 0, :], pred.means[..., 0, :])
    np.testing.assert_array_equal(pred.truncated(N).covariances, pred.covariances)
    for bad, match in [
        (-1, r"horizon must be in \[0, 10\]"),
        (N + 1, r"horizon must be in \[0, 10\] \(the prediction covers 10 steps\), got 11"),
        (2.5, "horizon must be an integer, got 2.5"),
        (True, "horizon must be an integer, got True"),
    ]:
        with pytest.raises(InputError, match=match):
            pred.truncated(bad)
    rng = np.random.default_rng(0)
    assert pred.sample(rng, 0).shape == (0, 2, N + 1, 2)
    with pytest.raises(InputError, match="rng must be a numpy.random.Generator"):
        pred.sample(0, 3)
    for n in (-1, 2.5, True):
        with pytest.raises(InputError, match="n must be an integer >= 0"):
            pred.sample(rng, n)


def test_cv_helpers_and_constant_velocity_reject_bad_numbers():
    from sqpnav.prediction import cv_process_noise_diag, cv_transition

    np.testing.assert_array_equal(cv_transition(np.float32(0.5))[:2, 2:], 0.5 * np.eye(2))
    with pytest.raises(ConfigError, match="dt must be finite, got nan"):
        cv_transition(np.nan)
    with pytest.raises(ConfigError, match="q_vel must be >= 0, got -0.1"):
        cv_process_noise_diag(0.1, -0.1)
    P = np.eye(4)[None]
    with pytest.raises(ConfigError, match="q_pos must be a number, got 'a'"):
        GaussianPrediction.constant_velocity(np.zeros((1, 4)), P, [0.3], 5, 0.1, q_pos="a")
    with pytest.raises(InputError, match=r"states must be finite, got nan at index \(0, 2\)"):
        GaussianPrediction.constant_velocity([[0, 0, np.nan, 0]], P, [0.3], 5, 0.1)
    with pytest.raises(InputError, match="process_noise.* positive semidefinite"):
        GaussianPrediction.constant_velocity(
            np.zeros((1, 4)), P, [0.3], 5, 0.1, process_noise=-np.eye(4)
        )
    with pytest.raises(ConfigError, match="horizon must be a positive integer, got True"):
        GaussianPrediction.constant_velocity(np.zeros((1, 4)), P, [0.3], True, 0.1)


def test_constant_velocity_accepts_read_only_inputs_and_leaves_them_alone():
    states = _read_only([[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]])
    covs = _read_only(np.tile(np.diag([0.02, 0.02, 0.09, 0.09]), (2, 1, 1)))
    radii = _read_only([0.35, 0.35])
    Q = _read_only(np.diag([1e-3, 1e-3, 1e-2, 1e-2]))
    before = [a.copy() for a in (states, covs, radii, Q)]
    a = GaussianPrediction.constant_velocity(states, covs, radii, N, 0.1, process_noise=Q)
    b = GaussianPrediction.constant_velocity(
        *(x.copy() for x in before[:3]), N, 0.1, process_noise=before[3]
    )
    for x, y in zip((states, covs, radii, Q), before, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.covariances, b.covariances)
    # μ_ℓ = μ_0 + ℓ·dt·v for every stage
    np.testing.assert_allclose(a.means[1, 4], [4.0, -1.2 + 4 * 0.1 * 0.7])


def test_mode_generators_accept_read_only_inputs_and_no_tracks():
    from sqpnav.prediction import goal_modes, maneuver_modes

    x = _read_only([[0.0, 0.0, 1.0, 0.0]])
    P = _read_only(np.eye(4)[None] * 0.05)
    goals = _read_only([[3.0, 1.0], [3.0, -1.0]])
    man = maneuver_modes(x, P, 0.3, N, 0.1)
    gm = goal_modes(x, P, [0.3], goals, N, 0.1)
    np.testing.assert_array_equal(x, [[0.0, 0.0, 1.0, 0.0]])
    np.testing.assert_array_equal(goals, [[3.0, 1.0], [3.0, -1.0]])
    np.testing.assert_allclose(gm.weights, [[0.5, 0.5]])  # symmetric goals: equal weights
    # "straight" is exactly the constant-velocity mean
    np.testing.assert_allclose(man.means[0, 0, :, 0], 0.1 * np.arange(N + 1), atol=1e-12)
    empty = maneuver_modes(np.zeros((0, 4)), np.zeros((0, 4, 4)), [], N, 0.1)
    assert empty.num_obstacles == 0 and empty.means.shape == (0, 4, N + 1, 2)
    res = _planner().plan(np.zeros(3), GOAL, empty)
    assert res.status is PlanStatus.SOLVED and res.margins.shape == (N, 0)


def test_propagators_validate_shapes_and_covariances():
    from sqpnav.prediction.modes import turn_propagate, unscented_propagate

    step = lambda x: x  # noqa: E731
    with pytest.raises(InputError, match=r"covariance must have shape \(1, 4, 4\)"):
        unscented_propagate(step, np.zeros((1, 4)), np.eye(4), 3, np.eye(4))
    with pytest.raises(InputError, match="noise.* positive semidefinite"):
        unscented_propagate(step, np.zeros((1, 4)), np.eye(4)[None], 3, -np.eye(4))
    with pytest.raises(InputError, match="step must be a callable"):
        unscented_propagate(None, np.zeros((1, 4)), np.eye(4)[None], 3, np.eye(4))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="turn_rate_std must be >= 0"):
        turn_propagate(np.zeros((1, 4)), np.eye(4)[None], 0.5, -0.1, 3, 0.1, np.eye(4))
    with pytest.raises(InputError, match=r"mean must have shape \(\*, 4\)"):
        turn_propagate(np.zeros((1, 5)), np.eye(5)[None], 0.5, 0.1, 3, 0.1, np.eye(5))
    # ω = 0 with no rate uncertainty is the constant-velocity recursion
    x0, P0, Q = np.array([[0.0, 0.0, 1.0, 0.5]]), np.eye(4)[None] * 0.1, np.eye(4) * 0.01
    _, P = turn_propagate(x0, P0, 0.0, 0.0, 3, 0.1, Q)
    F = np.eye(4)
    F[0, 2] = F[1, 3] = 0.1
    np.testing.assert_allclose(P[0, 2], F @ (F @ P0[0] @ F.T + Q) @ F.T + Q, atol=1e-15)


def test_mixture_methods_validate_their_arguments():
    mix = _mixture()
    np.testing.assert_array_equal(mix.component(1).means, mix.means[:, 1])
    for bad in (2, -1, True, 0.0):
        with pytest.raises(InputError, match=r"mode must be an integer in \[0, 2\)"):
            mix.component(bad)
    # a robot covariance that is not PSD is rejected even when the sums would be
    with pytest.raises(InputError, match="robot_covariance.* positive semidefinite"):
        mix.with_robot_uncertainty(-1e-3 * np.eye(2))
    rc = _read_only(np.diag([0.01, 0.02]))
    out = mix.with_robot_uncertainty(rc)
    np.testing.assert_allclose(
        out.covariances - mix.covariances, np.broadcast_to(rc, out.covariances.shape)
    )
    with pytest.raises(InputError, match="components must be a non-empty sequence"):
        MixturePrediction.from_components(corridor_prediction(horizon=N), [1.0])  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"components\[1\] must be a GaussianPrediction, got str"):
        MixturePrediction.from_components([corridor_prediction(horizon=N), "b"], [0.5, 0.5])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="config must be a PlannerConfig, got dict"):
        mix.as_constraints({"horizon": N})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="envelope_delta_max must be in"):
        mix.as_constraints(PlannerConfig(horizon=N), envelope_delta_max="0.1")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"drop_fraction must be in \[0, 1\), got 1.0"):
        mix.as_constraints(PlannerConfig(horizon=N), strategy="budget", drop_fraction=1.0)


def test_envelope_validates_delta_max_and_every_shape_gives_the_same_envelope():
    mix = _mixture()
    a = mix.envelope(0.05)
    b = mix.envelope(np.full(2, 0.05))
    c = mix.envelope(np.full((2, N + 1), 0.05))
    np.testing.assert_array_equal(a.covariances, b.covariances)
    np.testing.assert_array_equal(a.covariances, c.covariances)
    with pytest.raises(
        InputError, match=r"delta_max must be a scalar, \(2,\) or \(2, 11\), got \(11,\)"
    ):
        mix.envelope(np.full(N + 1, 0.05))
    for bad in (0.5, 0.0, -0.1):
        with pytest.raises(ConfigError, match=r"delta_max must be in \(0, 0.5\)"):
            mix.envelope(bad)
    with pytest.raises(InputError, match="delta_max must be finite"):
        mix.envelope(np.nan)


def test_envelope_gaussian_validates_and_matches_the_method():
    from sqpnav.prediction import envelope_gaussian

    mix = _mixture()
    w = np.broadcast_to(mix.weights[:, None, :], (2, N + 1, 2))
    mu, cov = envelope_gaussian(
        w, np.swapaxes(mix.means, 1, 2), np.swapaxes(mix.covariances, 1, 2), 0.05
    )
    env = mix.envelope(0.05)
    np.testing.assert_array_equal(mu, env.means)
    np.testing.assert_array_equal(cov, env.covariances)
    good = ([0.5, 0.5], [[0.0, 0.0], [1.0, 0.0]], np.tile(np.eye(2), (2, 1, 1)), 0.05)
    cases = [
        ((good[0], [[0.0, 0.0]], good[2], 0.05), InputError, r"means must have shape \(2, 2\)"),
        (
            (good[0], good[1], np.eye(2), 0.05),
            InputError,
            r"covariances must have shape \(2, 2, 2\)",
        ),
        (([0.5, -0.5], *good[1:]), InputError, r"weights\[1\] must be >= 0"),
        (([0.0, 0.0], *good[1:]), InputError, "weights must have at least one positive"),
        (
            (good[0], good[1], np.tile([[1.0, 2.0], [2.0, 1.0]], (2, 1, 1)), 0.05),
            InputError,
            "positive semidefinite",
        ),
        ((good[0], [[np.nan, 0.0], [1.0, 0.0]], good[2], 0.05), InputError, "means must be finite"),
        ((*good[:3], 0.5), ConfigError, r"delta_max must be in \(0, 0.5\)"),
        ((*good[:3], [0.1, 0.1, 0.1]), InputError, r"delta_max must broadcast to \(\)"),
    ]
    for args, err, match in cases:
        with pytest.raises(err, match=match):
            envelope_gaussian(*args)


def test_budget_deltas_validates_and_keeps_the_budget():
    from sqpnav.prediction import budget_deltas

    w, delta = np.array([0.9, 0.06, 0.04]), np.array([0.1, 0.2])
    dl32, _ = budget_deltas(w, delta, np.float32(0.5))
    dl, D = budget_deltas(w, delta, 0.5)
    np.testing.assert_array_equal(dl32, dl)
    assert float(D) == pytest.approx(0.04)  # 0.04 <= 0.5 * min δ = 0.05, 0.1 > 0.05
    np.testing.assert_allclose(dl @ w, delta)  # Σ_m π_m δ_km = δ_k (dropped modes count 1)
    for args, err, match in [
        (([0.5, 0.6], delta), InputError, "weights must be K >= 1 values >= 0 summing to 1"),
        (([1.5, -0.5], delta), InputError, "weights must be K >= 1 values >= 0 summing to 1"),
        ((w, np.full((2, 2), 0.1)), InputError, r"delta must have shape \(N,\)"),
        ((w, [0.7]), ConfigError, r"delta must be in \(0, 0.5\]"),
        ((w, delta, True), ConfigError, "drop_fraction must be in"),
    ]:
        with pytest.raises(err, match=match):
            budget_deltas(*args)


# ------------------------------------------------------------------ risk
def _halfspace_args(rng, n=6, m=3):
    from conftest import random_covariances

    from sqpnav.risk import z_value

    return (
        rng.normal(size=(n, 2)) * 3,
        rng.normal(size=(m, n, 2)),
        random_covariances(rng, (m, n)),
        rng.uniform(0.3, 0.7, m),
        z_value(rng.uniform(0.01, 0.2, (n, m))),
    )


def test_linearize_chance_constraints_checks_its_arrays(rng):
    from sqpnav.risk import linearize_chance_constraints

    pos, mu, cov, radii, z = _halfspace_args(rng)
    swapped = np.swapaxes(mu, 0, 1)  # (N, M, 2) instead of (M, N, 2)
    cases = [
        ((pos, swapped, cov, radii, z), r"means must have shape \(\*, 6, 2\), got \(6, 3, 2\)"),
        ((pos, mu, cov[:, :-1], radii, z), r"covariances must have shape \(3, 6, 2, 2\)"),
        ((pos, mu, -cov, radii, z), "covariances.* positive semidefinite"),
        ((pos, mu, cov, -radii, z), r"safety_radii\[0\] \(obstacle 0\) must be >= 0"),
        ((pos, mu, cov, radii, z.T), r"z must have shape \(6, 3\)"),
        ((pos, mu, cov, radii, np.full_like(z, np.inf)), "z must be finite"),
        ((pos[:, :1], mu, cov, radii, z), r"nominal_positions must have shape \(\*, 2\)"),
    ]
    for args, match in cases:
        with pytest.raises(InputError, match=match):
            linearize_chance_constraints(*args)
    with pytest.raises(InputError, match=r"fallback_positions must have shape \(6, 2\) or \(2,\)"):
        linearize_chance_constraints(pos, mu, cov, radii, z, np.zeros((5, 2)))


def test_linearize_chance_constraints_accepts_read_only_inputs_and_a_single_fallback(rng):
    from sqpnav.risk import linearize_chance_constraints

    args = [_read_only(a) for a in _halfspace_args(rng)]
    pos = np.array(args[0])
    pos[2] = args[1][1, 2]  # a degenerate stage: the nominal on an obstacle mean
    args[0] = _read_only(pos)
    before = [a.copy() for a in args]
    x0 = _read_only([0.3, -0.4])
    a = linearize_chance_constraints(*args, x0)
    b = linearize_chance_constraints(*before, np.tile(x0, (6, 1)))
    for x, y in zip(args, before, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.normals, b.normals)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    assert a.degenerate[2, 1] and a.degenerate.sum() == 1
    u = (x0 - args[1][1, 2]) / np.linalg.norm(x0 - args[1][1, 2])  # toward the fallback
    np.testing.assert_allclose(a.normals[2, 1], u, atol=1e-12)


def test_reallocate_validates_and_keeps_budget_floor_and_caps():
    from sqpnav.iterative_risk import reallocate

    d = np.full((4, 2), 0.01)
    r = np.full((4, 2), 1e-4)
    r[0, 0] = np.nan  # an undefined risk counts as 1: that entry is not lowered
    act = np.zeros((4, 2), dtype=bool)
    act[3, 1] = True
    w = np.array([1.0, 0.5])
    new = reallocate(d, r, act, 0.06, weights=w, upper=0.02, floor=1e-6)
    assert np.sum(new * w) <= 0.06
    assert np.all(new >= 1e-6) and np.all(new <= 0.02)
    assert new[0, 0] == 0.01 and new[3, 1] == 0.02  # NaN kept; the active one raised to the cap
    np.testing.assert_allclose(new[1:, 0], 0.5 * 0.01 + 0.5 * 1e-4)  # δ ← α δ + (1 − α) r
    for kwargs, err, match in [
        ({"deltas": np.full((4, 2), 0.7)}, InputError, r"deltas\[0, 0\] must be in \(0, 0.5\]"),
        ({"deltas": np.zeros((4, 2))}, InputError, r"deltas\[0, 0\] must be in"),
        ({"risks": np.zeros((2, 4))}, InputError, r"risks must have shape \(4, 2\)"),
        ({"active": np.zeros((4, 2)) + 0.5}, InputError, "active must be a boolean array"),
        ({"budget": -1.0}, ConfigError, "budget must be >= 0"),
        ({"budget": np.nan}, ConfigError, "budget must be finite"),
        ({"weights": [1.0, -1.0]}, InputError, r"weights\[1\] must be >= 0"),
        ({"weights": [1.0]}, InputError, r"weights must have shape \(2,\)"),
        ({"upper": np.zeros(3) + 0.1}, InputError, r"upper must broadcast to \(4, 2\)"),
        ({"mixing": 1.0}, ConfigError, r"mixing must be in \[0, 1\)"),
        ({"floor": 0.0}, ConfigError, "floor must be > 0"),
    ]:
        args = {"deltas": d, "risks": r, "active": act, "budget": 0.06, "weights": w}
        args.update(kwargs)
        with pytest.raises(err, match=match):
            reallocate(
                args.pop("deltas"),
                args.pop("risks"),
                args.pop("active"),
                args.pop("budget"),
                **args,
            )


def test_fit_budget_validates_and_fits():
    from sqpnav.iterative_risk import fit_budget

    d = np.full((3, 2), 0.1)
    out = fit_budget(d, [1.0, 2.0], 0.3)
    assert np.sum(out * [1.0, 2.0]) <= 0.3
    np.testing.assert_allclose(out, 0.1 * 0.3 / 0.9, rtol=1e-12)
    np.testing.assert_array_equal(fit_budget(d, 1.0, 0.0), 0.0)
    np.testing.assert_array_equal(d, 0.1)  # not modified
    for args, err, match in [
        ((d, 1.0, -0.1), ConfigError, "budget must be >= 0, got -0.1"),
        ((d, 1.0, np.nan), ConfigError, "budget must be finite"),
        ((d, [1.0, 1.0, 1.0], 0.3), InputError, r"weights must broadcast to \(3, 2\)"),
        ((d, -1.0, 0.3), InputError, "weights must be >= 0"),
        ((-d, 1.0, 0.3), InputError, "deltas must be >= 0"),
    ]:
        with pytest.raises(err, match=match):
            fit_budget(*args)


def test_actual_risks_validates_and_is_the_half_space_probability():
    from scipy.stats import norm

    from sqpnav.iterative_risk import actual_risks

    pred = corridor_prediction(horizon=N)
    p = np.column_stack([np.linspace(0.1, 3.0, N), np.zeros(N)])
    rc = np.diag([0.01, 0.04])
    risk = actual_risks(p, pred, 0.25, rc)
    k, j = 4, 1
    d = p[k] - pred.means[j, k + 1]
    n = d / np.linalg.norm(d)
    s = np.sqrt(n @ (pred.covariances[j, k + 1] + rc) @ n)
    want = norm.cdf((pred.radii[j] + 0.25 - np.linalg.norm(d)) / s)
    assert risk.shape == (N, 2) and risk[k, j] == pytest.approx(want, rel=1e-12)
    for args, match in [
        ((np.zeros((N + 1, 2)), pred, 0.25), "prediction covers 10 steps but positions has 11"),
        ((p, pred.means, 0.25), "prediction must be a GaussianPrediction, got ndarray"),
        ((p, pred, 0.25, np.eye(3)), r"robot_covariance must have shape \(2, 2\) or \(11, 2, 2\)"),
        ((p, pred, 0.25, -np.eye(2)), "robot_covariance.* positive semidefinite"),
        ((p[:, :1], pred, 0.25), r"positions must have shape \(\*, 2\)"),
    ]:
        with pytest.raises(InputError, match=match):
            actual_risks(*args)
    with pytest.raises(ConfigError, match="robot_radius must be >= 0"):
        actual_risks(p, pred, -0.1)


def test_iterative_risk_allocator_validates_its_settings_and_options():
    from sqpnav.iterative_risk import IterativeRiskAllocator

    planner = _planner()
    ira = IterativeRiskAllocator(planner, np.float32(0.25), mixing=np.float64(0.3))
    assert ira.delta_total == 0.25 and type(ira.mixing) is float
    for kwargs, match in [
        ({"delta_total": 0.6}, r"delta_total must be in \(0, 0.5\], got 0.6"),
        ({"delta_total": True}, "delta_total must be in"),
        ({"mixing": 1.0}, r"mixing must be in \[0, 1\)"),
        ({"active_tolerance": np.nan}, "active_tolerance must be finite"),
        ({"active_tolerance": -1e-3}, "active_tolerance must be >= 0"),
        ({"constraint_options": {"drop": 0.1}}, r"unknown constraint_options \['drop'\]"),
        ({"constraint_options": [("strategy", "modes")]}, "constraint_options must be a dict"),
    ]:
        args = {"delta_total": 0.05, **kwargs}
        with pytest.raises(ConfigError, match=match):
            IterativeRiskAllocator(planner, args.pop("delta_total"), **args)
    with pytest.raises(ConfigError, match="planner must be a Planner, got PlannerConfig"):
        IterativeRiskAllocator(PlannerConfig(), 0.05)  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"unknown keyword argument\(s\) \['refrence'\]"):
        ira.plan(np.zeros(3), GOAL, corridor_prediction(horizon=N), refrence=np.zeros((N, 2)))
    # no obstacles: one plan, nothing to allocate
    out = ira.plan(np.zeros(3), GOAL, GaussianPrediction.empty(N))
    assert out.iterations == 1 and out.deltas.shape == (N, 0)
    assert out.result.status is PlanStatus.SOLVED


# ------------------------------------------------------------------ tracking
_NEG4 = -0.1 * np.eye(4)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda t: t.kf_predict(np.zeros(4), _NEG4, np.eye(4), np.eye(4)),
            "covariance must be positive semidefinite",
        ),
        (
            lambda t: t.kf_predict(np.zeros(4), np.eye(4), np.eye(4), _NEG4),
            "Q must be positive semidefinite",
        ),
        (
            lambda t: t.kf_predict(
                np.zeros((2, 4)), np.stack([np.eye(4), _NEG4]), np.eye(4), np.eye(4)
            ),
            r"covariance\[1\] must be positive semidefinite",
        ),
        (
            lambda t: t.kf_update(np.zeros(4), _NEG4, np.zeros(2), np.eye(2)),
            "covariance must be positive semidefinite",
        ),
        (
            lambda t: t.kf_update(np.zeros(4), np.eye(4), np.zeros(2), -np.eye(2)),
            "R must be positive semidefinite",
        ),
        (
            lambda t: t.innovation(np.zeros(4), np.eye(4), np.zeros(2), -np.eye(2)),
            "R must be positive semidefinite",
        ),
        (
            lambda t: t.nis(np.ones(2), np.diag([1.0, -1.0])),
            "innovation_covariance must be positive semidefinite",
        ),
        (
            lambda t: t.nees(np.ones(4), np.zeros(4), -np.eye(4)),
            "covariance must be positive semidefinite",
        ),
        (
            lambda t: t.mahalanobis_sq(
                np.zeros((1, 2)), np.diag([1.0, -1.0])[None], np.ones((1, 2))
            ),
            r"innovation_covariance\[0\] must be positive semidefinite",
        ),
        (
            lambda t: t.mahalanobis_sq(
                np.zeros((1, 2)), np.array([[[1.0, 0.5], [0.0, 1.0]]]), np.ones((1, 2))
            ),
            r"innovation_covariance\[0\] must be symmetric",
        ),
        (
            lambda t: t.gnn_associate(np.zeros((2, 2)), np.ones((2, 2), dtype=int)),
            "gated must be a boolean array of shape \\(2, 2\\), got int64",
        ),
        (
            lambda t: t.ConstantTurnKF(dt=0.1).predict(np.zeros(5), -np.eye(5)),
            "covariance must be positive semidefinite",
        ),
        (
            lambda t: t.Tracker(dt=0.1).update([[0.0, 0.0]], radii=[-0.2]),
            r"radii\[0\] must be >= 0, got -0.2",
        ),
        (lambda t: t.Tracker(dt=0.1).update([[True, False]]), "detections must be numeric"),
    ],
)
def test_tracking_functions_reject_non_psd_and_malformed_input(call, match):
    import sqpnav.tracking as t

    with pytest.raises(InputError, match=match):
        call(t)


def test_tracking_numbers_accept_numpy_scalars_and_reject_strings():
    from sqpnav.tracking import TrackerConfig, chi2_interval, gate_threshold

    assert TrackerConfig(gate_probability=np.float32(0.5)).gate_probability == pytest.approx(0.5)
    assert gate_threshold(np.float64(0.99)) == pytest.approx(9.21034037, rel=1e-8)
    with pytest.raises(ConfigError, match=r"gate_probability must be in \(0, 1\), got '0.99'"):
        gate_threshold("0.99")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"confidence must be in \(0, 1\), got '0.9'"):
        chi2_interval(2, 1, "0.9")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"gate_probability must be in \(0, 1\), got True"):
        TrackerConfig(gate_probability=True)


def test_kalman_functions_accept_read_only_inputs_and_return_the_textbook_update():
    from sqpnav.tracking import POSITION_H, kf_predict, kf_update

    mean, P = _read_only([[1.0, 2.0, 0.5, 0.0]]), _read_only(np.eye(4)[None] * 0.5)
    z, R = _read_only([[1.2, 1.9]]), _read_only(np.eye(2) * 0.1)
    F, Q = _read_only(np.eye(4)), _read_only(np.eye(4) * 0.01)
    keep = [a.copy() for a in (mean, P, z, R, F, Q)]
    m1, P1 = kf_predict(mean, P, F, Q)
    res = kf_update(m1, P1, z, R)
    for a, b in zip((mean, P, z, R, F, Q), keep, strict=True):
        np.testing.assert_array_equal(a, b)
    S = POSITION_H @ P1[0] @ POSITION_H.T + R
    K = P1[0] @ POSITION_H.T @ np.linalg.inv(S)
    np.testing.assert_allclose(res.mean[0], m1[0] + K @ (z[0] - POSITION_H @ m1[0]), atol=1e-12)
    np.testing.assert_allclose(res.covariance[0], (np.eye(4) - K @ POSITION_H) @ P1[0], atol=1e-12)


def test_tracker_accepts_read_only_frames_and_hands_out_read_only_snapshots():
    from sqpnav.tracking import Tracker

    frames = [_read_only([[0.1 * k, 0.0], [3.0, 0.05 * k]]) for k in range(4)]
    radii = _read_only([0.2, 0.4])
    kept = [f.copy() for f in frames]
    a, b = Tracker(dt=0.1, confirm_hits=2), Tracker(dt=0.1, confirm_hits=2)
    for f in frames:
        ta = a.update(f, radii)
        tb = b.update(f.copy(), radii.copy())
    assert [t.id for t in ta] == [0, 1]
    for x, y in zip(ta, tb, strict=True):
        np.testing.assert_array_equal(x.mean, y.mean)
    for f, k in zip(frames, kept, strict=True):
        np.testing.assert_array_equal(f, k)
    assert not ta[0].mean.flags.writeable and not ta[0].covariance.flags.writeable
    ta.clear()  # the returned list is the caller's
    assert len(a.tracks) == 2
    pred = a.predict(horizon=N)
    assert not pred.means.flags.writeable and pred.radii.tolist() == [0.2, 0.4]
    # an empty frame is a valid frame: every track misses once
    a.update(np.zeros((0, 2)))
    assert [t.misses for t in a.tracks] == [1, 1]


# ------------------------------------------------------------------ documentation
def _public_api():
    import importlib
    import inspect

    seen: dict[int, str] = {}
    for mod in ("sqpnav", "sqpnav.prediction", "sqpnav.tracking", "sqpnav.risk", "sqpnav.config"):
        m = importlib.import_module(mod)
        for name in m.__all__:
            obj = getattr(m, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or id(obj) in seen:
                continue
            seen[id(obj)] = f"{mod}.{name}"
            yield f"{mod}.{name}", obj
            if inspect.isclass(obj):
                for attr, val in vars(obj).items():
                    fn = val.fget if isinstance(val, property) else getattr(val, "__func__", val)
                    if not attr.startswith("_") and inspect.isfunction(fn):
                        yield f"{mod}.{name}.{attr}", fn


def test_every_public_name_and_method_has_a_docstring():
    import inspect

    names = dict(_public_api())
    assert "sqpnav.Planner.plan" in names and "sqpnav.tracking.Tracker.update" in names
    missing = [n for n, obj in names.items() if not (inspect.getdoc(obj) or "").strip()]
    assert missing == []


def test_an_absurd_heading_is_rejected_and_an_unwrapped_one_is_planned_with():
    from sqpnav.models.unicycle import wrap_angle
    from sqpnav.planner import MAX_HEADING

    planner = _planner()
    rec = _Recorder(planner.backend)
    planner.backend = rec
    with pytest.raises(InputError, match=r"state\[2\] \(heading\) must be within ±1e\+09 rad"):
        planner.plan([0.0, 0.0, 1e300], GOAL, None)  # crashed with OverflowError in the QP build
    with pytest.raises(InputError, match="heading"):
        planner.plan([0.0, 0.0, -2 * MAX_HEADING], GOAL, None)
    assert rec.solves == 0
    theta = 0.3 + 2 * np.pi * 150  # 150 turns of unwrapped odometry
    unwrapped = _planner().plan([0.0, 0.0, theta], GOAL, corridor_prediction(horizon=N))
    wrapped = _planner().plan(
        [0.0, 0.0, float(wrap_angle(theta))], GOAL, corridor_prediction(horizon=N)
    )
    assert unwrapped.status is wrapped.status is PlanStatus.SOLVED
    # the same plan up to the SQP stopping tolerances (step_tolerance = 1e-4 per iteration)
    np.testing.assert_allclose(unwrapped.controls, wrapped.controls, atol=2e-3)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_of_predictions_stay_frozen(how):
    import copy
    import pickle

    clone = copy.deepcopy if how == "deepcopy" else (lambda o: pickle.loads(pickle.dumps(o)))
    pred = corridor_prediction(horizon=N)
    mix = _mixture()
    rows = mix.as_constraints(PlannerConfig(horizon=N), strategy="modes")
    for obj, arrays in [
        (pred, ("means", "covariances", "radii")),
        (mix, ("weights", "means", "covariances", "radii")),
        (rows, ("means", "deltas", "risk_weights", "source_obstacle")),
    ]:
        c = clone(obj)
        assert type(c) is type(obj)
        for name in arrays:
            a = getattr(c, name)
            np.testing.assert_array_equal(a, getattr(obj, name))
            assert not a.flags.writeable, (type(obj).__name__, name)
    c = clone(rows)
    assert c.strategy == "modes" and c.dropped == rows.dropped
    res = _planner().plan(np.zeros(3), GOAL, c)  # a copy plans like the original
    np.testing.assert_array_equal(res.deltas, rows.deltas)


def test_the_solution_check_is_entrywise_silent_and_passes_verified_results_as_they_are():
    """A solution within the residual tolerance passes (same object); NaN/inf entries and a
    huge finite vector (its residuals and objective overflow) fail, without warnings."""
    import warnings

    from sqpnav.planner.solve import GuardedBackend as _GuardedBackend

    planner = _planner()
    planner.plan(np.zeros(3), GOAL, corridor_prediction(horizon=N))
    qp = planner.plan(np.zeros(3), GOAL, corridor_prediction(horizon=N)).qp
    exact = planner.backend.solve(qp)
    assert exact.status is SolveStatus.SOLVED

    def result(z):
        return QPResult(np.asarray(z, dtype=np.float64), SolveStatus.SOLVED, "fixed")

    guard = _GuardedBackend(_Returning(lambda qp: exact), 1e-4)
    assert guard.solve(qp) is exact and not guard.errors
    huge = np.full(qp.n, 1e308)
    for z in (huge, np.where(np.arange(qp.n) == 3, np.nan, exact.z), np.full(qp.n, np.inf)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            out = _GuardedBackend(_Returning(lambda qp, z=z: result(z)), 1e-4).solve(qp)
        assert out.status is SolveStatus.REJECTED and out.z is None
    failed = QPResult(np.full(qp.n, np.nan), SolveStatus.PRIMAL_INFEASIBLE, "fixed")
    out = _GuardedBackend(_Returning(lambda qp: failed), 1e-4).solve(qp)
    # a failure keeps its status; its non-finite vector is dropped (it could be a warm start)
    assert out.status is SolveStatus.PRIMAL_INFEASIBLE and out.z is None
