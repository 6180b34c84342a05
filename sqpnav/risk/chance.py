"""Chance constraint → linear half-space (docs/theory.md; Blackmore et al. 2011).

For a robot position ``p`` and an obstacle ``o ~ N(μ, Σ)``, any unit vector
``n`` gives ``{‖p − o‖ ≤ R} ⊆ {nᵀ(p − o) ≤ R}``, and
``Pr(nᵀ(p − o) ≤ R) = Φ((R − nᵀ(p − μ)) / s)`` with ``s = sqrt(nᵀ Σ n)``. So

    nᵀ(p − μ) ≥ R + z·s,   z = Φ⁻¹(1 − δ)

guarantees ``Pr(collision) ≤ δ`` for *every* fixed unit ``n``. The SQP fixes
``n`` at the nominal position ``p̄`` (``n = (p̄ − μ)/‖p̄ − μ‖``) and the
constraint becomes linear in ``p``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import ndtri

from sqpnav._validation import FloatArray, as_array, check_psd_2x2, radii_array
from sqpnav.errors import ConfigError, InputError
from sqpnav.kernels.chance import DEGENERATE_DISTANCE

__all__ = [
    "DEGENERATE_DISTANCE",
    "Halfspaces",
    "linearize_chance_constraints",
    "stage_directions",
    "stage_halfspaces",
    "z_value",
]


def z_value(delta: ArrayLike) -> FloatArray:
    """``z = Φ⁻¹(1 − δ)`` for risk levels ``δ ∈ (0, 0.5]`` (any shape).

    ``δ = 0.5`` gives ``z = 0`` (no uncertainty margin: the deterministic
    constraint on the mean). Raises :class:`ConfigError` outside ``(0, 0.5]``.
    """
    d = np.asarray(delta, dtype=np.float64)
    bad = ~((d > 0.0) & (d <= 0.5))
    if np.any(bad):
        val = d[bad].flat[0] if d.ndim else float(d)
        raise ConfigError(f"delta must be in (0, 0.5], got {val}")
    # Φ⁻¹(1 − δ) = −Φ⁻¹(δ): exact for tiny δ, where 1 − δ would round
    return np.asarray(-ndtri(d), dtype=np.float64)


@dataclass(frozen=True)
class Halfspaces:
    """Linearized chance constraints ``nᵀ p_k + σ_kj ≥ offset_kj`` per stage and obstacle.

    Attributes
    ----------
    normals : ndarray (N, M, 2)
        Unit directions ``n_kj`` from the obstacle mean toward the nominal robot position.
    spreads : ndarray (N, M)
        ``s_kj = sqrt(n_kjᵀ Σ_kj n_kj)`` [m].
    offsets : ndarray (N, M)
        Right-hand sides ``n_kjᵀ μ_kj + R_j + z_kj s_kj`` [m].
    degenerate : ndarray (N, M) of bool
        Where the fallback direction rule was used.
    """

    normals: FloatArray
    spreads: FloatArray
    offsets: FloatArray
    degenerate: np.ndarray


def linearize_chance_constraints(
    nominal_positions: FloatArray,
    means: FloatArray,
    covariances: FloatArray,
    safety_radii: FloatArray,
    z: FloatArray,
    fallback_positions: FloatArray | None = None,
) -> Halfspaces:
    """Half-spaces for stages ``k = 1..N`` and obstacles ``j``, vectorized.

    Parameters
    ----------
    nominal_positions : (N, 2)
        Nominal robot positions ``p̄_k`` [m] for ``k = 1..N``.
    means : (M, N, 2)
        Obstacle means ``μ_kj`` [m] at the same stages.
    covariances : (M, N, 2, 2)
        Obstacle (plus robot) position covariances ``Σ_kj`` [m²].
    safety_radii : (M,)
        ``R_j`` = robot radius + obstacle radius [m].
    z : (N, M)
        ``Φ⁻¹(1 − δ_kj)``.
    fallback_positions : (N, 2) or (2,), optional
        Where ``p̄_k`` coincides with ``μ_kj`` (closer than
        :data:`DEGENERATE_DISTANCE`), the direction is taken from ``μ_kj`` to
        this point instead (the planner passes the robot's current position).
        If that is degenerate too, ``n = (1, 0)``. Any unit ``n`` keeps the
        guarantee, so the rule only affects optimality, never safety.

    Returns
    -------
    Halfspaces
        Normals (N, M, 2), spreads (N, M) [m], offsets (N, M) [m], degenerate (N, M).

    The inputs are checked (shapes, finite values, symmetric PSD covariances,
    radii ≥ 0); an :class:`~sqpnav.errors.InputError` names the argument. The
    inputs are not modified.
    """
    pos = as_array("nominal_positions", nominal_positions, (None, 2))
    n = pos.shape[0]
    means = as_array("means", means, (None, n, 2))
    m = means.shape[0]
    covariances = as_array("covariances", covariances, (m, n, 2, 2))
    check_psd_2x2("covariances", covariances)
    safety_radii = radii_array("safety_radii", safety_radii, m)
    z = as_array("z", z, (n, m))
    fb = None
    if fallback_positions is not None:
        f = as_array("fallback_positions", fallback_positions)
        if f.shape not in ((n, 2), (2,)):
            raise InputError(f"fallback_positions must have shape ({n}, 2) or (2,), got {f.shape}")
        fb = np.broadcast_to(f, (n, 2))[:, None, :]
    mu = np.swapaxes(means, 0, 1)  # (N, M, 2)
    cov = np.swapaxes(covariances, 0, 1)
    cov_entries = (cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1])
    return stage_halfspaces(pos, mu, cov_entries, safety_radii, z, fb)


def stage_halfspaces(
    positions: FloatArray,
    mu: FloatArray,
    cov_entries: tuple[FloatArray, FloatArray, FloatArray],
    safety_radii: FloatArray,
    z: FloatArray,
    fallback: FloatArray | None,
) -> Halfspaces:
    """:func:`linearize_chance_constraints` on stage-major obstacles (see :func:`stage_directions`).

    ``positions`` (N, 2), ``mu`` (N, M, 2), ``cov_entries`` three (N, M),
    ``safety_radii`` (M,), ``z`` (N, M).
    """
    nx, ny, s, _, degenerate = stage_directions(positions, mu, cov_entries, fallback)
    return Halfspaces(
        normals=np.stack([nx, ny], axis=-1),
        spreads=s,
        offsets=nx * mu[..., 0] + ny * mu[..., 1] + safety_radii + z * s,
        degenerate=degenerate,
    )


def stage_directions(
    positions: FloatArray,
    mu: FloatArray,
    cov_entries: tuple[FloatArray, FloatArray, FloatArray],
    fallback: FloatArray | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray]:
    """Directions, spreads and projections of positions on stage-major obstacles.

    The one place the direction rule lives; the planner's margins and the
    linearization both call it.

    Parameters
    ----------
    positions : (..., N, 2)
        Robot positions [m] (leading batch axes allowed).
    mu : (N, M, 2)
        Obstacle means [m], stage-major.
    cov_entries : three (N, M)
        ``Σ_00, Σ_01, Σ_11`` [m²].
    fallback : broadcastable to (N, M, 2), optional
        Where a position is within :data:`DEGENERATE_DISTANCE` of a mean, the
        direction is taken from the mean toward this point; if that is
        degenerate too (or ``None``), ``n = (1, 0)``.

    Returns
    -------
    nx, ny, s, proj, degenerate : (..., N, M)
        Unit direction ``n``, ``s = sqrt(nᵀΣn)`` [m], ``nᵀ(p − μ)`` [m] and
        where the fallback rule was used.
    """
    dx = positions[..., :, None, 0] - mu[..., 0]  # (..., N, M)
    dy = positions[..., :, None, 1] - mu[..., 1]
    dist = np.hypot(dx, dy)
    degenerate = dist < DEGENERATE_DISTANCE
    if degenerate.any():
        if fallback is None:
            ux, uy = np.ones(mu.shape[:-1]), np.zeros(mu.shape[:-1])
        else:
            alt = fallback - mu  # from the obstacle toward the fallback point
            alt_d = np.hypot(alt[..., 0], alt[..., 1])
            ok = alt_d >= DEGENERATE_DISTANCE
            ux = np.where(ok, alt[..., 0] / np.where(ok, alt_d, 1.0), 1.0)
            uy = np.where(ok, alt[..., 1] / np.where(ok, alt_d, 1.0), 0.0)
        safe = np.where(degenerate, 1.0, dist)
        nx = np.where(degenerate, np.broadcast_to(ux, dist.shape), dx / safe)
        ny = np.where(degenerate, np.broadcast_to(uy, dist.shape), dy / safe)
        proj = nx * dx + ny * dy
    else:
        nx, ny, proj = dx / dist, dy / dist, dist
    ca, cb, cc = cov_entries
    s2 = nx * nx * ca + 2.0 * nx * ny * cb + ny * ny * cc
    return nx, ny, np.sqrt(np.maximum(s2, 0.0)), proj, degenerate
