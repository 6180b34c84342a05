"""The chance constraints' half-spaces, compiled (``ConstraintData.halfspaces``).

:func:`halfspaces_into` is :func:`~sqpnav.risk.chance.stage_halfspaces` with
the current position as the fallback of the direction rule
(the rule lives here and in :func:`~sqpnav.risk.chance.stage_directions`), elementwise with
the same operations in the same order (bit-identical): for stage ``k`` and
obstacle ``j`` the normal ``n = (p̄_k − μ_kj)/‖p̄_k − μ_kj‖`` (from ``μ`` toward
``p_0`` where ``p̄_k`` is within
:data:`~sqpnav.risk.chance.DEGENERATE_DISTANCE` of the mean, ``(1, 0)`` if that
is degenerate too), ``s = sqrt(nᵀΣn)`` and the offset ``nᵀμ + R_j + z·s``;
:func:`margins_into` the exact margins ``nᵀ(p − μ) − R_j − z·s`` of
:func:`~sqpnav.risk.nonlinear_margins` for a batch of trajectories, and
:func:`unreachable_into` the test of :meth:`ConstraintData.unreachable
<sqpnav.risk.ConstraintData.unreachable>`, likewise bit-identical.
"""

from __future__ import annotations

import math

import numpy as np

from sqpnav.kernels import jit

__all__ = [
    "DEGENERATE_DISTANCE",
    "halfspace",
    "halfspaces_into",
    "margins_into",
    "unreachable_into",
]

#: below this nominal distance [m] the direction p̄ − μ is treated as undefined
#: (:mod:`sqpnav.risk.chance` re-exports it; a compiled kernel reads it when compiled)
DEGENERATE_DISTANCE = 1e-6


@jit
def halfspaces_into(
    positions: np.ndarray,
    mu: np.ndarray,
    ca: np.ndarray,
    cb: np.ndarray,
    cc: np.ndarray,
    radii: np.ndarray,
    z: np.ndarray,
    p0: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
) -> None:
    """Normals (N, M, 2) and offsets (N, M) of positions (N, 2) on stage-major obstacles.

    ``mu`` (N, M, 2), ``ca, cb, cc`` (N, M) the covariance entries ``Σ_00, Σ_01,
    Σ_11``, ``radii`` (M,), ``z`` (N, M), ``p0`` (2,) the fallback point.
    """
    N, M = mu.shape[0], mu.shape[1]
    for k in range(N):
        px = positions[k, 0]
        py = positions[k, 1]
        for j in range(M):
            nx, ny, offset = halfspace(
                px, py, mu[k, j, 0], mu[k, j, 1], ca[k, j], cb[k, j], cc[k, j], radii[j],
                z[k, j], p0,
            )  # fmt: skip
            normals[k, j, 0] = nx
            normals[k, j, 1] = ny
            offsets[k, j] = offset


@jit
def halfspace(
    px: float,
    py: float,
    mx: float,
    my: float,
    sxx: float,
    sxy: float,
    syy: float,
    radius: float,
    z: float,
    p0: np.ndarray,
) -> tuple[float, float, float]:
    """Normal ``(n_x, n_y)`` and offset of one chance row at the position ``(px, py)`` [m].

    For the mean ``(mx, my)`` [m], the covariance entries ``Σ_00, Σ_01, Σ_11`` [m²],
    the safety radius [m], ``z = Φ⁻¹(1 − δ)`` and the fallback point ``p0`` of the
    direction rule (its first two entries; a state (3,) will do): ``nᵀμ + R +
    z·sqrt(nᵀΣn)``. The one row of :func:`halfspaces_into`.
    """
    nx, ny, _ = _direction(px - mx, py - my, mx, my, p0)
    s2 = nx * nx * sxx + 2.0 * nx * ny * sxy + ny * ny * syy
    s = math.sqrt(s2) if s2 > 0.0 else 0.0
    return nx, ny, nx * mx + ny * my + radius + z * s


