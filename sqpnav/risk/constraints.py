"""The obstacles as the chance constraints see them, and the constraints' nonlinear margins.

:class:`ConstraintData` holds, for stages ``k = 1..N``, what the chance
constraint ``Pr(‖p_k − o_kj‖ ≤ R_j) ≤ δ_kj`` needs of each obstacle ``j``;
:func:`nonlinear_margins` evaluates the exact margins
``‖p − μ‖ − R − z·sqrt(nᵀΣn)`` of any batch of positions. This is the
chance-constraint mathematics the QP terms and the SQP merit function share
(below the planner; see ``docs/planner.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sqpnav import kernels
from sqpnav.kernels import plain
from sqpnav.kernels.chance import halfspaces_into, margins_into, unreachable_into
from sqpnav.risk.chance import stage_directions, stage_halfspaces

__all__ = ["ConstraintData", "nonlinear_margins"]


@dataclass(frozen=True)
class ConstraintData:
    """The obstacles as the chance constraints see them, for stages ``k = 1..N``.

    Attributes
    ----------
    means : (M, N, 2) [m]
    covariances : (M, N, 2, 2) [m²] (robot uncertainty included)
    safety_radii : (M,) [m], robot + obstacle radius
    z : (N, M), ``Φ⁻¹(1 − δ_kj)``
    """

    means: np.ndarray
    covariances: np.ndarray
    safety_radii: np.ndarray
    z: np.ndarray

    @property
    def num_obstacles(self) -> int:
        """Number of obstacles ``M``."""
        return int(self.means.shape[0])

    def stage_major(self) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Means (N, M, 2) and the covariance entries ``Σ_00, Σ_01, Σ_11`` (N, M), contiguous.

        Computed on first use and kept (the margins run several times per step).
        """
        cached = self.__dict__.get("_stage_major")
        if cached is None:
            c = np.ascontiguousarray
            cov = np.swapaxes(self.covariances, 0, 1)
            cached = (
                c(np.swapaxes(self.means, 0, 1)),
                (c(cov[..., 0, 0]), c(cov[..., 0, 1]), c(cov[..., 1, 1])),
            )
            object.__setattr__(self, "_stage_major", cached)
        return cached

    def halfspaces(
        self, positions: np.ndarray, x0_pos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Normals (N, M, 2) and offsets (N, M) of the chance rows linearized at positions (N, 2).

        The same half-spaces as :func:`~sqpnav.risk.chance.linearize_chance_constraints`
        with ``fallback_positions = x0_pos`` at every stage, from the cached
        stage-major arrays.
        """
        mu, cov = self.stage_major()
        if kernels.ENABLED:  # the same numbers, compiled (sqpnav.kernels.chance)
            n, m = mu.shape[:2]
            normals, offsets = np.empty((n, m, 2)), np.empty((n, m))
            halfspaces_into(
                plain(positions),
                plain(mu),
                *(plain(c) for c in cov),
                plain(self.safety_radii),
                plain(self.z),
                plain(x0_pos),
                normals,
                offsets,
            )
            return normals, offsets
        hs = stage_halfspaces(positions, mu, cov, self.safety_radii, self.z, x0_pos)
        return hs.normals, hs.offsets

    def subset(self, keep: np.ndarray) -> ConstraintData:
        """The obstacles selected by the boolean mask ``keep`` (M,)."""
        return ConstraintData(
            self.means[keep], self.covariances[keep], self.safety_radii[keep], self.z[:, keep]
        )

    def unreachable(self, x0_pos: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """Obstacles (M,) whose constraints hold at every position the robot can reach.

        ``reach`` (N,) [m] bounds ``‖p_k − p_0‖``. For any feasible ``p_k`` and any
        linearization point ``p̄_k`` (also reachable), the QP row satisfies
        ``n̄ᵀ(p_k − μ) ≥ ‖p_0 − μ‖ − 3·reach_k`` and ``s ≤ sqrt(λ_max(Σ))``, so when
        ``‖p_0 − μ_kj‖ − 3·reach_k ≥ R_j + z_kj·sqrt(λ_max(Σ_kj))`` at every stage,
        the obstacle's rows are inactive at every feasible point and its
        nonlinear margins are ≥ 0: dropping it changes no QP solution.
        """
        if kernels.ENABLED:  # the same test, compiled (sqpnav.kernels.chance)
            # on the stage-major arrays, kept for the QP fill and the merit that follow
            mu, (ca, cb, cc) = self.stage_major()
            out = np.empty(self.num_obstacles, dtype=np.bool_)
            unreachable_into(
                plain(mu),
                plain(ca),
                plain(cb),
                plain(cc),
                plain(self.safety_radii),
                plain(self.z),
                plain(x0_pos),
                plain(reach),
                out,
            )
            return out
        d0 = np.linalg.norm(self.means - x0_pos, axis=-1)  # (M, N)
        a, b, c = (
            self.covariances[..., 0, 0],
            self.covariances[..., 0, 1],
            self.covariances[..., 1, 1],
        )
        lam = 0.5 * (a + c) + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
        slack = d0 - 3.0 * reach[None, :] - self.safety_radii[:, None]
        slack = slack - self.z.T * np.sqrt(np.maximum(lam, 0.0))
        return np.asarray(np.all(slack > 0.0, axis=1))


def nonlinear_margins(
    positions: np.ndarray, cons: ConstraintData, x0_pos: np.ndarray
) -> np.ndarray:
    """Margins ``c_kj`` (..., N, M) of positions (..., N, 2) [m].

    ``c = nᵀ(p − μ) − R − z·sqrt(nᵀΣn)`` with ``n`` along ``p − μ`` (so the
    first term is ``‖p − μ‖``), the degenerate-direction rule of
    :func:`~sqpnav.risk.chance.linearize_chance_constraints` where ``p = μ``.
    Elementwise arithmetic on the 2×2 entries (this runs in the line search).
    """
    lead = positions.shape[:-2]
    n = positions.shape[-2]
    M = cons.num_obstacles
    if M == 0:
        return np.zeros((*lead, n, 0))
    mu, cov = cons.stage_major()  # (N, M, 2), three (N, M)
    if kernels.ENABLED:  # the same margins, compiled (sqpnav.kernels.chance)
        out = np.empty((*lead, n, M))
        margins_into(
            plain(np.reshape(positions, (-1, n, 2))),
            plain(mu),
            *(plain(c) for c in cov),
            plain(cons.safety_radii),
            plain(cons.z),
            plain(x0_pos),
            out.reshape(-1, n, M),
        )
        return out
    _, _, spread, proj, _ = stage_directions(positions, mu, cov, x0_pos)
    return np.asarray(proj - cons.safety_radii - cons.z * spread)
