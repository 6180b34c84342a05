"""The static-obstacle term: plans keep off a map's occupied cells (checked on the grid itself).

Every check here is against the occupancy grid's cells, by brute force over all
of them, independently of the distance field and of the k-d tree the term uses.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from conftest import SOLVERS

from sqpnav import Planner, PlannerConfig, kernels
from sqpnav.config import CostWeights, StaticObstacleSettings
from sqpnav.config_files import config_from_dict, config_to_dict
from sqpnav.errors import ConfigError, InputError
from sqpnav.maps import ObstacleCells, OccupancyGrid, SignedDistanceField
from sqpnav.models import Unicycle
from sqpnav.qp import QPBuilder, QPLayout, StepData
from sqpnav.solvers import make_backend
from sqpnav.sqp import heading_reference
from sqpnav.terms import StaticObstacles

R = 0.25  # robot radius [m]


def _random_map(seed: int, yaw: bool = False) -> OccupancyGrid:
    """An 8 m × 8 m room at 0.1 m with random boxes (and a random origin and yaw)."""
    rng = np.random.default_rng(seed)
    h = w = 80
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for _ in range(int(rng.integers(3, 7))):
        i, j = rng.integers(5, 70, 2)
        a, b = rng.integers(2, 12, 2)
        occ[i : i + a, j : j + b] = True
    origin = (
        (*rng.uniform(-3, 3, 2), float(rng.uniform(-np.pi, np.pi))) if yaw else (-4.0, -4.0, 0.0)
    )
    return OccupancyGrid.from_mask(occ, 0.1, origin)


def _square_distance(grid: OccupancyGrid, points: np.ndarray) -> np.ndarray:
    """Distance (P,) from world points (P, 2) to the nearest occupied cell square, by brute force.

    Points off the map count as inside an obstacle (distance 0): the world beyond a map
    is unknown.
    """
    uv = grid.world_to_grid(points)  # grid-frame coordinates [m]
    res = grid.resolution
    ii, jj = np.nonzero(grid.occupied_mask())
    cu, cv = (jj + 0.5) * res, (ii + 0.5) * res
    gu = np.maximum(np.abs(uv[:, None, 0] - cu[None]) - res / 2, 0.0)
    gv = np.maximum(np.abs(uv[:, None, 1] - cv[None]) - res / 2, 0.0)
    d = np.sqrt(gu**2 + gv**2).min(axis=1)
    off = (uv[:, 0] < 0) | (uv[:, 1] < 0) | (uv[:, 0] > grid.width * res)
    off |= uv[:, 1] > grid.height * res
    return np.where(off, 0.0, d)


def _free_point(grid: OccupancyGrid, rng: np.random.Generator, clearance: float) -> np.ndarray:
    while True:
        uv = rng.uniform(0.5, 7.5, 2)
        p = grid.grid_to_world(uv[None])[0]
        if _square_distance(grid, p[None])[0] > clearance:
            return p


@pytest.mark.parametrize("compiled", [True, False], ids=["kernel", "numpy"])
@pytest.mark.parametrize("seed", range(4))
def test_clearance_is_the_exact_distance_to_the_cells(seed, compiled, monkeypatch):
    if compiled and not kernels.ENABLED:
        pytest.skip("numba is not installed")
    monkeypatch.setattr(kernels, "ENABLED", compiled)
    grid = _random_map(seed, yaw=seed % 2 == 1)
    cells = ObstacleCells(grid)
    rng = np.random.default_rng(100 + seed)
    # 3000 points: with 400 a search among the four nearest centres only (5.6 mm off
    # where a box's corner is nearer than the wall cells whose centres are nearer) passed
    pts = grid.grid_to_world(rng.uniform(0.05, 7.95, (3000, 2)))
    exact = _square_distance(grid, pts)
    got = cells.clearance(pts)
    outside = exact > 0
    assert outside.sum() > 1000 and (~outside).sum() > 30
    np.testing.assert_allclose(got[outside], exact[outside], atol=1e-9)
    assert np.all(got[~outside] <= 0.0)


@pytest.mark.parametrize("rows_per_stage", [1, 4, 8])
def test_every_point_of_the_halfspaces_keeps_off_the_cells_that_gave_them(rows_per_stage):
    """The support-function offset: a row keeps the disc off the whole cell square."""
    grid = _random_map(7, yaw=True)
    cells = ObstacleCells(grid)
    settings = StaticObstacleSettings(rows_per_stage=rows_per_stage, margin=0.05)
    term = StaticObstacles(cells, R, settings)
    rng = np.random.default_rng(3)
    nominal = np.array([_free_point(grid, rng, 0.02) for _ in range(12)])
    normals, rhs = term.halfspaces(nominal)
    assert normals.shape == (12, rows_per_stage, 2) and rhs.shape == (12, rows_per_stage)
    active = np.linalg.norm(normals, axis=-1) > 0
    assert active.any(axis=1).sum() >= 6
    res = grid.resolution
    c, s_ = np.cos(grid.origin[2]), np.sin(grid.origin[2])
    axes = np.array([[c, s_], [-s_, c]])
    checked = 0
    for k in range(12):
        n, b = normals[k, active[k]], rhs[k, active[k]]
        p = nominal[k] + rng.uniform(-2, 2, (4000, 2))
        p = p[np.all(p @ n.T >= b, axis=1)]
        assert len(p) > 50
        for nk, bk in zip(n, b, strict=True):
            # the row's cell: o = p̄ − d·n with b = n·o + h(|n·e_u| + |n·e_v|) + R + margin
            support = res / 2 * np.abs(axes @ nk).sum()
            d = nk @ nominal[k] - (bk - support - R - settings.margin)
            o = nominal[k] - d * nk
            assert grid.is_occupied(o[None])[0]  # it is an occupied cell's centre
            rel = (p - o) @ axes.T
            gap = np.maximum(np.abs(rel) - res / 2, 0.0)
            assert np.sqrt((gap**2).sum(axis=1)).min() >= R + settings.margin - 1e-9
            checked += 1
    assert checked >= 10


def _brute_static_rows(
    grid: OccupancyGrid, nominal: np.ndarray, settings: StaticObstacleSettings
) -> tuple[np.ndarray, np.ndarray]:
    """The term's rows written from the grid by loops: sectors, nearest boundary cell, support."""
    occ = np.pad(grid.occupied_mask(), 1, constant_values=True)
    res = grid.resolution
    c, s = np.cos(grid.origin[2]), np.sin(grid.origin[2])
    eu, ev = np.array([c, s]), np.array([-s, c])
    corner = grid.origin[:2] - res * (eu + ev)
    K = settings.rows_per_stage
    normals = np.zeros((len(nominal), K, 2))
    rhs = np.zeros((len(nominal), K))
    centres = []
    for i in range(occ.shape[0]):
        for j in range(occ.shape[1]):
            if not occ[i, j]:
                continue
            nb = [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)]
            if any(
                0 <= a < occ.shape[0] and 0 <= b < occ.shape[1] and not occ[a, b] for a, b in nb
            ):
                centres.append(corner + (j + 0.5) * res * eu + (i + 0.5) * res * ev)
    centres = np.array(centres)
    for k, p in enumerate(nominal):
        d = np.linalg.norm(centres - p, axis=1)
        near = np.argsort(d, kind="stable")[: settings.neighbours]
        near = near[d[near] <= settings.search_radius]
        for sector in range(K):
            best = None
            for q in near:
                v = centres[q] - p
                ang = np.arctan2(v[1], v[0]) + np.pi
                if min(int(ang / (2 * np.pi / K)), K - 1) == sector and (
                    best is None or d[q] < d[best]
                ):
                    best = q
            if best is None:
                continue
            n = (p - centres[best]) / d[best]
            normals[k, sector] = n
            rhs[k, sector] = (
                n @ centres[best] + res / 2 * (abs(n @ eu) + abs(n @ ev)) + R + settings.margin
            )
    return normals, rhs


