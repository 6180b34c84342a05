"""The compiled kernels (sqpnav.kernels) equal the numpy reference they replace.

Each test computes the same quantity twice, with ``sqpnav.kernels.ENABLED`` on
and off (the numpy path is the reference, and the only path without numba):
the rollout, the half-spaces, the exact margins and the reachability test
bit for bit; the merit function (whose sums run in another order) to 1e-12
relative; the QPs of the builder bit for bit; the checks of every QP and
solution with the same verdicts; and closed loops of the planner with the same
plans up to the solver's tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import GaussianPrediction, Planner, PlannerConfig, kernels
from sqpnav.compiled_merit import fused_merit
from sqpnav.config import ComfortSettings, CostWeights, StaticObstacleSettings
from sqpnav.errors import InputError
from sqpnav.maps import ObstacleCells, OccupancyGrid
from sqpnav.models import Holonomic, Unicycle
from sqpnav.planner.obstacles import RiskTable, select_obstacles
from sqpnav.planner.request import validate_request
from sqpnav.qp.builder import StepData
from sqpnav.risk.constraints import nonlinear_margins
from sqpnav.solvers.verification import check_solution
from sqpnav.sqp import heading_reference, merit, reference_merit
from sqpnav.terms import StaticObstacles

pytestmark = pytest.mark.skipif(not kernels.ENABLED, reason="numba is not installed")

N = 12


@pytest.fixture
def numpy_path():
    """A context switch: ``with numpy_path():`` runs its body on the numpy reference."""

    class _Switch:
        def __enter__(self) -> None:
            kernels.ENABLED = False

        def __exit__(self, *exc: object) -> None:
            kernels.ENABLED = True

    yield _Switch
    kernels.ENABLED = True


def _problem(seed: int, M: int = 5, discount: float = 1.0):
    """A planner, state, constrained obstacles of a seeded crowd, a nominal and its states."""
    rng = np.random.default_rng(seed)
    people = np.column_stack(
        [
            rng.uniform(0.5, 3.0, M),
            rng.uniform(-1.5, 1.5, M),
            rng.normal(0, 0.3, M),
            rng.uniform(-0.8, 0.8, M),
        ]
    )
    cov = []
    for _ in range(M):  # correlated, rotated ellipses
        a = rng.normal(size=(4, 4)) * 0.1
        cov.append(a @ a.T + 0.01 * np.eye(4))
    pred = GaussianPrediction.constant_velocity(
        people, cov, rng.uniform(0.2, 0.4, M), N, 0.1, q_pos=0.05, q_vel=0.2
    )
    cfg = PlannerConfig(
        horizon=N,
        max_obstacles=M,
        time_budget_ms=None,
        weights=CostWeights(slack_discount=discount),
    )
    planner = Planner(cfg)
    x0 = np.array([0.0, 0.1, rng.uniform(-0.5, 0.5)])
    req = validate_request(
        cfg, np.zeros(2), x0, [4.0, 0.5], pred, None, None, None, None, planner.model
    )
    cons = select_obstacles(req, cfg, RiskTable(cfg)).constrained
    U = np.column_stack([rng.uniform(-0.2, 1.0, N), rng.uniform(-0.8, 0.8, N)])
    return planner, x0, cons, U


def test_rollout_is_bit_identical(numpy_path):
    model = Unicycle()
    rng = np.random.default_rng(1)
    x0 = np.array([0.3, -0.2, 2.9])
    for shape in ((N, 2), (4, N, 2), (2, 3, N, 2)):
        U = rng.normal(size=shape)
        fast = model.rollout(x0, U, 0.1)
        with numpy_path():
            ref = model.rollout(x0, U, 0.1)
        assert fast.shape == ref.shape
        np.testing.assert_array_equal(fast, ref)


@pytest.mark.parametrize("seed", range(4))
def test_halfspaces_margins_and_reach_are_bit_identical(seed, numpy_path):
    planner, x0, cons, U = _problem(seed)
    X = planner.model.rollout(x0, U, 0.1)
    pos = X[1:, :2].copy()
    pos[3] = cons.means[0, 3]  # on a mean: the direction rule toward x0
    pos[5] = cons.means[1, 5] + 1e-8
    batch = np.stack([pos, pos[::-1].copy(), pos + 0.3])
    reach = 0.5 * 0.1 * np.arange(1, N + 1)
    fast = (*cons.halfspaces(pos, x0[:2]), nonlinear_margins(batch, cons, x0[:2]))
    fast_far = cons.unreachable(x0[:2], reach)
    # the fallback point on a mean too: n = (1, 0)
    on_mean = nonlinear_margins(pos, cons, cons.means[0, 3])
    with numpy_path():
        ref = (*cons.halfspaces(pos, x0[:2]), nonlinear_margins(batch, cons, x0[:2]))
        ref_far = cons.unreachable(x0[:2], reach)
        ref_on_mean = nonlinear_margins(pos, cons, cons.means[0, 3])
    for a, b in zip(fast, ref, strict=True):
        assert a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fast_far, ref_far)
    np.testing.assert_array_equal(on_mean, ref_on_mean)
    # far obstacles exist in some draws: a test of both outcomes over the seeds
    assert fast_far.dtype == np.bool_


@pytest.mark.parametrize(("seed", "discount"), [(0, 1.0), (1, 1.0), (2, 0.8), (3, 0.5)])
def test_merit_equals_the_term_by_term_reference(seed, discount):
    planner, x0, cons, U = _problem(seed, discount=discount)
    cfg, obj = planner.config, planner._builder.objective
    assert fused_merit(obj, planner.model) is not None
    goal, ref, up = np.array([4.0, 0.5]), np.tile([4.0, 0.5], (N, 1)), np.array([0.3, -0.1])
    batch = np.stack([U, 0.5 * U, -U, U + 0.2])
    th = heading_reference(x0, goal, 2, ref)
    for controls in (U, batch):
        fast = merit(x0, controls, cons, ref, goal, up, planner.model, cfg.dt, cfg.weights, obj)
        slow = reference_merit(x0, controls, cons, ref, goal, up, planner.model, cfg.dt, obj, th)
        for a, b in zip(fast, slow, strict=True):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # some of these plans violate a chance constraint: the penalty is exercised
    assert (
        merit(x0, batch, cons, ref, goal, up, planner.model, cfg.dt, cfg.weights, obj)[2] < 0
    ).any()


def test_merit_kernel_only_for_the_default_terms_and_the_unicycle():
    planner, _, _, _ = _problem(0)
    obj = planner._builder.objective
    assert fused_merit(obj, Holonomic()) is None
    extra = Planner(planner.config.replace(comfort=ComfortSettings(personal_space=1.0)))
    assert extra._builder is not None
    assert fused_merit(extra._builder.objective, extra.model) is None


def _step_data(seed: int) -> tuple[Planner, StepData]:
    """The planner of :func:`_problem` and the data of one QP linearized at its nominal."""
    planner, x0, cons, U = _problem(seed)
    X = planner.model.rollout(x0, U, 0.1)
    normals, offsets = cons.halfspaces(X[1:, :2], x0[:2])
    goal = np.array([4.0, 0.5])
    ref = np.tile(goal, (N, 1))
    return planner, StepData(x0, X, U, normals, offsets, ref, goal, np.array([0.2, 0.1]), 0.4, cons)


@pytest.mark.parametrize("seed", range(3))
def test_builder_qps_are_bit_identical(seed, numpy_path):
    planner, data = _step_data(seed)
    builder = planner._builder
    fast = builder.build(data)
    with numpy_path():
        ref = builder.build(data)
    for name in ("P", "A", "C"):
        a, b = getattr(fast, name), getattr(ref, name)
        np.testing.assert_array_equal(a.data, b.data)
        np.testing.assert_array_equal(a.indices, b.indices)
        np.testing.assert_array_equal(a.indptr, b.indptr)
    for name in ("q", "b", "c_lower", "c_upper", "lb", "ub"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name))
    assert fast.constant == ref.constant


def test_checks_of_qp_and_solution_give_the_same_verdicts(numpy_path):
    planner, data = _step_data(0)
    qp = planner._builder.build(data)
    qp.validate()  # the shared P and bounds pass once (full checks), then the compiled ones
    qp.validate()
    res = planner.backend.solve(qp)
    assert res.z is not None
    z = res.z
    rng = np.random.default_rng(0)
    cases = [
        z,
        z + 1e-9,
        z + rng.normal(size=z.size) * 1e-2,
        np.where(np.arange(z.size) == 3, np.nan, z),
    ]
    for tol in (1e-4, 1e-8):
        fast = [check_solution(qp, c, tol) for c in cases]
        with numpy_path():
            slow = [check_solution(qp, c, tol) for c in cases]
        assert fast == slow
    assert fast[0] == "" and fast[3] == "a non-finite solution"
    assert fast[2] != ""
    # a non-finite value written into an assembled QP is still stopped, with its name
    qp.q[5] = np.inf
    with pytest.raises(InputError, match=r"q\[5\]"):
        qp.validate()
    qp.q[5] = 0.0
    qp.c_lower[2] = np.nan
    with pytest.raises(InputError, match=r"c_lower\[2\]"):
        qp.validate()


@pytest.mark.parametrize("solver", ["piqp", "clarabel"])
def test_closed_loop_plans_equal_the_numpy_path(solver, numpy_path):
    """20 steps among crossing people, RTI and SQP: the same plans up to the solver's tolerance."""
    from sqpnav.bench import plan as bench

    for iterations in (1, 5):
        runs = []
        for on in (True, False):
            kernels.ENABLED = on
            cfg = PlannerConfig(horizon=15, max_obstacles=6, max_iterations=iterations,
                                time_budget_ms=None, solver=solver)  # fmt: skip
            planner = Planner(cfg)
            people = bench.crossing_crowd(6, seed=3)
            x, model, controls = np.zeros(3), Unicycle(), []
            for _ in range(20):
                res = planner.plan(x, (5.0, 0.0), bench._prediction(people, 15))
                controls.append((res.controls, res.status))
                x = model.step(x, res.control, 0.1)
                people[:, :2] += 0.1 * people[:, 2:]
            runs.append(controls)
        kernels.ENABLED = True
        for (ca, sa), (cb, sb) in zip(*runs, strict=True):
            assert sa == sb
            np.testing.assert_allclose(ca, cb, atol=1e-6)


