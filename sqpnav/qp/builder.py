"""Vectorized assembly of the planner QP into a fixed sparsity pattern."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from sqpnav.config import CostWeights
from sqpnav.models.base import DynamicsModel
from sqpnav.qp.layout import QPLayout
from sqpnav.qp.pattern import SparsePattern
from sqpnav.qp.problem import QuadraticProgram

__all__ = ["QPBuilder", "StepData"]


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


class QPBuilder:
    """Builds the sparsity patterns once and fills values per iteration.

    Parameters
    ----------
    layout : QPLayout
    model : DynamicsModel
    dt : float
        Step length [s].
    weights : CostWeights
    u_lower, u_upper : (nu,)
        Control bounds.
    rate_limit : (nu,)
        Max ``|u_k − u_{k−1}|`` per step (``inf`` entries disable a bound;
        only used when ``layout.rate_rows``).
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
    ) -> None:
        self.layout = L = layout
        self.model = model
        self.dt = dt
        self.weights = w = weights
        N, nx, nu, Mc = L.horizon, L.nx, L.nu, L.capacity
        self._a_pat = np.array(model.a_pattern(), dtype=np.int64).reshape(-1, 2)
        self._b_pat = np.array(model.b_pattern(), dtype=np.int64).reshape(-1, 2)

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

        # --- inequalities: chance rows (k, j), then rate rows ---------------------
        kk, jj = np.meshgrid(np.arange(1, N + 1), np.arange(Mc), indexing="ij")
        ch_row = ((kk - 1) * Mc + jj).ravel()
        rows = [ch_row, ch_row, ch_row]
        cols = [L.state_col(kk, 0).ravel(), L.state_col(kk, 1).ravel(), L.slack_col(kk, jj).ravel()]
        if L.rate_rows:
            r0 = L.n_chance
            rr = (r0 + nu * k_all[:, None] + np.arange(nu)).ravel()
            rows.append(rr)
            cols.append(L.control_col(k_all[:, None], np.arange(nu)).ravel())
            k1 = np.arange(1, N)
            rows.append((r0 + nu * k1[:, None] + np.arange(nu)).ravel())
            cols.append(L.control_col(k1[:, None] - 1, np.arange(nu)).ravel())
        self.C_pattern = SparsePattern(
            np.concatenate(rows), np.concatenate(cols), (L.n_ineq, L.n_variables)
        )
        self._n_ch = ch_row.size
        c_vals = np.zeros(self.C_pattern.nnz)
        c_vals[2 * self._n_ch : 3 * self._n_ch] = 1.0  # slack coefficients
        if L.rate_rows:
            n_r = nu * N
            c_vals[3 * self._n_ch : 3 * self._n_ch + n_r] = 1.0
            c_vals[3 * self._n_ch + n_r :] = -1.0

        # --- cost: P constant for fixed weights ----------------------------------
        self.P_pattern, p_vals = self._cost_hessian()
        # P and the bounds are the same in every QP: shared, read-only
        self._P = self.P_pattern.csc(p_vals)
        for arr in (self._P.data, self._P.indices, self._P.indptr):
            arr.setflags(write=False)

        # --- bounds ---------------------------------------------------------------
        lb = np.full(L.n_variables, -np.inf)
        ub = np.full(L.n_variables, np.inf)
        lb[L.control_slice] = np.tile(u_lower, N)
        ub[L.control_slice] = np.tile(u_upper, N)
        lb[L.slack_slice] = 0.0
        lb.setflags(write=False)
        ub.setflags(write=False)
        self._lb, self._ub = lb, ub

        # --- per-build templates: constant values in CSC order, where the rest goes
        pos = self.A_pattern.position
        self._a_data = np.zeros(self.A_pattern.nnz)
        self._a_data[pos[: self._n_id]] = 1.0
        self._a_pos = pos[self._n_id : self._n_id + self._n_a]  # −A_k entries, k = 1..N−1
        self._b_pos = pos[self._n_id + self._n_a :]  # −B_k entries, k = 0..N−1
        self._c_data = self.C_pattern.data(c_vals)  # slack and rate coefficients; normals 0
        self._c_pos = self.C_pattern.position[: 2 * self._n_ch].reshape(2, N, Mc)
        rate = np.tile(np.asarray(rate_limit, dtype=np.float64), N) if L.rate_rows else np.zeros(0)
        self._lower = np.concatenate([np.zeros(N * Mc), -rate])
        self._upper = np.concatenate([np.full(N * Mc, np.inf), rate])
        q = np.zeros(L.n_variables)
        q[L.slack_slice] = w.slack_linear
        self._q = q
        self._rate_w = np.asarray(w.rate, dtype=np.float64)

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
        L, w = self.layout, self.weights
        N, nu = L.horizon, L.nu
        k_all = np.arange(1, N + 1)
        pos_cols = L.state_col(k_all[:, None], np.arange(2)).ravel()
        pos_w = np.full((N, 2), 2.0 * w.position)
        pos_w[-1] += 2.0 * w.terminal
        # controls: effort + rate (u_k − u_{k−1})² for k = 0..N−1 (u_{−1} fixed)
        ctrl = np.asarray(w.control)
        rate = np.asarray(w.rate)
        diag_u = np.tile(2.0 * ctrl, (N, 1)) + 2.0 * rate[None, :] * np.where(
            np.arange(N)[:, None] < N - 1, 2.0, 1.0
        )
        u_cols = L.control_col(np.arange(N)[:, None], np.arange(nu)).ravel()
        k1 = np.arange(1, N)
        off_r = L.control_col(k1[:, None], np.arange(nu)).ravel()
        off_c = L.control_col(k1[:, None] - 1, np.arange(nu)).ravel()
        off_v = np.tile(-2.0 * rate, N - 1)
        s_cols = np.arange(L.slack_slice.start, L.slack_slice.stop)
        heading_cols = L.state_col(k_all, 2)
        rows = np.concatenate([pos_cols, heading_cols, u_cols, off_r, off_c, s_cols])
        cols = np.concatenate([pos_cols, heading_cols, u_cols, off_c, off_r, s_cols])
        vals = np.concatenate(
            [
                pos_w.ravel(),
                np.full(N, 2.0 * w.heading),
                diag_u.ravel(),
                off_v,
                off_v,
                np.full(s_cols.size, 2.0 * w.slack_quadratic),
            ]
        )
        pattern = SparsePattern(rows, cols, (L.n_variables, L.n_variables))
        return pattern, vals

    @property
    def P(self) -> sp.csc_matrix:
        """The constant cost Hessian (csc, symmetric; a copy)."""
        return self._P.copy()

    def build(self, data: StepData) -> QuadraticProgram:
        """Assemble the QP for one iteration (new value arrays; patterns shared).

        No Python loop over stages or obstacles: values are written with numpy.
        """
        L, w = self.layout, self.weights
        N, nx, nu = L.horizon, L.nx, L.nu
        xb, ub_, x0 = data.nominal_states, data.nominal_controls, data.x0
        A, B = self.model.jacobians(xb[:-1], ub_, self.dt)  # (N, nx, nx), (N, nx, nu)
        f = self.model.step(xb[:-1], ub_, self.dt)  # (N, nx)
        c = f - np.einsum("kab,kb->ka", A, xb[:-1]) - np.einsum("kab,kb->ka", B, ub_)
        c[0] += A[0] @ x0
        a_data = self._a_data.copy()
        a_data[self._a_pos] = -A[1:, self._a_pat[:, 0], self._a_pat[:, 1]].ravel()
        a_data[self._b_pos] = -B[:, self._b_pat[:, 0], self._b_pat[:, 1]].ravel()
        A_mat = self.A_pattern.with_data(a_data)

        M = data.normals.shape[1]
        c_data = self._c_data.copy()  # padded slots keep zero normals
        c_data[self._c_pos[0, :, :M]] = data.normals[..., 0]
        c_data[self._c_pos[1, :, :M]] = data.normals[..., 1]
        C_mat = self.C_pattern.with_data(c_data)
        lower = self._lower.copy()
        lower[: self._n_ch].reshape(N, L.capacity)[:, :M] = data.offsets
        upper = self._upper.copy()
        if L.rate_rows:  # |u_0 − u_{−1}| ≤ rate
            lower[self._n_ch : self._n_ch + nu] += data.previous_control
            upper[self._n_ch : self._n_ch + nu] += data.previous_control

        q = self._q.copy()
        ref = data.reference
        qx = q[L.state_slice].reshape(N, nx)
        qx[:, :2] = (-2.0 * w.position) * ref
        qx[-1, :2] -= (2.0 * w.terminal) * data.goal
        qx[:, 2] = -2.0 * w.heading * data.heading_reference
        u_prev = data.previous_control
        cs = L.control_slice.start
        q[cs : cs + nu] = -2.0 * self._rate_w * u_prev  # rate term of u_0 − u_{−1}
        g = data.goal
        constant = (
            w.position * float((ref * ref).sum())
            + w.terminal * float(g @ g)
            + float(self._rate_w @ (u_prev * u_prev))
            + w.heading * N * data.heading_reference**2
        )
        return QuadraticProgram(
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
