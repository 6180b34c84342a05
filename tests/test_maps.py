"""Maps: occupancy grids, map_server files, the signed distance field and routes.

The distance field is checked against brute force on small random grids, the
loader against a map written by hand in the map_server format and against the
same map built in code, and routes against the grid itself (every point of a
route keeps its clearance from every occupied cell square).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sqpnav.errors import InputError
from sqpnav.maps import (
    OCCUPIED,
    UNKNOWN,
    NoRouteError,
    OccupancyGrid,
    PathReference,
    SignedDistanceField,
    load_map_server,
    plan_route,
    save_map_server,
)
from sqpnav.maps.map_server import read_pgm


def _random_grid(seed: int, h: int = 14, w: int = 17, p: float = 0.15, yaw: float = 0.0):
    rng = np.random.default_rng(seed)
    mask = rng.random((h, w)) < p
    origin = (rng.uniform(-3, 3), rng.uniform(-3, 3), yaw)
    return OccupancyGrid.from_mask(mask, resolution=0.1 + 0.1 * rng.random(), origin=origin)


def _dist_to_squares(points: np.ndarray, grid: OccupancyGrid, mask: np.ndarray) -> np.ndarray:
    """Exact distance [m] from world points (P, 2) to the union of the ``mask`` cells (squares)."""
    uv = grid.world_to_grid(points) / grid.resolution  # cell units, grid frame
    i, j = np.nonzero(mask)
    du = np.maximum(np.maximum(j[None] - uv[:, :1], uv[:, :1] - (j[None] + 1)), 0.0)
    dv = np.maximum(np.maximum(i[None] - uv[:, 1:], uv[:, 1:] - (i[None] + 1)), 0.0)
    return np.hypot(du, dv).min(axis=1) * grid.resolution


# ---------------------------------------------------------------------------- grid
def test_cell_transforms_with_yaw_are_inverse_and_put_row_zero_at_the_bottom():
    grid = OccupancyGrid(np.zeros((4, 6), dtype=np.int8), 0.5, origin=(1.0, -2.0, np.pi / 2))
    centers = grid.cell_centers()
    # yaw 90°: the grid's +u axis points along world +y, +v along world -x
    np.testing.assert_allclose(centers[0, 0], [1.0 - 0.25, -2.0 + 0.25])
    np.testing.assert_allclose(centers[0, 1] - centers[0, 0], [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(centers[1, 0] - centers[0, 0], [-0.5, 0.0], atol=1e-12)
    ij = grid.world_to_cell(centers)
    np.testing.assert_array_equal(ij[..., 0], np.arange(4)[:, None] * np.ones(6, int))
    np.testing.assert_array_equal(ij[..., 1], np.ones(4, int)[:, None] * np.arange(6))
    np.testing.assert_allclose(grid.grid_to_world(grid.world_to_grid(centers)), centers)


def test_grid_validation_names_the_field():
    with pytest.raises(InputError, match="data\\[0, 1\\]"):
        OccupancyGrid(np.array([[0, 101]]), 0.1)
    with pytest.raises(Exception, match="resolution"):
        OccupancyGrid(np.zeros((2, 2), dtype=int), 0.0)
    with pytest.raises(InputError, match="origin"):
        OccupancyGrid(np.zeros((2, 2), dtype=int), 0.1, origin=(0.0, np.nan, 0.0))
    with pytest.raises(InputError, match="dtype"):
        OccupancyGrid(np.zeros((2, 2)), 0.1)


def test_grid_copies_and_freezes_its_input():
    data = np.zeros((3, 3), dtype=np.int8)
    grid = OccupancyGrid(data, 0.1)
    data[1, 1] = 100
    assert grid.data[1, 1] == 0
    assert not grid.data.flags.writeable


def test_is_occupied_treats_unknown_and_off_map_as_obstacles_by_default():
    data = np.zeros((3, 3), dtype=np.int8)
    data[0, 0] = OCCUPIED
    data[2, 2] = UNKNOWN
    grid = OccupancyGrid(data, 1.0)
    pts = np.array([[0.5, 0.5], [2.5, 2.5], [1.5, 1.5], [-1.0, 0.5]])
    np.testing.assert_array_equal(grid.is_occupied(pts), [True, True, False, True])
    np.testing.assert_array_equal(
        grid.is_occupied(pts, unknown_is_occupied=False), [True, False, False, False]
    )


def test_polygons_rasterize_interiors_and_thin_walls():
    square = [(1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (1.0, 3.0)]
    wall = [(0.0, 4.52), (5.0, 4.52)]  # a zero-width wall between cell centres
    grid = OccupancyGrid.from_polygons([square, wall], 0.1, (0.0, 0.0, 5.0, 5.0))
    assert grid.data.shape == (50, 50)
    centers = grid.cell_centers()
    inside = (np.abs(centers[..., 0] - 2.0) < 1.0) & (np.abs(centers[..., 1] - 2.0) < 1.0)
    assert grid.occupied_mask()[inside].all()
    assert grid.occupied_mask()[45].all()  # the row holding y = 4.52 is a wall end to end
    assert not grid.occupied_mask()[44].any() and not grid.occupied_mask()[46].any()


# ---------------------------------------------------------------------------- map_server
def _write_hand_map(tmp_path, negate: int = 0, mode: str = "trinary"):
    # 3 rows x 4 columns, first image row = top of the map
    pixels = np.array(
        [
            [0, 254, 254, 205],  # top row: occupied, free, free, unknown
            [254, 254, 128, 254],  # 128: p = 0.498 -> unknown (trinary)
            [254, 10, 254, 254],  # bottom row
        ],
        dtype=np.uint8,
    )
    if negate:
        pixels = 255 - pixels
    (tmp_path / "m.pgm").write_bytes(b"P5\n# hand\n4 3\n255\n" + pixels.tobytes())
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.3]\n"
        f"negate: {negate}\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n"
    )
    return tmp_path / "m.yaml"


@pytest.mark.parametrize("negate", [0, 1])
def test_map_server_yaml_equals_the_same_map_built_in_code(tmp_path, negate):
    grid = load_map_server(_write_hand_map(tmp_path, negate))
    expected = np.array(
        [
            [0, 100, 0, 0],  # bottom row first
            [0, 0, -1, 0],
            [100, 0, 0, -1],
        ],
        dtype=np.int8,
    )
    built = OccupancyGrid(expected, 0.05, origin=(-1.0, 2.0, 0.3))
    np.testing.assert_array_equal(grid.data, built.data)
    assert grid.resolution == built.resolution
    np.testing.assert_array_equal(grid.origin, built.origin)
    # the lower-left pixel's corner is the origin; the top-left pixel (occupied) sits at row 2
    corner = grid.grid_to_world(np.array([0.025, 2.5 * 0.05]))
    assert grid.is_occupied(corner)


def test_map_server_scale_and_raw_modes(tmp_path):
    scaled = load_map_server(_write_hand_map(tmp_path, mode="scale"))
    p = (255 - 128) / 255
    assert scaled.data[1, 2] == round(99 * (p - 0.196) / (0.65 - 0.196))
    raw = load_map_server(_write_hand_map(tmp_path, mode="raw"))
    assert raw.data[0, 1] == 10  # bottom row, column 1: pixel value 10
    assert raw.data[0, 0] == UNKNOWN  # 254 > 100


def test_map_server_round_trip(tmp_path):
    grid = _random_grid(3, yaw=0.4)
    data = grid.data.copy()
    data[0, :3] = UNKNOWN
    grid = OccupancyGrid(data, grid.resolution, grid.origin)
    path = save_map_server(grid, tmp_path / "saved.yaml")
    again = load_map_server(path)
    np.testing.assert_array_equal(again.data, grid.data)
    np.testing.assert_allclose(again.origin, grid.origin)
    assert again.resolution == grid.resolution
    assert read_pgm(tmp_path / "saved.pgm").shape == grid.data.shape


def test_map_server_errors_name_the_key(tmp_path):
    path = _write_hand_map(tmp_path)
    text = path.read_text()
    path.write_text(text.replace("resolution: 0.05\n", ""))
    with pytest.raises(InputError, match="resolution"):
        load_map_server(path)
    path.write_text(text.replace("mode: trinary", "mode: fancy"))
    with pytest.raises(InputError, match="mode"):
        load_map_server(path)
    path.write_text(text.replace("image: m.pgm", "image: nothere.pgm"))
    with pytest.raises(InputError, match="nothere.pgm"):
        load_map_server(path)
    path.write_text(text.replace("free_thresh: 0.196", "free_thresh: 0.9"))
    with pytest.raises(InputError, match="free_thresh"):
        load_map_server(path)


def test_ascii_pgm(tmp_path):
    (tmp_path / "a.pgm").write_text("P2\n3 2\n# c\n15\n0 15 7\n15 15 0\n")
    px = read_pgm(tmp_path / "a.pgm")
    np.testing.assert_array_equal(px, [[0, 255, 119], [255, 255, 0]])


# ---------------------------------------------------------------------------- distance field
@pytest.mark.parametrize("seed", range(6))
def test_distance_field_matches_brute_force_at_cell_centres(seed):
    grid = _random_grid(seed, yaw=0.3 * seed)
    sdf = SignedDistanceField.from_grid(grid, unknown_is_occupied=False)
    occ = grid.occupied_mask()
    centers = grid.cell_centers().reshape(-1, 2)
    flat = occ.ravel()
    d = np.linalg.norm(centers[:, None] - centers[None], axis=-1)
    brute = np.where(
        flat,
        -(d[:, ~flat].min(axis=1) - grid.resolution / 2),
        d[:, flat].min(axis=1) - grid.resolution / 2,
    )
    np.testing.assert_allclose(sdf.values(centers), brute, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_distance_field_is_within_its_error_bound_of_the_true_distance(seed):
    grid = _random_grid(seed + 10, yaw=0.5)
    sdf = SignedDistanceField.from_grid(grid, unknown_is_occupied=False)
    rng = np.random.default_rng(seed)
    uv = rng.uniform(0.5, [grid.width - 0.5, grid.height - 0.5], size=(400, 2)) * grid.resolution
    pts = grid.grid_to_world(uv)
    true = _dist_to_squares(pts, grid, grid.occupied_mask())
    free = ~grid.is_occupied(pts, unknown_is_occupied=False)
    err = sdf.values(pts)[free] - true[free]
    assert np.all(np.abs(err) <= sdf.error_bound + 1e-9)


def test_distance_field_gradient_matches_finite_differences():
    grid = _random_grid(2, yaw=0.7)
    sdf = SignedDistanceField.from_grid(grid)
    rng = np.random.default_rng(0)
    uv = rng.uniform(1.2, [grid.width - 1.2, grid.height - 1.2], size=(200, 2)) * grid.resolution
    pts = grid.grid_to_world(uv)
    _, g = sdf.evaluate(pts)
    h = 1e-6
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    fd = np.stack(
        [
            (sdf.values(pts + ex) - sdf.values(pts - ex)) / (2 * h),
            (sdf.values(pts + ey) - sdf.values(pts - ey)) / (2 * h),
        ],
        axis=-1,
    )
    # bilinear: differentiable except on the lattice lines, where one-sided slopes differ
    close = np.all(np.abs(fd - g) < 1e-5, axis=1)
    assert close.mean() > 0.97


def test_unknown_world_is_an_obstacle_and_the_field_keeps_falling_off_the_map():
    grid = OccupancyGrid(np.zeros((10, 10), dtype=np.int8), 0.1)
    sdf = SignedDistanceField.from_grid(grid)
    assert sdf.values(np.array([0.45, 0.45])) == pytest.approx(0.45, abs=1e-9)
    inside, far = sdf.values(np.array([[0.05, 0.5], [-1.0, 0.5]]))
    assert inside == pytest.approx(0.05, abs=1e-9)
    assert far < -0.9
    open_sdf = SignedDistanceField.from_grid(grid, unknown_is_occupied=False)
    assert open_sdf.values(np.array([0.5, 0.5])) > 1.0


def test_crop_gives_the_same_values_inside_its_window():
    grid = _random_grid(5, h=60, w=70, yaw=-0.4)
    sdf = SignedDistanceField.from_grid(grid)
    center = grid.cell_centers()[30, 35]
    win = sdf.crop(center, 1.0)
    assert win.values_grid.size < sdf.values_grid.size / 4
    rng = np.random.default_rng(1)
    ang, rad = rng.uniform(0, 2 * np.pi, 300), np.sqrt(rng.uniform(0, 1, 300))
    pts = center + rad[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    np.testing.assert_allclose(win.values(pts), sdf.values(pts), atol=1e-12)
    np.testing.assert_allclose(win.gradients(pts), sdf.gradients(pts), atol=1e-12)


# ---------------------------------------------------------------------------- routes
def _door_map():
    """A 10 m x 6 m room split by a wall at x = 5 with a 1.2 m door at y in [2.4, 3.6]."""
    wall_low = [(4.9, 0.0), (5.1, 0.0), (5.1, 2.4), (4.9, 2.4)]
    wall_high = [(4.9, 3.6), (5.1, 3.6), (5.1, 6.0), (4.9, 6.0)]
    return OccupancyGrid.from_polygons([wall_low, wall_high], 0.05, (0.0, 0.0, 10.0, 6.0))


def test_route_goes_through_the_door_and_keeps_its_clearance_against_the_grid():
    grid = _door_map()
    route = plan_route(grid, (1.0, 1.0), (9.0, 1.0), clearance=0.35)
    np.testing.assert_allclose(route[0], [1.0, 1.0])
    np.testing.assert_allclose(route[-1], [9.0, 1.0])
    dense = np.vstack(
        [
            a + t * (b - a)
            for a, b in itertools.pairwise(route)
            for t in np.linspace(0, 1, 60)[:, None]
        ]
    )
    crossing = dense[np.abs(dense[:, 0] - 5.0) < 0.05]
    assert crossing.size and np.all((crossing[:, 1] > 2.4) & (crossing[:, 1] < 3.6))
    # independent of the field: distance to every occupied cell square (and the map's edge)
    clearance = _dist_to_squares(dense, grid, grid.occupied_mask())
    assert clearance.min() >= 0.35 - SignedDistanceField.from_grid(grid).error_bound
    # shortcuts leave a handful of vertices, and the route is near the shortest one
    assert len(route) <= 6
    length = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
    assert length < 1.05 * (2 * np.hypot(4.0, 1.95))


def test_no_route_when_the_door_is_narrower_than_the_robot():
    grid = _door_map()
    with pytest.raises(NoRouteError, match="no route"):
        plan_route(grid, (1.0, 1.0), (9.0, 1.0), clearance=0.7)
    with pytest.raises(NoRouteError, match="start"):
        plan_route(grid, (5.0, 1.0), (9.0, 1.0), clearance=0.3)


def test_a_start_next_to_a_wall_escapes_to_the_nearest_free_cell_and_the_rest_keeps_clearance():
    grid = _door_map()
    sdf = SignedDistanceField.from_grid(grid)
    start = np.array([4.6, 1.0])  # 0.3 m from the wall's face: inside the 0.4 m clearance
    assert 0.0 <= float(sdf.values(start)) < 0.4
    with pytest.raises(NoRouteError, match="start"):
        plan_route(sdf, start, (9.0, 1.0), clearance=0.4)
    route = plan_route(sdf, start, (9.0, 1.0), clearance=0.4, start_escape=0.5)
    np.testing.assert_allclose(route[0], start)
    np.testing.assert_allclose(route[-1], [9.0, 1.0])
    # the first vertex after the start is the nearest cell centre that keeps the clearance
    free = sdf.values_grid >= 0.4
    ii, jj = np.nonzero(free)
    c, s_ = np.cos(sdf.origin[2]), np.sin(sdf.origin[2])
    u, v = (jj + 0.5) * sdf.resolution, (ii + 0.5) * sdf.resolution
    centres = np.stack([sdf.origin[0] + c * u - s_ * v, sdf.origin[1] + s_ * u + c * v], axis=1)
    nearest = np.linalg.norm(centres - start, axis=1).min()
    assert np.linalg.norm(route[1] - start) == pytest.approx(nearest, abs=1e-9)
    # past that first segment the route keeps the clearance, checked on the grid's squares
    dense = np.vstack(
        [
            a + t * (b - a)
            for a, b in itertools.pairwise(route[1:])
            for t in np.linspace(0, 1, 60)[:, None]
        ]
    )
    assert _dist_to_squares(dense, grid, grid.occupied_mask()).min() >= 0.4 - sdf.error_bound
    # too far from any free cell, or inside the obstacle: no route, as without the option
    with pytest.raises(NoRouteError, match="start"):
        plan_route(sdf, start, (9.0, 1.0), clearance=0.4, start_escape=0.05)
    with pytest.raises(NoRouteError, match="start"):
        plan_route(sdf, (5.0, 1.0), (9.0, 1.0), clearance=0.4, start_escape=1.0)


def test_path_reference_progress_is_monotone_and_stages_advance_at_the_speed():
    # a U-shaped corridor: the two legs pass within 1 m of each other
    path = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 1.0], [0.0, 1.0]])
    ref = PathReference(path, search_window=2.0)
    stages, carrot = ref.stage_reference((0.2, 0.1), speed=1.0, dt=0.1, horizon=10, lookahead=0.5)
    assert ref.progress == pytest.approx(0.2)
    np.testing.assert_allclose(stages[:, 0], 0.2 + 0.1 * np.arange(1, 11))
    np.testing.assert_allclose(carrot, [1.7, 0.0])
    # walking along the first leg: progress follows; the second leg, 1 m away, never captures it
    for x in np.linspace(0.5, 4.5, 9):
        ref.project((x, 0.45))
        assert ref.progress == pytest.approx(x)
    ref.project((5.0, 0.5))
    assert ref.progress == pytest.approx(5.5)
    ref.project((4.0, 0.9))  # on the way back along the second leg
    assert ref.progress == pytest.approx(5.0 + 1.0 + 1.0)
    ref.project((1.0, 1.0))  # a jump beyond the search window stops at its edge
    assert ref.progress == pytest.approx(7.0 + 2.0)
    end, c = ref.stage_reference((0.1, 1.0), speed=1.0, dt=0.5, horizon=4)
    np.testing.assert_allclose(end[-1], [0.0, 1.0])
    np.testing.assert_allclose(c, [0.0, 1.0])