def test_every_kernel_keeps_the_one_version_the_warm_up_compiled():
    """Plans with PIQP and Clarabel, RTI and SQP, with pruned obstacles: no second compilation.

    numba compiles one version per argument type (layout and read-only flag included);
    one compiled in the middle of a plan costs milliseconds, past any deadline. The
    versions are counted after the planners' construction (which warms the kernels up)
    and again after the plans: none may be added. (A kernel may hold more than one
    version from the warm-up itself: a kernel called from another compiled kernel with a
    strided slice gets that version when the caller is compiled, which a warm numba cache
    skips, so the count after the warm-up depends on the cache.)
    """
    from sqpnav.bench import plan as bench
    from sqpnav.kernels import chance, checks, fill, limits, merit, scatter, unicycle

    def versions() -> dict[str, int]:
        return {
            f"{m.__name__}.{name}": len(f.signatures)
            for m in (chance, checks, fill, limits, merit, scatter, unicycle)
            for name, f in vars(m).items()
            if hasattr(f, "signatures")
            and not name.startswith("_")
            and f.py_func.__module__ == m.__name__
        }

    cases = [("piqp", 1), ("clarabel", 5)]
    base = PlannerConfig(horizon=15, max_obstacles=6, time_budget_ms=None)
    planners = [Planner(base.replace(solver=s, max_iterations=it)) for s, it in cases]
    after_warm_up = versions()
    assert len(after_warm_up) == 19
    assert all(n >= 1 for n in after_warm_up.values()), after_warm_up
    for planner in planners:
        people = bench.crossing_crowd(6, seed=1)
        x, model = np.zeros(3), Unicycle()
        for _ in range(15):
            res = planner.plan(x, (5.0, 0.0), bench._prediction(people, 15))
            x = model.step(x, res.control, 0.1)
            people[:, :2] += 0.1 * people[:, 2:]
    assert versions() == after_warm_up


