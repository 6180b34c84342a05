"""Occupancy grids: cells, resolution, origin and frame (the ROS ``nav_msgs/OccupancyGrid`` layout).

Cell values follow ``nav_msgs/OccupancyGrid``: 0 free, 100 occupied, −1
unknown (values in between are occupancy probabilities in percent). The array
is stored row-major with row 0 at the *bottom* of the map: cell ``(i, j)``
(row ``i``, column ``j``) covers ``[j·res, (j+1)·res] × [i·res, (i+1)·res]`` in
the grid frame, whose origin is the pose ``(x, y, yaw)`` of the corner of cell
``(0, 0)`` in the world frame (ROS's ``info.origin``). Map images are stored
the other way up (their first row is the top of the map); the loaders in
:mod:`sqpnav.maps.map_server` flip them.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav._validation import as_array, finite, positive
from sqpnav.errors import InputError

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "OccupancyGrid"]

#: cell value of a free cell
FREE = 0
#: cell value of an occupied cell
OCCUPIED = 100
#: cell value of an unknown cell
UNKNOWN = -1

#: largest grid accepted, in cells (a 100 km² map at 5 cm is 4e10 cells; this bounds memory)
_MAX_CELLS = 200_000_000


@dataclass(frozen=True)
class OccupancyGrid:
    """A 2-D occupancy grid in a world frame.

    Parameters
    ----------
    data : (height, width) array of int
        Cell values: 0 free, 100 occupied, −1 unknown, 1..99 occupancy [%].
        Row 0 is the bottom row (smallest grid-frame y). Copied, read-only.
    resolution : float
        Cell side [m/cell], > 0.
    origin : (3,) array
        Pose ``(x [m], y [m], yaw [rad])`` of the outer corner of cell (0, 0)
        in the world frame.
    frame_id : str
        Name of the world frame (``"map"``).

    Attributes
    ----------
    height, width : int
        ``H`` and ``W``.
    """

    data: NDArray[np.int8]
    resolution: float
    origin: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    frame_id: str = "map"

    def __post_init__(self) -> None:
        raw = np.asarray(self.data)
        if raw.ndim != 2 or raw.shape[0] < 1 or raw.shape[1] < 1:
            raise InputError(f"data must be a non-empty 2-D array, got shape {raw.shape}")
        if raw.size > _MAX_CELLS:
            raise InputError(f"data has {raw.size} cells, more than the limit {_MAX_CELLS}")
        if raw.dtype.kind not in "iu" and raw.dtype.kind != "b":
            raise InputError(f"data must hold integers (-1, 0..100), got dtype {raw.dtype}")
        vals = raw.astype(np.int64)
        bad = (vals < -1) | (vals > 100)
        if bad.any():
            i, j = (int(k) for k in np.argwhere(bad)[0])
            raise InputError(f"data[{i}, {j}] must be -1 (unknown) or in 0..100, got {vals[i, j]}")
        data = vals.astype(np.int8)
        data.setflags(write=False)
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "resolution", positive("resolution", self.resolution))
        origin = as_array("origin", self.origin, (3,))
        origin.setflags(write=False)
        object.__setattr__(self, "origin", origin)
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise InputError(f"frame_id must be a non-empty string, got {self.frame_id!r}")

    # ------------------------------------------------------------------ shape and frames
    @property
    def height(self) -> int:
        """Number of rows ``H``."""
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        """Number of columns ``W``."""
        return int(self.data.shape[1])

    def _rotation(self) -> NDArray[np.float64]:
        c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
        return np.array([[c, -s], [s, c]])

    def world_to_grid(self, points: ArrayLike) -> NDArray[np.float64]:
        """Grid-frame coordinates ``(u, v)`` [m] of world points ``(..., 2)`` [m]."""
        p = np.asarray(points, dtype=np.float64)
        return (p - self.origin[:2]) @ self._rotation()

    def grid_to_world(self, points: ArrayLike) -> NDArray[np.float64]:
        """World coordinates [m] of grid-frame points ``(..., 2)`` [m]."""
        q = np.asarray(points, dtype=np.float64)
        return q @ self._rotation().T + self.origin[:2]

    def world_to_cell(self, points: ArrayLike) -> NDArray[np.int64]:
        """Cell indices ``(..., 2)`` as ``(row, column)`` of world points ``(..., 2)`` [m].

        Points outside the grid get indices outside ``[0, H) × [0, W)``;
        :meth:`contains` tells which are inside.
        """
        uv = self.world_to_grid(points) / self.resolution
        return np.floor(uv[..., ::-1]).astype(np.int64)

    def cell_centers(self) -> NDArray[np.float64]:
        """World coordinates (H, W, 2) [m] of every cell's centre."""
        i, j = np.meshgrid(np.arange(self.height), np.arange(self.width), indexing="ij")
        uv = np.stack([(j + 0.5) * self.resolution, (i + 0.5) * self.resolution], axis=-1)
        return self.grid_to_world(uv)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether each world point ``(..., 2)`` lies on the grid."""
        ij = self.world_to_cell(points)
        return (
            (ij[..., 0] >= 0)
            & (ij[..., 0] < self.height)
            & (ij[..., 1] >= 0)
            & (ij[..., 1] < self.width)
        )

    # ------------------------------------------------------------------ occupancy
    def occupied_mask(
        self, *, threshold: int = 50, unknown_is_occupied: bool = True
    ) -> NDArray[np.bool_]:
        """(H, W) boolean mask of the cells treated as obstacles.

        A cell is an obstacle when its value is ≥ ``threshold`` [%], and, when
        ``unknown_is_occupied`` (the safe default for a planner), when it is unknown.
        """
        mask = self.data >= threshold
        if unknown_is_occupied:
            mask = mask | (self.data == UNKNOWN)
        return np.asarray(mask)

    def is_occupied(
        self, points: ArrayLike, *, threshold: int = 50, unknown_is_occupied: bool = True
    ) -> NDArray[np.bool_]:
        """Whether each world point ``(..., 2)`` lies in an obstacle cell.

        Points off the grid count as occupied when ``unknown_is_occupied``
        (nothing is known there), as free otherwise.
        """
        mask = self.occupied_mask(threshold=threshold, unknown_is_occupied=unknown_is_occupied)
        ij = self.world_to_cell(points)
        inside = self.contains(points)
        out = np.full(inside.shape, bool(unknown_is_occupied))
        out[inside] = mask[ij[..., 0][inside], ij[..., 1][inside]]
        return out

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mask(
        cls,
        occupied: ArrayLike,
        resolution: float,
        origin: Sequence[float] = (0.0, 0.0, 0.0),
        frame_id: str = "map",
    ) -> OccupancyGrid:
        """A grid from a boolean (H, W) mask (row 0 at the bottom): True → 100, False → 0."""
        mask = np.asarray(occupied)
        if mask.dtype != np.bool_:
            raise InputError(f"occupied must be a boolean array, got dtype {mask.dtype}")
        data = np.where(mask, OCCUPIED, FREE).astype(np.int8)
        return cls(data=data, resolution=resolution, origin=np.asarray(origin), frame_id=frame_id)

    @classmethod
    def from_polygons(
        cls,
        polygons: Sequence[ArrayLike],
        resolution: float,
        bounds: Sequence[float],
        frame_id: str = "map",
    ) -> OccupancyGrid:
        """Rasterize polygons (each (K, 2) vertices [m], world frame) into an axis-aligned grid.

        ``bounds = (x_min, y_min, x_max, y_max)`` [m] is the mapped area; the
        grid's origin is ``(x_min, y_min, 0)``. A cell is occupied when its
        centre lies inside any polygon (even-odd rule) or when a polygon edge
        passes through the cell (so thin walls are never lost between cell
        centres).
        """
        res = positive("resolution", resolution)
        if len(bounds) != 4:
            raise InputError(f"bounds must be (x_min, y_min, x_max, y_max), got {bounds!r}")
        x0, y0, x1, y1 = (finite(f"bounds[{k}]", b) for k, b in enumerate(bounds))
        if not (x1 > x0 and y1 > y0):
            raise InputError(f"bounds must have x_max > x_min and y_max > y_min, got {bounds!r}")
        w = int(np.ceil((x1 - x0) / res - 1e-9))
        h = int(np.ceil((y1 - y0) / res - 1e-9))
        if w * h > _MAX_CELLS:
            raise InputError(f"bounds at resolution {res} give {w * h} cells (limit {_MAX_CELLS})")
        xc = x0 + (np.arange(w) + 0.5) * res
        yc = y0 + (np.arange(h) + 0.5) * res
        X, Y = np.meshgrid(xc, yc)  # (H, W), row 0 at y0
        occ = np.zeros((h, w), dtype=bool)
        for k, poly in enumerate(polygons):
            v = as_array(f"polygons[{k}]", poly, (None, 2))
            if len(v) < 2:
                raise InputError(f"polygons[{k}] needs at least 2 vertices, got {len(v)}")
            if len(v) >= 3:
                occ |= _inside_even_odd(X, Y, v)
            closed = np.vstack([v, v[:1]]) if len(v) >= 3 else v
            for a, b in itertools.pairwise(closed):
                occ |= _segment_cells(a, b, x0, y0, res, h, w)
        return cls.from_mask(occ, res, (x0, y0, 0.0), frame_id)


def _inside_even_odd(
    X: NDArray[np.float64], Y: NDArray[np.float64], v: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Even-odd point-in-polygon test of every (X, Y) against the polygon ``v`` (K, 2)."""
    inside = np.zeros(X.shape, dtype=bool)
    xa, ya = v[:, 0], v[:, 1]
    xb, yb = np.roll(xa, -1), np.roll(ya, -1)
    for k in range(len(v)):
        crosses = (ya[k] > Y) != (yb[k] > Y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = xa[k] + (Y - ya[k]) * (xb[k] - xa[k]) / (yb[k] - ya[k])
        inside ^= crosses & (X < x_at)
    return inside


def _segment_cells(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    x0: float,
    y0: float,
    res: float,
    h: int,
    w: int,
) -> NDArray[np.bool_]:
    """(h, w) mask of the cells a segment a→b passes through (dense sampling at res/4)."""
    out = np.zeros((h, w), dtype=bool)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.25 * res))) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    p = a + t * (b - a)
    j = np.floor((p[:, 0] - x0) / res).astype(np.int64)
    i = np.floor((p[:, 1] - y0) / res).astype(np.int64)
    ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    out[i[ok], j[ok]] = True
    return out
