"""The exact clearance to a map's obstacle cells, compiled: a bucket search instead of a k-d tree.

:meth:`ObstacleCells.clearance <sqpnav.maps.ObstacleCells.clearance>` is the
distance from a point to the union of the occupied cell squares. Its numpy
reference asks a :class:`scipy.spatial.cKDTree` for the nearest cell centres
(about 2–3 µs per point for points a metre from a wall). :func:`clearance_into`
finds the nearest *square* directly: the boundary cells are sorted into square
buckets of ``side × side`` cells; a point's search visits the buckets in rings of
growing Chebyshev distance around the point's bucket and stops when the best
distance found is no larger than the distance from the point to the edge of the
block of buckets visited (every square of an unvisited bucket lies beyond that
edge, since a bucket holds whole cells). The result is the exact minimum over
all boundary cells, computed with the reference's arithmetic (offsets in the
world frame, turned into the grid frame when the map is rotated), so the two
agree to the last bits wherever the reference's candidates hold the nearest
square (``tests/test_kernels.py``).
"""

from __future__ import annotations

import math

import numpy as np

from sqpnav.kernels import jit

__all__ = [
    "bucket_cells",
    "clearance_into",
    "nearest_into",
    "occupied_into",
    "sector_rows_into",
    "warm_up_cells",
]