def test_a_failed_compilation_leaves_the_numpy_path(monkeypatch):
    """warm_up disables the kernels with a warning; the planner then plans with numpy."""
    from sqpnav.kernels import warmup

    def broken(*args: object) -> None:
        raise RuntimeError("no LLVM today")

    monkeypatch.setattr(warmup, "_done", False)
    monkeypatch.setattr(warmup, "rollout_into", broken)
    with pytest.warns(RuntimeWarning, match="no LLVM today"):
        warmup.warm_up()
    try:
        assert not kernels.ENABLED
        planner, x0, _, _ = _problem(0)
        res = planner.plan(x0, [4.0, 0.5])
        assert np.all(np.isfinite(res.controls))
    finally:
        kernels.ENABLED = True


def test_jit_without_a_cache_directory_compiles_uncached(monkeypatch):
    calls = []

    def njit(**options: object):
        calls.append(options["cache"])
        if options["cache"]:
            raise RuntimeError("cannot cache function: no locator available")
        return lambda f: f

    monkeypatch.setattr(kernels, "_NJIT", njit)

    def f(x: float) -> float:
        return 2 * x

    assert kernels.jit(f)(2.0) == 4.0
    assert calls == [True, False]


def _room(seed: int, yaw: bool) -> OccupancyGrid:
    """A 6 m room at 0.05 m with random boxes, at a random origin (and yaw)."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((120, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for _ in range(int(rng.integers(3, 8))):
        i, j = rng.integers(5, 105, 2)
        a, b = rng.integers(2, 25, 2)
        occ[i : i + a, j : j + b] = True
    ang = float(rng.uniform(-np.pi, np.pi)) if yaw else 0.0
    return OccupancyGrid.from_mask(occ, 0.05, (*rng.uniform(-3, 3, 2), ang))


@pytest.mark.parametrize("yaw", [False, True], ids=["aligned", "rotated"])
@pytest.mark.parametrize("seed", range(3))
def test_clearance_kernel_equals_the_tree(seed, yaw, numpy_path):
    """Every point, in free space, in boxes and off the map: the tree's numbers."""
    grid = _room(seed, yaw)
    cells = ObstacleCells(grid)
    rng = np.random.default_rng(seed)
    pts = grid.grid_to_world(rng.uniform(-0.5, 6.5, (600, 2)))
    fast = cells.clearance(pts.reshape(20, 30, 2))
    with numpy_path():
        ref = cells.clearance(pts).reshape(20, 30)
    assert (ref < 0).sum() > 10 and (ref > 0.5).sum() > 100  # inside, off the map and far
    if yaw:
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
    else:
        np.testing.assert_array_equal(fast, ref)
    empty = ObstacleCells(OccupancyGrid.from_mask(np.zeros((4, 4), dtype=bool), 0.5, (0, 0, 0)))
    with numpy_path():
        far = empty.clearance(pts[:3])
    np.testing.assert_array_equal(empty.clearance(pts[:3]), far)


