"""Assembly of the planner QP from its terms, into a fixed sparsity pattern.

The builder owns what is not a term: the variable layout, the dynamics rows
``x_{k+1} = A_k x_k + B_k u_k + c_k`` linearized by the model, and the control
bounds. Everything else — costs, chance constraints, rate limits, any extra
term — comes from the list of :class:`~sqpnav.terms.Term` objects, whose
patterns are declared once and whose values are written per iteration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from sqpnav import kernels
from sqpnav.config import CostWeights
from sqpnav.kernels import plain
from sqpnav.kernels.scatter import scatter
from sqpnav.kernels.unicycle import dynamics_values
from sqpnav.models.base import DynamicsModel, ModelLimits
from sqpnav.models.unicycle import Unicycle
from sqpnav.qp.layout import QPLayout
from sqpnav.qp.pattern import SparsePattern
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.terms import (
    ControlPolygon,
    Objective,
    Slots,
    StateBounds,
    Term,
    default_terms,
)

__all__ = ["QPBuilder", "StepData", "model_terms"]

#: the patterns :func:`~sqpnav.kernels.unicycle.dynamics_values` writes
_UNICYCLE_A = ((0, 0), (1, 1), (2, 2), (0, 2), (1, 2))
_UNICYCLE_B = ((0, 0), (1, 0), (2, 1))


def model_terms(model: DynamicsModel, limits: ModelLimits | None, dt: float) -> tuple[Term, ...]:
    """The terms of a model's limits beyond the control box and rate limit.

    A :class:`~sqpnav.terms.StateBounds` when any state bound of ``limits`` is
    finite, a :class:`~sqpnav.terms.ControlPolygon` when it has polygon rows;
    none for ``limits=None`` (and for the velocity unicycles).
    """
    if limits is None:
        return ()
    out: list[Term] = []
    if limits.has_state_bounds:
        out.append(StateBounds(limits, model.integrators, dt))
    if limits.n_polygon:
        out.append(ControlPolygon(limits.polygon_normals, limits.polygon_offsets))
    return tuple(out)


@dataclass(frozen=True)
class StepData:
    """Everything one SQP iteration's QP depends on.

    Attributes
    ----------
    x0 : (nx,)
        Current robot state.
    nominal_states : (N+1, nx)
        Linearization states ``x̄_0..x̄_N`` (``x̄_0 = x0``).
    nominal_controls : (N, nu)
        Linearization controls ``ū_0..ū_{N−1}``.
    normals : (N, M, 2)
        Half-space normals for the ``M ≤ capacity`` present obstacles.
    offsets : (N, M)
        Half-space right-hand sides [m].
    reference : (N, 2)
        Position reference ``r_1..r_N`` [m].
    goal : (2,)
        Terminal goal [m].
    previous_control : (nu,)
        ``u_{−1}``, the control applied last [m/s, rad/s].
    heading_reference : float
        ``θ_ref`` [rad] of the heading cost term.
    obstacles : ConstraintData or None
        The constrained obstacles (their predicted means, for cost terms that
        read them, e.g. the comfort terms); ``None``: not given.
    """

    x0: np.ndarray
    nominal_states: np.ndarray
    nominal_controls: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    reference: np.ndarray
    goal: np.ndarray
    previous_control: np.ndarray
    heading_reference: float = 0.0
    obstacles: object | None = None


class QPBuilder:
    """Builds the sparsity patterns once and fills values per iteration.

    Parameters
    ----------
    layout : QPLayout
        Horizon, obstacle capacity and model dimensions; the variables and rows
        of ``terms`` are appended (``layout.extra_variables``, ``extra_rows``).
    model : DynamicsModel
    dt : float
        Step length [s].
    weights : CostWeights
        The weights of the default terms (:func:`~sqpnav.terms.default_terms`).
    u_lower, u_upper : (nu,)
        Control bounds.
    rate_limit : (nu,)
        Max ``|u_k − u_{k−1}|`` per step (``inf`` entries disable a bound;
        only used when ``layout.rate_rows``).
    terms : sequence of Term, optional
        Extra terms after the default and the model's ones (e.g.
        :class:`~sqpnav.terms.KeepOutDisc`).
    limits : ModelLimits, optional
        The model's limits: its finite state bounds become a
        :class:`~sqpnav.terms.StateBounds` term and its polygon rows a
        :class:`~sqpnav.terms.ControlPolygon` term (see :func:`model_terms`);
        ``None``: neither.

    Notes
    -----
    The heading term (:class:`~sqpnav.terms.HeadingTracking`) acts on
    ``x_k[model.heading_index]`` and is absent for a model without a heading.

    Attributes
    ----------
    terms : tuple of Term
        Every term, in assembly order.
    objective : Objective
        The same terms, for the merit function and the result's breakdown.
    default_fill : DefaultFill or None
        The compiled linearization and value fill of the default configuration
        (:class:`~sqpnav.qp.default_fill.DefaultFill`), ``None`` for any other.
    """

    def __init__(
        self,
        layout: QPLayout,
        model: DynamicsModel,
        dt: float,
        weights: CostWeights,
        u_lower: np.ndarray,
        u_upper: np.ndarray,
        rate_limit: np.ndarray,
        terms: Sequence[Term] = (),
        limits: ModelLimits | None = None,
    ) -> None:
        self.model = model
        self.dt = dt
        self.weights = weights
        self.terms = (
            *default_terms(weights, rate_limit, model.heading_index),
            *model_terms(model, limits, dt),
            *terms,
        )
        self.objective = Objective(self.terms)
        base = replace(layout, extra_variables=0, extra_rows=0)
        sizes = [t.sizes(base) for t in self.terms]
        n_var = sum(v for v, _ in sizes) - base.n_slacks
        n_row = sum(r for _, r in sizes) - base.n_chance - base.n_rate
        self.layout = L = replace(base, extra_variables=n_var, extra_rows=n_row)
        if (layout.extra_variables, layout.extra_rows) not in ((0, 0), (n_var, n_row)):
            raise ValueError(
                f"layout has {layout.extra_variables} extra variables and {layout.extra_rows} "
                f"extra rows, the terms need {n_var} and {n_row}"
            )
        N, nx = L.horizon, L.nx
        self._a_pat = np.array(model.a_pattern(), dtype=np.int64).reshape(-1, 2)
        self._b_pat = np.array(model.b_pattern(), dtype=np.int64).reshape(-1, 2)

        # --- where every term's own variables and rows go ---------------------------
        var0, row0 = L.n_states + L.n_controls, 0
        self._slots: list[Slots] = []
        for nv, nr in sizes:
            self._slots.append(Slots(slice(var0, var0 + nv), slice(row0, row0 + nr)))
            var0, row0 = var0 + nv, row0 + nr

        # --- dynamics A z = b: x_{k+1} − A_k x_k − B_k u_k = c_k ------------------
        k_all = np.arange(N)
        id_rows = (nx * k_all[:, None] + np.arange(nx)).ravel()
        id_cols = L.state_col(k_all[:, None] + 1, np.arange(nx)).ravel()
        ka = np.arange(1, N)
        a_rows = (nx * ka[:, None] + self._a_pat[:, 0]).ravel()
        a_cols = L.state_col(ka[:, None], self._a_pat[:, 1]).ravel()
        b_rows = (nx * k_all[:, None] + self._b_pat[:, 0]).ravel()
        b_cols = L.control_col(k_all[:, None], self._b_pat[:, 1]).ravel()
        self.A_pattern = SparsePattern(
            np.concatenate([id_rows, a_rows, b_rows]),
            np.concatenate([id_cols, a_cols, b_cols]),
            (L.n_eq, L.n_variables),
        )
        self._n_id, self._n_a = id_rows.size, a_rows.size

        # --- inequalities: every term's rows, in term order ------------------------
        rows, cols, vals = [], [], []
        lower = np.zeros(L.n_ineq)
        upper = np.zeros(L.n_ineq)
        self._row_terms: list[tuple[Term, Slots, slice]] = []
        nnz = 0
        for term, slots in zip(self.terms, self._slots, strict=True):
            block = term.rows(L, slots)
            if block is None:
                continue
            e = block.entries
            rows.append(e.rows)
            cols.append(e.cols)
            vals.append(e.values)
            lower[slots.rows] = block.lower
            upper[slots.rows] = block.upper
            self._row_terms.append((term, slots, slice(nnz, nnz + e.nnz)))
            nnz += e.nnz
        cat = np.concatenate
        self.C_pattern = SparsePattern(
            cat(rows) if rows else np.zeros(0, np.int64),
            cat(cols) if cols else np.zeros(0, np.int64),
            (L.n_ineq, L.n_variables),
        )
        self._c_values = cat(vals) if vals else np.zeros(0)
        self._lower, self._upper = lower, upper

        # --- cost: P constant for fixed weights ----------------------------------
        self.P_pattern, p_vals = self._cost_hessian()
        # P and the bounds are the same in every QP: shared, read-only
        self._P = self.P_pattern.csc(p_vals)
        for arr in (self._P.data, self._P.indices, self._P.indptr):
            arr.setflags(write=False)

        # --- bounds: controls, and the terms' own variables -------------------------
        lb = np.full(L.n_variables, -np.inf)
        ub = np.full(L.n_variables, np.inf)
        lb[L.control_slice] = np.tile(u_lower, N)
        ub[L.control_slice] = np.tile(u_upper, N)
        for term, slots in zip(self.terms, self._slots, strict=True):
            if slots.variables.stop > slots.variables.start:
                lb[slots.variables], ub[slots.variables] = term.variable_bounds(L, slots)
        lb.setflags(write=False)
        ub.setflags(write=False)
        self._lb, self._ub = lb, ub

        # --- per-build templates: constant values in CSC order, where the rest goes
        pos = self.A_pattern.position
        self._a_data = np.zeros(self.A_pattern.nnz)
        self._a_data[pos[: self._n_id]] = 1.0
        self._a_pos = pos[self._n_id : self._n_id + self._n_a]  # −A_k entries, k = 1..N−1
        self._b_pos = pos[self._n_id + self._n_a :]  # −B_k entries, k = 0..N−1
        # the kernels' index arrays: int64, C-contiguous, writeable (sqpnav.kernels.plain)
        self._a_pos, self._b_pos = plain(self._a_pos, np.int64), plain(self._b_pos, np.int64)
        self._c_position = plain(self.C_pattern.position, np.int64)
        # the unicycle's rows from one compiled pass (its a/b patterns are the kernel's)
        self._unicycle_rows = (
            type(model) is Unicycle
            and model.a_pattern() == _UNICYCLE_A
            and model.b_pattern() == _UNICYCLE_B
        )
        # the default configuration's QP values from one compiled call (None otherwise)
        from sqpnav.qp.default_fill import DefaultFill

        self.default_fill: DefaultFill | None = DefaultFill.of(self)

    def __setstate__(self, state: dict) -> None:
        """Unpickling and :func:`copy.deepcopy` keep the shared ``P`` and bounds read-only.

        (Copies of numpy arrays are writeable; the sessions skip re-sending a
        read-only ``P`` or bound that is the very array of the last QP, so a copy
        must keep the flags to solve exactly as the original.)
        """
        self.__dict__.update(state)
        for arr in (self._P.data, self._P.indices, self._P.indptr, self._lb, self._ub):
            arr.setflags(write=False)

    def _cost_hessian(self) -> tuple[SparsePattern, np.ndarray]:
        """The terms' Hessian entries, duplicates summed in term order."""
        L = self.layout
        parts = [t.hessian(L, s) for t, s in zip(self.terms, self._slots, strict=True)]
        rows = np.concatenate([p.rows for p in parts])
        cols = np.concatenate([p.cols for p in parts])
        vals = np.concatenate([p.values for p in parts])
        key = cols * L.n_variables + rows
        uniq, inverse = np.unique(key, return_inverse=True)
        summed = np.bincount(inverse, weights=vals, minlength=uniq.size)
        pattern = SparsePattern(uniq % L.n_variables, uniq // L.n_variables, (L.n_variables,) * 2)
        return pattern, summed

    @property
    def P(self) -> sp.csc_matrix:
        """The constant cost Hessian (csc, symmetric; a copy)."""
        return self._P.copy()

    def build(self, data: StepData) -> QuadraticProgram:
        """Assemble the QP for one iteration (new value arrays; patterns shared).

        No Python loop over stages or obstacles: values are written with numpy,
        term by term.
        """
        L = self.layout
        xb, ub_, x0 = data.nominal_states, data.nominal_controls, data.x0
        a_data = self._a_data.copy()
        if self._unicycle_rows and kernels.ENABLED:  # the same values, compiled
            c = np.empty((L.horizon, 3))
            a0 = np.zeros((3, 3))
            dynamics_values(
                plain(xb),
                plain(ub_),
                float(self.dt),
                a0,
                a_data,
                self._a_pos,
                self._b_pos,
                c,
            )
            c[0] += a0 @ x0
        else:
            A, B = self.model.jacobians(xb[:-1], ub_, self.dt)  # (N, nx, nx), (N, nx, nu)
            f = self.model.step(xb[:-1], ub_, self.dt)  # (N, nx)
            c = f - np.einsum("kab,kb->ka", A, xb[:-1]) - np.einsum("kab,kb->ka", B, ub_)
            c[0] += A[0] @ x0
            a_data[self._a_pos] = -A[1:, self._a_pat[:, 0], self._a_pat[:, 1]].ravel()
            a_data[self._b_pos] = -B[:, self._b_pat[:, 0], self._b_pat[:, 1]].ravel()
        A_mat = self.A_pattern.with_data(a_data)

        c_vals = self._c_values.copy()
        lower = self._lower.copy()
        upper = self._upper.copy()
        for term, slots, seg in self._row_terms:
            term.write_rows(L, slots, data, c_vals[seg], lower[slots.rows], upper[slots.rows])
        if kernels.ENABLED:
            c_data = np.empty(self.C_pattern.nnz)
            scatter(c_vals, self._c_position, c_data)
            C_mat = self.C_pattern.with_data(c_data)
        else:
            C_mat = self.C_pattern.csc(c_vals)

        q = np.zeros(L.n_variables)
        constant = 0.0
        for term, slots in zip(self.terms, self._slots, strict=True):
            constant += term.gradient(L, slots, data, q)
        # checked once, by the backend before its solve (see QuadraticProgram.assembled)
        return QuadraticProgram.assembled(
            P=self._P,
            q=q,
            A=A_mat,
            b=c.ravel(),
            C=C_mat,
            c_lower=lower,
            c_upper=upper,
            lb=self._lb,
            ub=self._ub,
            layout=L,
            constant=constant,
        )