def bucket_cells(
    rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], side: int
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Sort boundary cells into buckets of ``side × side`` lattice cells (CSR layout).

    Parameters
    ----------
    rows, cols : ndarray, shape (P,)
        Lattice indices ``i`` (along ``e_v``) and ``j`` (along ``e_u``) of the cells.
    shape : (int, int)
        The lattice ``(height, width)`` in cells.
    side : int
        Bucket side in cells, ≥ 1.

    Returns
    -------
    order : ndarray of int64, shape (P,)
        The cells' indices sorted by bucket (stable).
    starts : ndarray of int64, shape (BH·BW + 1,)
        ``order[starts[b]:starts[b + 1]]`` are the cells of bucket ``b = bi·BW + bj``.
    BH, BW : int
        Buckets along ``i`` and ``j``.
    """
    BH = max(1, -(-int(shape[0]) // side))
    BW = max(1, -(-int(shape[1]) // side))
    bucket = (np.asarray(rows, dtype=np.int64) // side) * BW + np.asarray(cols, np.int64) // side
    order = np.argsort(bucket, kind="stable").astype(np.int64)
    counts = np.bincount(bucket, minlength=BH * BW)
    starts = np.zeros(BH * BW + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    return order, starts, BH, BW


@jit
def _grid_frame(
    px: float, py: float, origin: np.ndarray, axes: np.ndarray, aligned: bool
) -> tuple[float, float]:
    """Grid-frame coordinates ``(u, v)`` [m] of the world point ``(px, py)``."""
    ux = px - origin[0]
    uy = py - origin[1]
    if aligned:
        return ux, uy
    return ux * axes[0, 0] + uy * axes[0, 1], ux * axes[1, 0] + uy * axes[1, 1]


@jit
def _ring(bi: int, bj: int, r: int, BH: int, BW: int, out: np.ndarray) -> int:
    """Buckets at Chebyshev distance ``r`` from ``(bi, bj)``, written to ``out``; how many."""
    i0, i1, j0, j1 = bi - r, bi + r, bj - r, bj + r
    n = 0
    for qi in range(max(i0, 0), min(i1, BH - 1) + 1):
        step = 1 if (qi == i0 or qi == i1) else (j1 - j0)
        qj = j0
        while qj <= j1:
            if 0 <= qj < BW:
                out[n] = qi * BW + qj
                n += 1
            qj += step
    return n


@jit
def _unvisited(
    gu: float, gv: float, bi: int, bj: int, r: int, BH: int, BW: int, size: float
) -> float:
    """How near [m] a square of a bucket beyond ring ``r`` can come (``inf``: none is left).

    Every unvisited bucket lies outside the block of rings ``0..r`` (a bucket holds
    whole cells), less a rounding allowance for ``gu``, ``gv`` against the offsets.
    """
    i0, i1, j0, j1 = bi - r, bi + r, bj - r, bj + r
    lo_u = gu - j0 * size if j0 > 0 else math.inf
    hi_u = (j1 + 1) * size - gu if j1 < BW - 1 else math.inf
    lo_v = gv - i0 * size if i0 > 0 else math.inf
    hi_v = (i1 + 1) * size - gv if i1 < BH - 1 else math.inf
    bound = min(min(lo_u, hi_u), min(lo_v, hi_v))
    if bound == math.inf:
        return bound
    return bound - 1e-9 * (1.0 + abs(bound))


@jit
def _bucket_of(g: float, size: float, count: int) -> int:
    """The bucket index along one axis of grid coordinate ``g`` [m], clamped to ``0..count-1``."""
    return min(max(math.floor(g / size), 0), count - 1)


@jit
def clearance_into(
    points: np.ndarray,
    centres: np.ndarray,
    order: np.ndarray,
    starts: np.ndarray,
    BH: int,
    BW: int,
    bucket_size: float,
    origin: np.ndarray,
    axes: np.ndarray,
    aligned: bool,
    resolution: float,
    half_size: float,
    occupied: np.ndarray,
    far: float,
    out: np.ndarray,
    inside: np.ndarray,
) -> None:
    """Distance (n,) [m] from points (n, 2) to the nearest boundary cell square; and insideness.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        World coordinates [m].
    centres : ndarray, shape (P, 2)
        The boundary cells' centres, world [m].
    order, starts, BH, BW
        The buckets of :func:`bucket_cells`.
    bucket_size : float
        Bucket side [m] (``side × resolution``).
    origin : ndarray, shape (3,)
        The map's origin ``(x, y, yaw)``.
    axes : ndarray, shape (2, 2)
        The grid's unit axes ``e_u``, ``e_v`` (rows).
    aligned : bool
        Whether the map's yaw is 0 (offsets need no rotation).
    resolution, half_size : float
        Cell side and half of it [m].
    occupied : ndarray of bool
        The lattice's obstacle cells, shape (rows, columns).
    far : float
        Written where there is no cell at all.
    out : ndarray, shape (n,)
        Receives the distances (for points in an obstacle cell: the distance to the
        nearest boundary square, which the caller replaces).
    inside : ndarray of bool, shape (n,)
        Receives whether each point lies in an occupied cell or off the lattice
        (:meth:`ObstacleCells.occupied <sqpnav.maps.ObstacleCells.occupied>`).
    """
    height, width = occupied.shape
    n = points.shape[0]
    P = order.shape[0]
    ring = np.empty(8 * max(BH, BW) + 1, dtype=np.int64)
    for a in range(n):
        px = points[a, 0]
        py = points[a, 1]
        gu, gv = _grid_frame(px, py, origin, axes, aligned)
        j = math.floor(gu / resolution)
        i = math.floor(gv / resolution)
        inside[a] = not (0 <= i < height and 0 <= j < width) or occupied[i, j]
        if P == 0:
            out[a] = far
            continue
        bj = _bucket_of(gu, bucket_size, BW)
        bi = _bucket_of(gv, bucket_size, BH)
        best = math.inf
        for r in range(max(BH, BW) + 1):
            for q in range(_ring(bi, bj, r, BH, BW, ring)):
                b = ring[q]
                for t in range(starts[b], starts[b + 1]):
                    c = order[t]
                    rx = px - centres[c, 0]
                    ry = py - centres[c, 1]
                    if not aligned:
                        ru = rx * axes[0, 0] + ry * axes[0, 1]
                        rv = rx * axes[1, 0] + ry * axes[1, 1]
                    else:
                        ru = rx
                        rv = ry
                    du = max(abs(ru) - half_size, 0.0)
                    dv = max(abs(rv) - half_size, 0.0)
                    d2 = du * du + dv * dv
                    if d2 < best:
                        best = d2
            bound = _unvisited(gu, gv, bi, bj, r, BH, BW, bucket_size)
            if bound == math.inf or (bound > 0.0 and best <= bound * bound):
                break
        out[a] = math.sqrt(best)


@jit
def sector_rows_into(
    positions: np.ndarray,
    dist: np.ndarray,
    idx: np.ndarray,
    padded_points: np.ndarray,
    count: int,
    K: int,
    axes: np.ndarray,
    aligned: bool,
    half_size: float,
    clearance: float,
    normals: np.ndarray,
    rhs: np.ndarray,
) -> None:
    """The static term's half-spaces from the nearest cells of each nominal (the term's numpy rule).

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Nominal positions [m].
    dist, idx : ndarray, shape (N, kk)
        The k-d tree's nearest cells of each position, sorted by distance:
        distances to the centres [m] (``inf`` absent) and indices (``count`` absent).
    padded_points : ndarray, shape (count + 1, 2)
        Cell centres and the far point of the absent index.
    count : int
        Number of cells.
    K : int
        Rows (direction sectors) per stage.
    axes, aligned, half_size
        The grid's axes, whether its yaw is 0, and half a cell side [m].
    clearance : float
        The term's ``r`` [m].
    normals : ndarray, shape (N, K, 2)
        Receives the unit normals (zero for an inactive row).
    rhs : ndarray, shape (N, K)
        Receives the right-hand sides (zero for an inactive row).

    Notes
    -----
    Per stage and sector ``s`` (``K > 1``): the first candidate whose direction
    from the nominal falls in ``[−π + 2πs/K, −π + 2π(s+1)/K)``; ``K = 1``: the
    first valid candidate. The row ``nᵀp ≥ nᵀo + h(|nᵀe_u| + |nᵀe_v|) + r`` with
    ``n = (p̄ − o)/‖p̄ − o‖``, written with the numpy reference's operations.
    """
    N, kk = idx.shape
    scale = K / (2.0 * math.pi)
    firsts = np.empty(K, dtype=np.int64)
    for k in range(N):
        px = positions[k, 0]
        py = positions[k, 1]
        firsts[:] = -1
        left = K
        for c in range(kk):
            i = idx[k, c]
            if i >= count:
                continue
            if K == 1:
                sector = 0
            else:
                ang = math.atan2(padded_points[i, 1] - py, padded_points[i, 0] - px)
                sector = min(int((ang + math.pi) * scale), K - 1)
            if firsts[sector] < 0:
                firsts[sector] = c
                left -= 1
                if left == 0:
                    break
        for s in range(K):
            first = firsts[s]
            if first < 0:
                normals[k, s, 0] = 0.0
                normals[k, s, 1] = 0.0
                rhs[k, s] = 0.0
                continue
            i = idx[k, first]
            d = dist[k, first]
            ox = padded_points[i, 0]
            oy = padded_points[i, 1]
            nx = (px - ox) / d
            ny = (py - oy) / d
            if aligned:
                au, av = nx, ny
            else:
                au = nx * axes[0, 0] + ny * axes[0, 1]
                av = nx * axes[1, 0] + ny * axes[1, 1]
            normals[k, s, 0] = nx
            normals[k, s, 1] = ny
            rhs[k, s] = (nx * ox + ny * oy) + half_size * (abs(au) + abs(av)) + clearance


@jit
def nearest_into(
    points: np.ndarray,
    centres: np.ndarray,
    order: np.ndarray,
    starts: np.ndarray,
    BH: int,
    BW: int,
    bucket_size: float,
    origin: np.ndarray,
    axes: np.ndarray,
    aligned: bool,
    radius: float,
    out_d: np.ndarray,
    out_i: np.ndarray,
) -> None:
    """The ``k`` nearest cell centres within ``radius`` of each point, by (distance, index).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        World coordinates [m].
    centres, order, starts, BH, BW, bucket_size, origin, axes, aligned
        As :func:`clearance_into`.
    radius : float
        [m]: centres at this distance or farther are not returned.
    out_d : ndarray, shape (n, k)
        Receives the distances [m] in increasing order (``inf`` where fewer).
    out_i : ndarray of int64, shape (n, k)
        Receives the cells' indices (``P``, the number of cells, where fewer);
        equal distances in increasing index order.
    """
    n, k = out_d.shape
    P = order.shape[0]
    ring = np.empty(8 * max(BH, BW) + 1, dtype=np.int64)
    for a in range(n):
        px = points[a, 0]
        py = points[a, 1]
        gu, gv = _grid_frame(px, py, origin, axes, aligned)
        for t in range(k):
            out_d[a, t] = math.inf
            out_i[a, t] = P
        found = 0
        bj = _bucket_of(gu, bucket_size, BW)
        bi = _bucket_of(gv, bucket_size, BH)
        for r in range(max(BH, BW) + 1):
            for q in range(_ring(bi, bj, r, BH, BW, ring)):
                b = ring[q]
                for t in range(starts[b], starts[b + 1]):
                    c = order[t]
                    dx = px - centres[c, 0]
                    dy = py - centres[c, 1]
                    d = math.sqrt(dx * dx + dy * dy)
                    if d >= radius:
                        continue
                    last_d = out_d[a, k - 1]
                    if found == k and (d > last_d or (d == last_d and c > out_i[a, k - 1])):
                        continue
                    # insert (d, c) in order, dropping the last when full
                    pos = found if found < k else k - 1
                    while pos > 0 and (
                        out_d[a, pos - 1] > d or (out_d[a, pos - 1] == d and out_i[a, pos - 1] > c)
                    ):
                        out_d[a, pos] = out_d[a, pos - 1]
                        out_i[a, pos] = out_i[a, pos - 1]
                        pos -= 1
                    out_d[a, pos] = d
                    out_i[a, pos] = c
                    if found < k:
                        found += 1
            bound = _unvisited(gu, gv, bi, bj, r, BH, BW, bucket_size)
            # nothing unvisited is within the radius, or nearer than the k found
            if bound == math.inf or bound >= radius or (found == k and out_d[a, k - 1] < bound):
                break


@jit
def occupied_into(
    points: np.ndarray,
    origin: np.ndarray,
    axes: np.ndarray,
    aligned: bool,
    resolution: float,
    occupied: np.ndarray,
    out: np.ndarray,
) -> None:
    """Whether points (n, 2) lie in an obstacle cell or off the lattice (``out``, (n,) bool).

    :meth:`ObstacleCells.occupied <sqpnav.maps.ObstacleCells.occupied>`'s rule,
    with its arithmetic.
    """
    height, width = occupied.shape
    for a in range(points.shape[0]):
        gu, gv = _grid_frame(points[a, 0], points[a, 1], origin, axes, aligned)
        j = math.floor(gu / resolution)
        i = math.floor(gv / resolution)
        out[a] = not (0 <= i < height and 0 <= j < width) or occupied[i, j]


_warm = False


def warm_up_cells() -> None:
    """Compile (or load from numba's cache) the two kernels once per process, on a tiny map.

    :class:`~sqpnav.maps.ObstacleCells` calls this when it is built, so that no
    plan pays for the compilation. With the callers' argument types
    (:func:`~sqpnav.kernels.plain` arrays), so that these are the kernels' only
    versions. A failure disables :mod:`sqpnav.kernels` with a warning (the numpy
    path then runs), as :func:`sqpnav.kernels.warmup.warm_up` does.
    """
    global _warm
    from sqpnav import kernels
    from sqpnav.kernels.warmup import compile_or_disable

    if _warm or not kernels.ENABLED:
        return
    compile_or_disable(_run_each)
    _warm = True


def _run_each() -> None:
    """Each kernel once on a tiny map, with the callers' argument types."""
    pts = np.array([[0.5, 0.5], [1.5, 0.5]])
    order, starts, BH, BW = bucket_cells(np.zeros(2, np.int64), np.arange(2), (1, 2), 1)
    occ = np.ones((1, 2), dtype=np.bool_)
    out, inside = np.empty(1), np.empty(1, dtype=np.bool_)
    clearance_into(np.zeros((1, 2)), pts, order, starts, BH, BW, 1.0, np.zeros(3),
                   np.eye(2), True, 1.0, 0.5, occ, 1e6, out, inside)  # fmt: skip
    nearest_into(np.zeros((1, 2)), pts, order, starts, BH, BW, 1.0, np.zeros(3), np.eye(2),
                 True, 1.0, np.empty((1, 2)), np.empty((1, 2), np.int64))  # fmt: skip
    occupied_into(np.zeros((1, 2)), np.zeros(3), np.eye(2), True, 1.0, occ, inside)
    sector_rows_into(np.zeros((1, 2)), np.ones((1, 2)), np.zeros((1, 2), np.int64),
                     np.vstack([pts, [[1e6, 1e6]]]), 2, 2, np.eye(2), True, 0.5, 0.3,
                     np.empty((1, 2, 2)), np.empty((1, 2)))  # fmt: skip