@pytest.mark.parametrize("rows", [1, 2, 4, 8])
@pytest.mark.parametrize("yaw", [False, True], ids=["aligned", "rotated"])
def test_static_rows_kernel_equals_numpy(rows, yaw, numpy_path):
    grid = _room(10 + rows, yaw)
    term = StaticObstacles(ObstacleCells(grid), 0.25, StaticObstacleSettings(rows_per_stage=rows))
    rng = np.random.default_rng(rows)
    for _ in range(5):  # nominals in free space, near walls, in boxes
        nominal = grid.grid_to_world(rng.uniform(0.1, 5.9, (25, 2)))
        normals, rhs = term.halfspaces(nominal)
        with numpy_path():
            n_ref, r_ref = term.halfspaces(nominal)
        np.testing.assert_allclose(normals, n_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(rhs, r_ref, rtol=0, atol=1e-12)
        assert (np.abs(normals).sum(axis=-1) > 0).sum() > 10  # active rows were compared


def test_merit_with_a_static_map_is_compiled_and_equals_numpy(numpy_path):
    """The default terms and the static term: the kernel's merit plus the map's penalty."""
    planner, x0, cons, U = _problem(0)
    mapped = Planner(planner.config, static_map=_room(3, False))
    assert mapped._builder is not None
    obj = mapped._builder.objective
    assert fused_merit(obj, mapped.model) is not None
    rng = np.random.default_rng(0)
    batch = U + rng.normal(0, 0.3, (4, *U.shape))  # some plans run into the boxes
    goal, ref, u_prev = np.array([4.0, 0.5]), np.tile([4.0, 0.5], (N, 1)), np.array([0.2, 0.1])
    x0 = np.array([*mapped.static_map.field.origin[:2] + 0.4, np.pi])  # facing a wall
    x0[1] += 2.6
    args = (x0, batch, cons, ref, goal, u_prev, mapped.model, 0.1, planner.config.weights, obj)
    fast = merit(*args)
    mapped._static._last = None
    with numpy_path():
        slow = merit(*args)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert fast[2].shape[-1] == cons.num_obstacles + 1  # the static column after the people's
    assert np.any(fast[2][..., -1] < 0)  # a violated static margin was penalized


@pytest.mark.parametrize("solver", ["piqp", "clarabel"])
def test_closed_loop_with_a_map_equals_the_numpy_path(solver, numpy_path):
    """20 RTI steps in the benchmark's corridor among crossing people: the same plans."""
    from sqpnav.bench import plan as bench

    runs = []
    for on in (True, False):
        kernels.ENABLED = on
        cfg = PlannerConfig(horizon=15, max_obstacles=6, time_budget_ms=None, solver=solver)
        planner = Planner(cfg, static_map=bench.bench_map())
        people = bench.crossing_crowd(6, seed=3)
        x, model, controls = np.zeros(3), Unicycle(), []
        for _ in range(20):
            res = planner.plan(x, (5.0, 0.0), bench._prediction(people, 15))
            controls.append((res.controls, res.status, res.margins["static"]))
            x = model.step(x, res.control, 0.1)
            people[:, :2] += 0.1 * people[:, 2:]
        runs.append(controls)
    kernels.ENABLED = True
    for (ca, sa, ma), (cb, sb, mb) in zip(*runs, strict=True):
        assert sa == sb
        np.testing.assert_allclose(ca, cb, atol=1e-6)
        np.testing.assert_allclose(ma, mb, atol=1e-6)
    from sqpnav.kernels import cells as compiled_cells

    for name in ("clearance_into", "nearest_into", "occupied_into", "sector_rows_into"):
        # the warm-up's version only: no compilation inside the plans
        assert len(getattr(compiled_cells, name).signatures) == 1, name


@pytest.mark.parametrize("yaw", [False, True], ids=["aligned", "rotated"])
def test_nearest_cells_and_occupancy_kernels_equal_the_tree(yaw, numpy_path):
    """The ``k`` nearest within a radius, ties by index, and which points are in a cell."""
    grid = _room(20, yaw)
    cells = ObstacleCells(grid)
    rng = np.random.default_rng(5)
    pts = grid.grid_to_world(rng.uniform(-0.5, 6.5, (500, 2)))
    for k, radius in ((1, 3.0), (4, 0.5), (32, 1.5), (64, 1.0)):
        d, i = cells.nearest(pts, k, radius)
        with numpy_path():
            d_ref, i_ref = cells.nearest(pts, k, radius)
        np.testing.assert_array_equal(i, i_ref)
        np.testing.assert_array_equal(d, d_ref)
        assert np.all(np.diff(np.minimum(d, 1e9), axis=1) >= 0)  # increasing, inf last
        assert np.isfinite(d).any() and (radius > 0.5 or np.isinf(d).any())
    occ = cells.occupied(pts)
    with numpy_path():
        occ_ref = cells.occupied(pts)
    np.testing.assert_array_equal(occ, occ_ref)
    assert 10 < occ.sum() < 490
    # exact ties: a point midway between two cell centres gets the lower index first
    a, b = cells.points[0], cells.points[1]
    mid = 0.5 * (a + b)
    d, i = cells.nearest(mid[None], 2, 1.0)
    if d[0, 0] == d[0, 1]:
        assert i[0, 0] < i[0, 1]


def test_pursuit_rollout_equals_the_scalar_loop(numpy_path):
    """The compiled pursuit rollout against the Python loop: equal to rounding of ``hypot``."""
    from sqpnav.models._velocity import VelocityUnicycle

    model = Unicycle()
    limits = model.limits(PlannerConfig())
    rng = np.random.default_rng(5)
    exact = 0
    for case in range(400):
        x0 = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-4, 4)])
        if case % 3 == 0:  # at rest next to its goal: the distance caps the speed
            targets = [x0[:2] + rng.normal(0, 0.05, 2)]
        else:
            targets = [rng.uniform(-6, 6, 2) for _ in range(int(rng.integers(1, 30)))]
        prev = rng.uniform(-1, 1, 2)
        fast = model.steer(x0, targets, 1.2, prev, 0.1, N, limits)
        ref = VelocityUnicycle.steer(model, x0, targets, 1.2, prev, 0.1, N, limits)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
        exact += bool(np.array_equal(fast, ref))
        with numpy_path():  # the numpy path is the loop itself
            np.testing.assert_array_equal(model.steer(x0, targets, 1.2, prev, 0.1, N, limits), ref)
    assert exact >= 300  # most are bit-identical (hypot differs in the last bit at times)