def test_rows_match_a_brute_force_construction_from_the_grid():
    grid = _random_map(11, yaw=True)
    settings = StaticObstacleSettings(rows_per_stage=6, neighbours=64, search_radius=1.2)
    term = StaticObstacles(ObstacleCells(grid), R, settings)
    rng = np.random.default_rng(5)
    nominal = np.array([_free_point(grid, rng, 0.05) for _ in range(10)])
    n_got, b_got = term.halfspaces(nominal)
    n_ref, b_ref = _brute_static_rows(grid, nominal, settings)
    np.testing.assert_allclose(n_got, n_ref, atol=1e-9)
    np.testing.assert_allclose(b_got, b_ref, atol=1e-9)


def _scenario(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    grid = _random_map(seed)
    N, dt = int(rng.integers(5, 16)), 0.2
    p0 = _free_point(grid, rng, 0.5)
    goal = _free_point(grid, rng, 0.5)
    th = float(np.arctan2(*(goal - p0)[::-1]) + rng.normal(0, 0.5))
    x0 = np.array([*p0, th])
    ubar = np.column_stack([rng.uniform(0.3, 1.0, N), rng.uniform(-0.5, 0.5, N)])
    return dict(grid=grid, N=N, dt=dt, x0=x0, goal=goal, ubar=ubar, rate=np.array([0.3, 0.8]))


_REF_CACHE: dict[int, tuple] = {}


def _cvxpy_static(sc: dict, settings: StaticObstacleSettings, w: CostWeights) -> tuple:
    """The linearized problem with the static rows, written from the model and the grid."""
    N, dt, x0, goal = sc["N"], sc["dt"], sc["x0"], sc["goal"]
    xbar = Unicycle().rollout(x0, sc["ubar"], dt)
    ubar = sc["ubar"]
    normals, rhs = _brute_static_rows(sc["grid"], xbar[1:, :2], settings)
    X, U = cp.Variable((N, 3)), cp.Variable((N, 2))
    S = cp.Variable(N, nonneg=True)
    cons = [U[:, 0] >= 0.0, U[:, 0] <= 1.2, U[:, 1] >= -1.5, U[:, 1] <= 1.5]
    cost = 0
    d = goal - x0[:2]
    th_ref = x0[2] + (np.arctan2(d[1], d[0]) - x0[2] + np.pi) % (2 * np.pi) - np.pi
    for k in range(N):
        th, v = xbar[k, 2], ubar[k, 0]
        A = np.array([[1, 0, -dt * v * np.sin(th)], [0, 1, dt * v * np.cos(th)], [0, 0, 1]])
        B = np.array([[dt * np.cos(th), 0], [dt * np.sin(th), 0], [0, dt]])
        f = xbar[k] + dt * np.array([v * np.cos(th), v * np.sin(th), ubar[k, 1]])
        x_prev = x0 if k == 0 else X[k - 1]
        cons.append(X[k] == f + A @ (x_prev - xbar[k]) + B @ (U[k] - ubar[k]))
        du = U[k] - (np.zeros(2) if k == 0 else U[k - 1])
        cons += [cp.abs(du[0]) <= sc["rate"][0], cp.abs(du[1]) <= sc["rate"][1]]
        cost += w.position * cp.sum_squares(X[k, :2] - goal) + w.heading * (X[k, 2] - th_ref) ** 2
        cost += w.control[0] * U[k, 0] ** 2 + w.control[1] * U[k, 1] ** 2
        cost += w.rate[0] * du[0] ** 2 + w.rate[1] * du[1] ** 2
        for s in range(settings.rows_per_stage):
            cons.append(normals[k, s] @ X[k, :2] + S[k] >= rhs[k, s])
    cost += w.terminal * cp.sum_squares(X[N - 1, :2] - goal)
    cost += settings.slack_linear * cp.sum(S) + settings.slack_quadratic * cp.sum_squares(S)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL, prob.status
    return float(prob.value), X.value, U.value, S.value, xbar


@pytest.mark.parametrize("solver", SOLVERS)
def test_qp_with_static_rows_matches_cvxpy(solver):
    settings = StaticObstacleSettings(rows_per_stage=4, slack_linear=1e4, slack_quadratic=100.0)
    w = CostWeights()
    backend = make_backend(solver, "auto", "default")
    active = 0
    for seed in range(6):
        sc = _scenario(seed)
        if seed not in _REF_CACHE:  # the same reference for every solver
            _REF_CACHE[seed] = _cvxpy_static(sc, settings, w)
        obj_ref, X, U, S, xbar = _REF_CACHE[seed]
        N = sc["N"]
        term = StaticObstacles(ObstacleCells(sc["grid"]), R, settings)
        builder = QPBuilder(
            QPLayout(N, 0),
            Unicycle(),
            sc["dt"],
            w,
            np.array([0.0, -1.5]),
            np.array([1.2, 1.5]),
            sc["rate"],
            terms=[term],
        )
        qp = builder.build(
            StepData(
                sc["x0"],
                xbar,
                sc["ubar"],
                np.zeros((N, 0, 2)),
                np.zeros((N, 0)),
                np.broadcast_to(sc["goal"], (N, 2)),
                sc["goal"],
                np.zeros(2),
                heading_reference(sc["x0"], sc["goal"]),
            )
        )
        res = backend.solve(qp)
        assert res.usable, (seed, res.status)
        xs, us, _ = qp.layout.split(res.z)
        slack = res.z[qp.layout.extra_slice]
        scale = max(1.0, abs(obj_ref))
        assert abs(qp.objective(res.z) - obj_ref) <= 1e-4 * scale, seed
        assert np.abs(xs - X).max() <= 2e-3 and np.abs(us - U).max() <= 2e-3, seed
        assert np.abs(slack - S).max() <= 1e-3, seed
        z_ref = qp.layout.join(X, U, np.zeros((N, 0)), S)
        assert abs(qp.objective(z_ref) - obj_ref) <= 1e-6 * scale
        # a row is active where the cvxpy solution lies on it
        normals, rhs = term.halfspaces(xbar[1:, :2])
        on_row = np.abs(np.einsum("ksd,kd->ks", normals, X[:, :2]) + S[:, None] - rhs) < 1e-5
        active += int(np.any(on_row & (np.linalg.norm(normals, axis=-1) > 0)))
    assert active >= 2, active


def _closed_loop(seed: int) -> tuple[int, int, int]:
    """(steps, plans whose static margins hold, plans that come within 0.3 m of a wall)."""
    grid = _random_map(seed, yaw=seed % 2 == 1)
    rng = np.random.default_rng(seed)
    cfg = PlannerConfig(robot_radius=R, max_iterations=4)
    planner = Planner(cfg, static_map=grid)
    model = Unicycle()
    x = np.array([*_free_point(grid, rng, 0.6), rng.uniform(-np.pi, np.pi)])
    goal = _free_point(grid, rng, 0.6)
    held = near = 0
    steps = 30
    # a stage keeps sqrt((R + margin)² + (v_max·dt/2)²): the chord between two stages then
    # keeps R + margin even where it passes a corner
    step = cfg.v_bounds[1] * cfg.dt
    stage_clearance = float(np.hypot(R + cfg.static_obstacles.margin, step / 2))
    for _ in range(steps):
        r = planner.plan(x, goal)
        m = r.margins["static"]
        assert m.shape == (cfg.horizon, 1)
        exact = _square_distance(grid, r.states[1:, :2])
        np.testing.assert_allclose(m[:, 0], exact - stage_clearance, atol=1e-9)
        if m.min() >= -1e-6:
            held += 1
            assert exact.min() >= stage_clearance - 1e-6
            # and so does the straight path between the stages, with R + margin
            pts = r.states[:, :2]
            t = np.linspace(0.0, 1.0, 21)[:, None, None]
            swept = (pts[:-1] + t * (pts[1:] - pts[:-1])).reshape(-1, 2)
            assert _square_distance(grid, swept).min() >= R + cfg.static_obstacles.margin - 1e-6
        near += int(exact.min() < R + 0.3)
        x = model.step(x, r.control, cfg.dt)
        assert _square_distance(grid, x[None, :2])[0] >= R  # the executed motion, too
    return steps, held, near


def test_closed_loop_plans_keep_off_the_occupied_cells():
    """Seeded random maps: every stage of every plan whose static margins hold lies
    ≥ robot radius + margin from every occupied cell square (brute force on the grid)."""
    near_walls = 0
    for seed in range(5):
        steps, held, near = _closed_loop(seed)
        assert held >= 0.9 * steps, (seed, held)
        near_walls += int(near > 0)
    assert near_walls >= 2  # the walls did shape the plans


def test_the_planner_api():
    grid = _random_map(1)
    cfg = PlannerConfig()
    with pytest.raises(InputError, match="static_map must be"):
        Planner(cfg, static_map=np.zeros((4, 4)))
    a = Planner(cfg, static_map=grid)
    b = Planner(cfg, static_map=SignedDistanceField.from_grid(grid))
    c = Planner(cfg, static_map=ObstacleCells(grid))
    x, g = np.array([-2.0, -3.0, 0.5]), np.array([2.0, 2.5])
    ra, rb, rc = (p.plan(x, g) for p in (a, b, c))
    np.testing.assert_array_equal(ra.controls, rb.controls)
    np.testing.assert_array_equal(ra.controls, rc.controls)
    assert "static" in ra.costs
    # reset == a fresh planner, with the map
    for _ in range(3):
        a.plan(x, g)
    a.reset()
    np.testing.assert_array_equal(a.plan(x, g).controls, ra.controls)
    # swapping the map keeps the pattern; removing and adding it rebuilds it
    n_before = a._builder.layout.n_variables
    a.set_static_map(_random_map(2))
    assert a._builder.layout.n_variables == n_before
    a.set_static_map(None)
    assert "static" not in a.plan(x, g).costs
    a.set_static_map(grid)
    a.reset()
    np.testing.assert_array_equal(a.plan(x, g).controls, ra.controls)
    assert a.static_map is not None and Planner(cfg).static_map is None


def test_settings_are_validated_and_round_trip():
    with pytest.raises(ConfigError, match="static_obstacles.rows_per_stage"):
        StaticObstacleSettings(rows_per_stage=0)
    with pytest.raises(ConfigError, match="static_obstacles.margin"):
        StaticObstacleSettings(margin=-0.1)
    with pytest.raises(ConfigError, match="static_obstacles.slack_linear must exceed"):
        PlannerConfig(static_obstacles=StaticObstacleSettings(slack_linear=500.0))
    cfg = PlannerConfig(static_obstacles=StaticObstacleSettings(rows_per_stage=6, margin=0.1))
    data = config_to_dict(cfg)
    assert data["static_obstacles"]["rows_per_stage"] == 6
    assert config_from_dict(PlannerConfig, data) == cfg
