"""Euclidean signed distance field of an occupancy grid, with bilinear values and gradients.

The field is computed once per map with :func:`scipy.ndimage.distance_transform_edt`
at the cell centres (positive in free space, negative inside obstacles) and
shifted by half a cell so that it crosses zero on the boundary between a free
and an occupied cell:

* free cell ``c``: ``d(c) = min_{o occupied} ‖c − o‖ − res/2``;
* occupied cell ``c``: ``d(c) = −(min_{f free} ‖c − f‖ − res/2)``.

Between cell centres the field is interpolated bilinearly (so it is continuous
and its gradient exists almost everywhere; the gradient returned on a cell
edge is the one of the cell the point rounds into). With
``unknown_is_occupied`` (the default) unknown cells are obstacles and the map
is surrounded by a ring of obstacle cells, so the robot never plans off the
map; points beyond the ring get the ring's value minus their distance to it
(still 1-Lipschitz, still negative).

Accuracy: the true distance from a point to the nearest occupied *cell square*
differs from the field by at most ``res/√2`` (the half-diagonal of a cell) at
the cell centres, plus the interpolation error between them; a planner term
built on the field inflates its margin by :attr:`SignedDistanceField.error_bound`
to stay conservative, and its tests check clearance against the grid itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sqpnav._validation import as_array, positive
from sqpnav.maps.grid import OccupancyGrid

__all__ = ["SignedDistanceField"]


@dataclass(frozen=True)
class SignedDistanceField:
    """Signed distance [m] to the obstacles of a grid, sampled at cell centres.

    Build it with :meth:`from_grid`; evaluate with :meth:`values` and
    :meth:`gradients`; take a local window with :meth:`crop`.

    Attributes
    ----------
    values_grid : (height, width) array
        Field at the cell centres [m] (row 0 at the bottom), read-only.
    resolution : float
        Cell side [m].
    origin : (3,) array
        Pose ``(x, y, yaw)`` of the corner of cell (0, 0) in the world frame.
    """

    values_grid: NDArray[np.float64]
    resolution: float
    origin: NDArray[np.float64]

    @property
    def error_bound(self) -> float:
        """Largest gap [m] between the field and the distance to the occupied cells (res/√2)."""
        return float(self.resolution / np.sqrt(2.0))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_grid(
        cls,
        grid: OccupancyGrid,
        *,
        threshold: int = 50,
        unknown_is_occupied: bool = True,
    ) -> SignedDistanceField:
        """The field of ``grid``'s obstacle cells (see :meth:`OccupancyGrid.occupied_mask`)."""
        occ = grid.occupied_mask(threshold=threshold, unknown_is_occupied=unknown_is_occupied)
        res = grid.resolution
        origin = np.array(grid.origin, dtype=np.float64)
        if unknown_is_occupied:  # the unknown world around the map is an obstacle too
            occ = np.pad(occ, 1, constant_values=True)
            c, s = np.cos(origin[2]), np.sin(origin[2])
            origin[:2] -= res * np.array([c - s, s + c])  # corner of the new cell (-1, -1)
        far = float(np.hypot(*occ.shape) * res)
        if not occ.any():
            vals = np.full(occ.shape, far)
        elif occ.all():
            vals = np.full(occ.shape, -far)
        else:
            out = ndimage.distance_transform_edt(~occ) * res  # free: to the nearest obstacle
            inside = ndimage.distance_transform_edt(occ) * res  # obstacle: to the nearest free
            vals = np.where(occ, -(inside - 0.5 * res), out - 0.5 * res)
        vals = np.asarray(vals, dtype=np.float64)
        vals.setflags(write=False)
        origin.setflags(write=False)
        return cls(values_grid=vals, resolution=res, origin=origin)

    def crop(self, center: ArrayLike, half_size: float) -> SignedDistanceField:
        """The part of the field within ``half_size`` [m] (plus a cell) of ``center`` (2,) [m].

        The values are shared with this field (no recomputation); evaluation
        inside the window gives the same numbers as on the whole field.
        """
        ctr = as_array("center", center, (2,))
        half = positive("half_size", half_size)
        uv = self._to_index(ctr[None])[0]  # (col, row) in cell-centre units
        pad = half / self.resolution + 1.0
        h, w = self.values_grid.shape
        j0, j1 = (
            int(np.clip(np.floor(uv[0] - pad), 0, w - 1)),
            int(np.clip(np.ceil(uv[0] + pad), 0, w - 1)),
        )
        i0, i1 = (
            int(np.clip(np.floor(uv[1] - pad), 0, h - 1)),
            int(np.clip(np.ceil(uv[1] + pad), 0, h - 1)),
        )
        sub = self.values_grid[i0 : i1 + 1, j0 : j1 + 1]
        c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
        shift = self.resolution * np.array([c * j0 - s * i0, s * j0 + c * i0])
        origin = np.array([self.origin[0] + shift[0], self.origin[1] + shift[1], self.origin[2]])
        origin.setflags(write=False)
        return SignedDistanceField(values_grid=sub, resolution=self.resolution, origin=origin)

    # ------------------------------------------------------------------ evaluation
    def _to_index(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Continuous (column, row) coordinates in cell-centre units of world points (..., 2)."""
        c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
        d = p - self.origin[:2]
        u = d[..., 0] * c + d[..., 1] * s
        v = -d[..., 0] * s + d[..., 1] * c
        return np.stack([u / self.resolution - 0.5, v / self.resolution - 0.5], axis=-1)

    def evaluate(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Field values (...,) [m] and world-frame gradients (..., 2) at world points (..., 2) [m].

        Bilinear on the cell-centre lattice; points beyond the lattice get the
        value at the nearest lattice point minus their distance to it, and the
        gradient of that distance (pointing back towards the map).
        """
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"points must have shape (..., 2), got {p.shape}")
        h, w = self.values_grid.shape
        q = self._to_index(p)
        qc = np.stack([np.clip(q[..., 0], 0, w - 1), np.clip(q[..., 1], 0, h - 1)], axis=-1)
        j0 = np.clip(np.floor(qc[..., 0]).astype(np.int64), 0, max(w - 2, 0))
        i0 = np.clip(np.floor(qc[..., 1]).astype(np.int64), 0, max(h - 2, 0))
        j1 = np.minimum(j0 + 1, w - 1)
        i1 = np.minimum(i0 + 1, h - 1)
        tx = qc[..., 0] - j0
        ty = qc[..., 1] - i0
        V = self.values_grid
        v00, v01, v10, v11 = V[i0, j0], V[i0, j1], V[i1, j0], V[i1, j1]
        val = (1 - ty) * ((1 - tx) * v00 + tx * v01) + ty * ((1 - tx) * v10 + tx * v11)
        gu = ((1 - ty) * (v01 - v00) + ty * (v11 - v10)) / self.resolution
        gv = ((1 - tx) * (v10 - v00) + tx * (v11 - v01)) / self.resolution
        if w == 1:
            gu = np.zeros_like(gu)
        if h == 1:
            gv = np.zeros_like(gv)
        # outside the lattice: subtract the distance to the clamped point
        off = (q - qc) * self.resolution  # grid-frame offset (u, v) [m]
        dist = np.hypot(off[..., 0], off[..., 1])
        outside = dist > 0
        if np.any(outside):
            val = val - dist
            with np.errstate(invalid="ignore", divide="ignore"):
                du = np.where(outside, -off[..., 0] / np.where(outside, dist, 1.0), 0.0)
                dv = np.where(outside, -off[..., 1] / np.where(outside, dist, 1.0), 0.0)
            gu = np.where(outside, du, gu)
            gv = np.where(outside, dv, gv)
        c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
        grad = np.stack([c * gu - s * gv, s * gu + c * gv], axis=-1)
        return np.asarray(val, dtype=np.float64), grad

    def values(self, points: ArrayLike) -> NDArray[np.float64]:
        """Field values (...,) [m] at world points (..., 2) [m] (see :meth:`evaluate`)."""
        return self.evaluate(points)[0]

    def gradients(self, points: ArrayLike) -> NDArray[np.float64]:
        """World-frame gradients (..., 2) at world points (..., 2) [m] (see :meth:`evaluate`)."""
        return self.evaluate(points)[1]