def test_qp_objective_and_the_verified_objective_are_bit_identical(numpy_path):
    """``P z`` compiled in scipy's order: the objective of every path is the same number."""
    from sqpnav.kernels import checks
    from sqpnav.solvers.verification import checked_objective

    planner, data = _step_data(1)
    qp = planner._builder.build(data)
    res = planner.backend.solve(qp)
    assert res.z is not None
    rng = np.random.default_rng(2)
    for z in (res.z, rng.normal(size=res.z.size)):
        pz = np.empty(qp.n)
        checks.csc_product(*kernels.csc_arrays(qp.P), z, pz)
        np.testing.assert_array_equal(pz, qp.P @ z)
        fast = qp.objective(z)
        with numpy_path():
            ref = qp.objective(z)
            why_ref, obj_ref = checked_objective(qp, res.z, 1e-4)
        assert fast == ref == float(0.5 * z @ (qp.P @ z) + qp.q @ z + qp.constant)
    why, obj = checked_objective(qp, res.z, 1e-4)
    assert (why, obj) == (why_ref, obj_ref) == ("", qp.objective(res.z))
    assert res.verify_objective(qp, 1e-4) == "" and res.objective == obj
    bad = np.where(np.arange(res.z.size) == 0, np.inf, res.z)
    assert checked_objective(qp, bad, 1e-4)[0] == "a non-finite solution"


