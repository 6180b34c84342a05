"""The obstacle cells of a map as points with a spatial index: exact clearance, nearest cells.

:class:`ObstacleCells` keeps the centres of the *boundary* obstacle cells of a
:class:`~sqpnav.maps.SignedDistanceField` (obstacle cells with a free
4-neighbour; the field is negative exactly on the obstacle cells, the ring of
unknown cells around the map included) in a :class:`scipy.spatial.cKDTree`,
built once per map. Outside the obstacles the nearest occupied cell *square*
is always a boundary cell's, so:

* :meth:`ObstacleCells.clearance` is the exact Euclidean distance [m] from a
  point to the union of the occupied cell squares (the distance field's value,
  negative, inside them);
* :meth:`ObstacleCells.nearest` gives the nearest boundary cells of a point,
  which the static-obstacle term (:mod:`sqpnav.terms.static_obstacles`) turns
  into half-spaces.

The tree replaces a per-step crop of the map: a query touches only the cells
near the query points, whatever the map's size.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from sqpnav.maps.grid import OccupancyGrid
from sqpnav.maps.sdf import SignedDistanceField

__all__ = ["ObstacleCells"]

#: nearest cell centres examined per point by :meth:`ObstacleCells.clearance`; the nearest
#: square's centre lies within ``‖p − c_1‖ + (√2 − 1)·res/2`` of the point (c_1 the nearest
#: centre), a shell that holds at most a few cell centres
_CLEARANCE_CANDIDATES = 4
#: clearance reported where there is no obstacle cell at all [m]
FAR = 1e6


class ObstacleCells:
    """Boundary obstacle cells of a map, indexed for nearest-cell queries.

    Parameters
    ----------
    field : SignedDistanceField or OccupancyGrid
        The map (a grid is turned into its field with
        :meth:`SignedDistanceField.from_grid`, unknown cells as obstacles).

    Attributes
    ----------
    field : SignedDistanceField
    points : ndarray, shape (P, 2)
        World coordinates [m] of the boundary cells' centres (read-only).
    half_size : float
        Half the cell side [m].
    axes : ndarray, shape (2, 2)
        The grid's unit axes ``e_u``, ``e_v`` in the world frame (rows).
    """

    def __init__(self, field: SignedDistanceField | OccupancyGrid) -> None:
        if isinstance(field, OccupancyGrid):
            field = SignedDistanceField.from_grid(field)
        if not isinstance(field, SignedDistanceField):
            raise TypeError(
                "field must be a SignedDistanceField or an OccupancyGrid, "
                f"got {type(field).__name__}"
            )
        self.field = field
        occ = field.values_grid < 0.0
        self._occupied = occ
        free = ~occ
        touches_free = np.zeros_like(occ)
        touches_free[1:, :] |= free[:-1, :]
        touches_free[:-1, :] |= free[1:, :]
        touches_free[:, 1:] |= free[:, :-1]
        touches_free[:, :-1] |= free[:, 1:]
        ii, jj = np.nonzero(occ & touches_free)
        res = field.resolution
        c, s = np.cos(field.origin[2]), np.sin(field.origin[2])
        self.axes = np.array([[c, s], [-s, c]])
        uv = np.column_stack([(jj + 0.5) * res, (ii + 0.5) * res])
        pts = field.origin[:2] + uv @ self.axes
        pts.setflags(write=False)
        self.axes.setflags(write=False)
        self.points: NDArray[np.float64] = pts
        #: :attr:`points` and one far point at index ``count`` (absent neighbours' index)
        self.padded_points = np.vstack([pts, np.full((1, 2), FAR)])
        self.padded_points.setflags(write=False)
        self.half_size = 0.5 * res
        self._aligned = bool(field.origin[2] == 0.0)
        self._tree = cKDTree(pts) if pts.shape[0] else None

    @property
    def count(self) -> int:
        """Number of boundary cells ``P``."""
        return int(self.points.shape[0])

    def support(self, normals: NDArray[np.float64]) -> NDArray[np.float64]:
        """``h·(|nᵀe_u| + |nᵀe_v|)`` (...,): how far a cell square reaches along ``normals``.

        ``normals`` (..., 2) are unit vectors.
        """
        a = normals if self._aligned else normals @ self.axes.T
        return np.asarray(self.half_size * np.abs(a).sum(axis=-1))

    def nearest(
        self, points: ArrayLike, k: int, radius: float
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The ``k`` nearest boundary cells within ``radius`` [m] of each point (..., 2).

        Returns distances (..., k) [m] to the cell centres (``inf`` where fewer
        cells are that near) and indices (..., k) into :attr:`points` (``count``
        where absent).
        """
        p = np.asarray(points, dtype=np.float64)
        lead = p.shape[:-1]
        if self._tree is None:
            return np.full((*lead, k), np.inf), np.full((*lead, k), 0, dtype=np.int64)
        d, i = self._tree.query(p.reshape(-1, 2), k=k, distance_upper_bound=radius)
        return (
            np.asarray(d, dtype=np.float64).reshape(*lead, k),
            np.asarray(i, dtype=np.int64).reshape(*lead, k),
        )

    def clearance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Distance (...,) [m] from points (..., 2) to the nearest occupied cell square.

        Exact outside the obstacles; inside an occupied square it is the distance
        field's (negative) value, so that it keeps pointing out of the obstacle.
        :data:`FAR` when the map has no obstacle cell.
        """
        p = np.asarray(points, dtype=np.float64)
        lead = p.shape[:-1]
        if self._tree is None:
            return np.full(lead, FAR)
        flat = p.reshape(-1, 2)
        k = min(_CLEARANCE_CANDIDATES, self.count)
        _, idx = self._tree.query(flat, k=k)
        rel = flat[:, None, :] - self.points[np.reshape(idx, (-1, k))]  # (n, k, 2)
        if not self._aligned:
            rel = rel @ self.axes.T  # grid-frame offsets
        gap = np.abs(rel)
        gap -= self.half_size
        np.maximum(gap, 0.0, out=gap)
        dist = np.sqrt(np.einsum("nkd,nkd->nk", gap, gap).min(axis=1))
        inside = self.occupied(flat)
        if np.any(inside):
            dist = np.where(inside, np.minimum(self.field.values(flat), 0.0), dist)
        return np.asarray(dist.reshape(lead))

    def occupied(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether points (..., 2) lie in an obstacle cell (off the lattice counts as one)."""
        p = np.asarray(points, dtype=np.float64)
        uv = p - self.field.origin[:2]
        if not self._aligned:
            uv = uv @ self.axes.T
        ij = np.floor(uv / self.field.resolution).astype(np.int64)
        h, w = self._occupied.shape
        j, i = ij[..., 0], ij[..., 1]
        on = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        return np.where(on, self._occupied[np.clip(i, 0, h - 1), np.clip(j, 0, w - 1)], True)
