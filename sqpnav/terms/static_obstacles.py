"""Static obstacles of a map: linearized half-spaces per stage, with their own heavy slack.

At every SQP iteration and every stage ``k = 1..N`` the term writes
``K = rows_per_stage`` rows at the nominal position ``p̄_k``. The directions
around ``p̄_k`` are split into ``K`` equal sectors; in each sector the nearest
boundary obstacle cell ``o`` (centre, half-side ``h``, grid axes ``e_u, e_v``)
within ``search_radius`` gives, with ``n = (p̄_k − o)/‖p̄_k − o‖``,

    nᵀ p_k + σ_k ≥ nᵀ o + h·(|nᵀe_u| + |nᵀe_v|) + r,      σ_k ≥ 0,

``r = robot_radius + margin``. The right-hand side's ``h``-term is the support
function of the cell square along ``n``: every point of the half-space lies
at least ``r`` from the *whole square* (not only from its centre), so a QP
solution with zero slack keeps the robot's disc off every cell that gave a row,
before SQP converges. With ``K = 1`` the row comes from the nearest cell: the
linearization ``d(p̄) + ∇d(p̄)ᵀ(p − p̄) ≥ r`` of the exact distance to the
obstacles. More sectors approximate the free region around ``p̄_k`` by a convex
polygon, which keeps a single QP step (real-time iteration) from crossing into
the *other* wall of a corridor or door (``docs/maps.md`` has the measurement).
A nominal inside an obstacle cell gets one row from the distance field's
gradient instead, ``∇d̂ᵀ p_k + σ_k ≥ ∇d̂ᵀ p̄_k − d(p̄_k) + r`` (``∇d̂`` the unit
gradient), pointing out of the obstacle. Sectors without a cell give inactive
rows (zero coefficients and bound), so the pattern is fixed: ``N·K`` rows and
``N`` slacks.

The exact margin of stage ``k`` is ``clearance(p_k) − r`` [m] with the exact
distance to the occupied cell squares (:meth:`~sqpnav.maps.ObstacleCells.clearance`);
the merit and the QP penalize its violation by ``λ·v + μ·v²`` with the
weights of :class:`~sqpnav.config.StaticObstacleSettings`, far above the
people's (walls are never traded against people or comfort).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav import kernels
from sqpnav.config import StaticObstacleSettings
from sqpnav.maps.cells import ObstacleCells
from sqpnav.terms.base import Entries, RowBlock, Slots, TermContext
from sqpnav.terms.slacked import SlackedHalfSpaces

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["StaticObstacles"]


class StaticObstacles(SlackedHalfSpaces):
    """Keep every stage's robot disc off the occupied cells of a map.

    Parameters
    ----------
    cells : ObstacleCells
        The map's obstacle cells (built once per map).
    robot_radius : float
        [m].
    settings : StaticObstacleSettings, optional
        Rows per stage, search radius, margin and slack weights.
    name : str
        Key in ``PlanResult.margins`` and ``PlanResult.costs``.
    step_length : float
        [m], ≥ 0: the longest distance the robot moves in one stage (top speed
        × ``dt``). The stages are points, the robot moves between them: the
        straight segment between two stage centres that both keep ``c`` from an
        obstacle point keeps ``sqrt(c² − (step_length/2)²)`` (its midpoint,
        when the point is right beside it, e.g. a wall's end or a door frame),
        so the stage clearance is ``sqrt((robot_radius + margin)² +
        (step_length/2)²)`` for the whole swept path to keep ``robot_radius +
        margin``. 0: the stages only.

    Attributes
    ----------
    clearance : float
        ``sqrt((robot_radius + settings.margin)² + (step_length/2)²)`` [m]: the
        smallest allowed distance of a stage's centre to an occupied cell.
    """

    constrains = True
    margin_columns = 1

    def __init__(
        self,
        cells: ObstacleCells,
        robot_radius: float,
        settings: StaticObstacleSettings | None = None,
        name: str = "static",
        step_length: float = 0.0,
    ) -> None:
        if not isinstance(cells, ObstacleCells):
            raise TypeError(f"cells must be an ObstacleCells, got {type(cells).__name__}")
        self._cells = cells
        self.settings = settings if settings is not None else StaticObstacleSettings()
        self.robot_radius = float(robot_radius)
        self.step_length = float(step_length)
        if not (self.step_length >= 0.0 and np.isfinite(self.step_length)):
            raise ValueError(f"step_length must be finite and >= 0, got {step_length!r}")
        self.clearance = float(
            np.hypot(self.robot_radius + self.settings.margin, 0.5 * self.step_length)
        )
        self.slack_linear = self.settings.slack_linear
        self.slack_quadratic = self.settings.slack_quadratic
        self.name = str(name)
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # (positions, margins)

    @property
    def cells(self) -> ObstacleCells:
        """The map's obstacle cells (assigning another map forgets the kept margins)."""
        return self._cells

    @cells.setter
    def cells(self, cells: ObstacleCells) -> None:
        if not isinstance(cells, ObstacleCells):
            raise TypeError(f"cells must be an ObstacleCells, got {type(cells).__name__}")
        self._cells = cells
        self._last = None

    # --------------------------------------------------------------- declared
    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """One slack per stage (shared by the stage's rows), ``rows_per_stage`` rows per stage.

        The exact margin is one number per stage (the distance to the nearest
        cell), so one slack models its violation; the slack's cost and bounds
        and the merit penalty are :class:`~sqpnav.terms.SlackedHalfSpaces`'.
        """
        return (layout.horizon, layout.horizon * self.settings.rows_per_stage)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock:
        """Row ``(k−1)·K + s``: ``x_k[0]``, ``x_k[1]`` (the normal, written later), ``σ_k``."""
        N, K = layout.horizon, self.settings.rows_per_stage
        k = np.repeat(np.arange(1, N + 1), K)
        row = slots.rows.start + np.arange(N * K)
        slack = slots.variables.start + k - 1
        n = row.size
        values = np.concatenate([np.zeros(2 * n), np.ones(n)])
        return RowBlock(
            Entries(
                np.concatenate([row, row, row]),
                np.concatenate([layout.state_col(k, 0), layout.state_col(k, 1), slack]),
                values,
            ),
            np.zeros(n),
            np.full(n, np.inf),
        )

    # -------------------------------------------------------- each iteration
    def halfspaces(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normals (N, K, 2) and right-hand sides (N, K) [m] at nominal positions (N, 2).

        Inactive rows (no cell in the sector within the search radius) have a
        zero normal and a zero right-hand side (``0 + σ_k ≥ 0`` always holds;
        an infinite bound would make PIQP warn on every solve).
        """
        cfg = self.settings
        K = cfg.rows_per_stage
        cells = self.cells
        N = positions.shape[0]
        if cells.count == 0:
            return np.zeros((N, K, 2)), np.zeros((N, K))
        kk = min(cfg.neighbours, cells.count)
        # the candidates come sorted by distance: a sector's nearest cell is its first one
        dist, idx = cells.nearest(positions, kk, cfg.search_radius)  # (N, kk)
        if kernels.ENABLED:
            normals, rhs = cells.sector_rows(positions, dist, idx, K, self.clearance)
            return self._inside_rows(positions, normals, rhs)
        valid = idx < cells.count
        if K == 1:
            first = np.argmax(valid, axis=1)[:, None]  # (N, 1)
        else:
            toward = cells.padded_points[idx] - positions[:, None, :]  # nominal -> cell
            ang = np.arctan2(toward[..., 1], toward[..., 0])
            sector = ((ang + np.pi) * (K / (2.0 * np.pi))).astype(np.int64)
            np.minimum(sector, K - 1, out=sector)
            sector[~valid] = K  # no sector
            match = sector[:, :, None] == np.arange(K)  # (N, kk, K)
            first = np.argmax(match, axis=1)  # (N, K)
        flat = (np.arange(N)[:, None] * kk + first).ravel()
        d = dist.ravel()[flat].reshape(N, K)
        chosen = idx.ravel()[flat].reshape(N, K)
        active = chosen < cells.count
        if K > 1:  # argmax of an all-false column is 0: that candidate is not in the sector
            active &= sector.ravel()[flat].reshape(N, K) == np.arange(K)
        o = cells.padded_points[chosen]  # (N, K, 2)
        n = (positions[:, None, :] - o) / np.where(active, d, 1.0)[..., None]  # cell -> nominal
        rhs = (n * o).sum(axis=-1) + cells.support(n) + self.clearance
        normals = np.where(active[..., None], n, 0.0)
        rhs = np.where(active, rhs, 0.0)
        return self._inside_rows(positions, normals, rhs)

    def _inside_rows(
        self, positions: np.ndarray, normals: np.ndarray, rhs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``normals``, ``rhs`` with one gradient row for each nominal inside an obstacle."""
        cells = self.cells
        inside = cells.occupied(positions)
        if np.any(inside):  # a nominal in an obstacle: one row along the field's gradient
            val, grad = cells.field.evaluate(positions[inside])
            gn = np.linalg.norm(grad, axis=-1, keepdims=True)
            g = np.where(gn > 1e-12, grad / np.maximum(gn, 1e-300), np.array([1.0, 0.0]))
            normals[inside] = 0.0
            rhs[inside] = 0.0
            normals[inside, 0] = g
            rhs[inside, 0] = (g * positions[inside]).sum(axis=-1) - val + self.clearance
        return normals, rhs

    def write_rows(
        self,
        layout: QPLayout,
        slots: Slots,
        data: object,
        values: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        """The half-spaces at the nominal positions of ``data`` (a :class:`~sqpnav.qp.StepData`)."""
        nominal = data.nominal_states[1:, :2]  # type: ignore[attr-defined]
        normals, rhs = self.halfspaces(nominal)
        n = rhs.size
        values[:n] = normals[..., 0].ravel()
        values[n : 2 * n] = normals[..., 1].ravel()
        lower[:] = rhs.ravel()

    # ------------------------------------------------------------------ exact
    def stage_margins(self, positions: np.ndarray) -> np.ndarray:
        """Exact margins (...,) [m] of positions (..., 2) [m]: clearance minus :attr:`clearance`."""
        return np.asarray(self._cells.clearance(positions), dtype=np.float64) - self.clearance

    def margins(self, states: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``clearance(p_k) − r`` (..., N, 1) [m]: distance to the occupied cells minus ``r``.

        The last positions and margins are kept: a plan's margins are asked for
        several times (line search, result, limits) with the same states, also as
        one plan of the line search's last batch.
        """
        p = states[..., 1:, :2]
        last = self._last
        if last is not None:
            if last[0].shape == p.shape and np.array_equal(last[0], p):
                return last[1].copy()
            if last[0].ndim == p.ndim + 1 and last[0].shape[1:] == p.shape:
                # one plan of the last batch (the line search's accepted step)
                same = np.flatnonzero((last[0] == p).all(axis=(-1, -2)))
                if same.size:
                    return last[1][same[0]].copy()
        out = np.asarray(self.cells.clearance(p) - self.clearance)[..., None]
        self._last = (p.copy(), out.copy())
        return out