def test_plain_keeps_one_copy_of_a_read_only_array_while_it_lives():
    import gc

    base = np.arange(6.0)
    base.setflags(write=False)
    first = kernels.plain(base)
    assert first is not base and first.flags.writeable and np.array_equal(first, base)
    assert kernels.plain(base) is first  # the same copy again
    view = np.arange(6.0)[::1]
    ro_view = view.view()
    ro_view.setflags(write=False)  # a read-only view of a writeable array: copied every time
    assert kernels.plain(ro_view) is not kernels.plain(ro_view)
    key = id(base)
    del base, first
    gc.collect()
    assert key not in kernels._COPIES


def test_compiled_structure_and_value_checks_agree_with_numpy():
    from sqpnav.kernels import checks

    rng = np.random.default_rng(3)
    for _ in range(50):
        v = rng.normal(size=20)
        v[rng.random(20) < 0.2] = np.inf
        v[rng.random(20) < 0.1] = -np.inf
        f = np.isfinite(v)
        assert checks.same_finiteness(v, f)
        g = f.copy()
        g[int(rng.integers(20))] ^= True
        assert not checks.same_finiteness(v, g)
        lo, hi = v.copy(), -v
        a = rng.normal(size=7)
        expected = bool(np.isfinite(a).all() and (lo < np.inf).all() and (hi > -np.inf).all())
        assert checks.assembled_values_ok(a, a, a, a, lo, hi) == expected