@jit
def _direction(
    dx: float, dy: float, mx: float, my: float, p0: np.ndarray
) -> tuple[float, float, float]:
    """Unit ``n`` and ``nᵀ(p − μ)`` for ``p − μ = (dx, dy)`` (the direction rule above)."""
    dist = math.hypot(dx, dy)
    if dist >= DEGENERATE_DISTANCE:
        return dx / dist, dy / dist, dist
    ax = p0[0] - mx
    ay = p0[1] - my
    ad = math.hypot(ax, ay)
    if ad >= DEGENERATE_DISTANCE:
        nx = ax / ad
        ny = ay / ad
    else:
        nx = 1.0
        ny = 0.0
    return nx, ny, nx * dx + ny * dy


@jit
def margins_into(
    positions: np.ndarray,
    mu: np.ndarray,
    ca: np.ndarray,
    cb: np.ndarray,
    cc: np.ndarray,
    radii: np.ndarray,
    z: np.ndarray,
    p0: np.ndarray,
    out: np.ndarray,
) -> None:
    """Margins (B, N, M) [m] of positions (B, N, 2) into ``out`` (arguments as above).

    As in :func:`~sqpnav.risk.chance.stage_directions`, once any position of the
    batch is degenerate, every projection is ``nᵀ(p − μ)`` (else ``‖p − μ‖``).
    """
    N, M = mu.shape[0], mu.shape[1]
    degenerate = False
    for b in range(positions.shape[0]):
        for k in range(N):
            for j in range(M):
                dx = positions[b, k, 0] - mu[k, j, 0]
                dy = positions[b, k, 1] - mu[k, j, 1]
                if math.hypot(dx, dy) < DEGENERATE_DISTANCE:
                    degenerate = True
    for b in range(positions.shape[0]):
        for k in range(N):
            px = positions[b, k, 0]
            py = positions[b, k, 1]
            for j in range(M):
                mx = mu[k, j, 0]
                my = mu[k, j, 1]
                dx = px - mx
                dy = py - my
                nx, ny, proj = _direction(dx, dy, mx, my, p0)
                if degenerate:
                    proj = nx * dx + ny * dy
                s2 = nx * nx * ca[k, j] + 2.0 * nx * ny * cb[k, j] + ny * ny * cc[k, j]
                s = math.sqrt(s2) if s2 > 0.0 else 0.0
                out[b, k, j] = proj - radii[j] - z[k, j] * s


@jit
def unreachable_into(
    mu: np.ndarray,
    ca: np.ndarray,
    cb: np.ndarray,
    cc: np.ndarray,
    radii: np.ndarray,
    z: np.ndarray,
    p0: np.ndarray,
    reach: np.ndarray,
    out: np.ndarray,
) -> None:
    """Obstacles (M,) whose every stage keeps ``‖p_0 − μ‖ − 3·reach − R ≥ z·sqrt(λ_max(Σ))``.

    The stage-major arrays of :meth:`~sqpnav.risk.constraints.ConstraintData.stage_major`
    (the ones the QP fill and the merit read next): means ``mu`` (N, M, 2), the
    covariance entries ``ca, cb, cc`` = ``Σ_00, Σ_01, Σ_11`` (N, M); ``z`` (N, M),
    ``reach`` (N,).
    """
    N, M = mu.shape[0], mu.shape[1]
    for j in range(M):
        ok = True
        for k in range(N):
            dx = mu[k, j, 0] - p0[0]
            dy = mu[k, j, 1] - p0[1]
            d0 = math.sqrt(dx * dx + dy * dy)
            a = ca[k, j]
            b = cb[k, j]
            c = cc[k, j]
            disc = 0.25 * (a - c) ** 2 + b * b
            lam = 0.5 * (a + c) + math.sqrt(disc if disc > 0.0 else 0.0)
            slack = d0 - 3.0 * reach[k] - radii[j]
            slack = slack - z[k, j] * math.sqrt(lam if lam > 0.0 else 0.0)
            if not slack > 0.0:
                ok = False
                break
        out[j] = ok