def test_closed_loop_arriving_at_the_goal_equals_the_numpy_path(numpy_path):
    """A robot arriving and staying at its goal (the pursuit rollout at rest runs every step)."""
    runs = []
    for on in (True, False):
        kernels.ENABLED = on
        planner = Planner(PlannerConfig(horizon=N, time_budget_ms=None))
        x, model, plans = np.array([0.0, 0.0, 0.3]), Unicycle(), []
        for _ in range(40):
            res = planner.plan(x, (1.5, 0.4))
            plans.append((res.controls, res.status, res.start))
            x = model.step(x, res.control, 0.1)
        runs.append(plans)
    kernels.ENABLED = True
    for (ca, sa, ra), (cb, sb, rb) in zip(*runs, strict=True):
        assert (sa, ra) == (sb, rb)
        np.testing.assert_allclose(ca, cb, atol=1e-9)


def test_limits_check_gives_the_numpy_verdict():
    """Box and rate test of returned plans: compiled and numpy agree, window-miss case included."""
    from sqpnav.kernels.limits import within_box_rate
    from sqpnav.planner.limits import ControlLimits

    limits = ControlLimits.from_model(Unicycle(), PlannerConfig(horizon=N))
    lim = limits.limits
    rng = np.random.default_rng(4)
    verdicts = []
    for case in range(600):
        prev = rng.uniform(-0.3, 1.5, 2) if case % 4 else np.array([1.6, 0.0])  # beyond the box
        steps = rng.uniform(-1, 1, (N, 2)) * lim.rate * rng.choice([0.5, 1.0, 1.3])
        controls = prev + np.cumsum(steps, axis=0)
        if case % 5 == 0:
            controls = np.clip(controls, lim.u_lower, lim.u_upper)
        if case % 7 == 0:  # on a bound exactly
            controls[3] = lim.u_upper
        if case % 8 == 0:  # u_{-1} beyond the box: u_0 on the bound, or one ulp inside
            controls[0] = np.nextafter(lim.u_upper, 0.0) if case % 16 else lim.u_upper
        ref = limits._within_box_rate(controls, prev)
        fast = within_box_rate(controls, prev, lim.u_lower.copy(), lim.u_upper.copy(),
                               lim.rate.copy())  # fmt: skip
        assert fast == ref
        assert limits.within(controls, prev) == ref
        verdicts.append(ref)
    assert 50 < sum(verdicts) < 550  # both verdicts occur


def test_the_fused_verification_equals_its_parts():
    """``verified_product``: the worst violation and ``P z`` of the separate kernels, bitwise."""
    from sqpnav.kernels import checks

    planner, data = _step_data(1)
    qp = planner._builder.build(data)
    res = planner.backend.solve(qp)
    assert res.z is not None
    rng = np.random.default_rng(4)
    sides = [kernels.plain(v) for v in (qp.b, qp.c_lower, qp.c_upper, qp.lb, qp.ub)]
    A, C, P = (kernels.csc_arrays(m) for m in (qp.A, qp.C, qp.P))
    for z in (res.z, rng.normal(size=qp.n), 1e3 * rng.normal(size=qp.n)):
        pz = np.empty(qp.n)
        worst = checks.verified_product(*A, sides[0], *C, *sides[1:], *P, z, pz)
        assert worst == checks.worst_violation(*A, sides[0], *C, *sides[1:], z)
        np.testing.assert_array_equal(pz, qp.P @ z)
        assert qp.objective_from_product(z, pz) == qp.objective(z)
    for bad in (np.inf, -np.inf, np.nan):
        z = res.z.copy()
        z[int(rng.integers(qp.n))] = bad
        assert checks.verified_product(*A, sides[0], *C, *sides[1:], *P, z, np.empty(qp.n)) == -1.0
