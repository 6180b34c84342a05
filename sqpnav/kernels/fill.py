"""One SQP iteration's QP values for the default terms and the unicycle, in one compiled pass.

:func:`default_fill` computes what ``ConstraintData.halfspaces`` followed by
:meth:`QPBuilder.build <sqpnav.qp.builder.QPBuilder.build>` computes when the
builder's terms are the default ones (:func:`~sqpnav.terms.default_terms`: reference
tracking, terminal cost, control effort, control rate, heading, the Gaussian chance
constraints, the rate limit) and the model is :class:`~sqpnav.models.Unicycle`
(:class:`~sqpnav.qp.default_fill.DefaultFill` checks that and prepares the fixed
positions): the chance rows' half-spaces at the nominal positions (the direction rule
of :func:`~sqpnav.kernels.chance.halfspaces_into`), the dynamics rows
(:func:`~sqpnav.kernels.unicycle.dynamics_values`), the chance rows' normals and
right-hand sides written straight into the CSC data and the row bounds, the rate
rows' bounds around the previous control, the cost gradient ``q`` and constant of
every cost term — the same operations as the terms', so the values are the numpy
path's bit for bit (the two sums whose order numpy chooses, ``A_0 x_0`` and the cost
constant, are left to the caller's numpy).
"""

from __future__ import annotations

import numpy as np

from sqpnav.kernels import jit
from sqpnav.kernels.chance import halfspace
from sqpnav.kernels.unicycle import dynamics_values

__all__ = ["default_fill"]


@jit
def default_fill(
    x0: np.ndarray,
    states: np.ndarray,
    controls: np.ndarray,
    dt: float,
    mu: np.ndarray,
    ca: np.ndarray,
    cb: np.ndarray,
    cc: np.ndarray,
    radii: np.ndarray,
    z: np.ndarray,
    backoff: float,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    heading: float,
    weights: np.ndarray,
    a_template: np.ndarray,
    a_pos: np.ndarray,
    b_pos: np.ndarray,
    c_template: np.ndarray,
    normal_pos: np.ndarray,
    lower_template: np.ndarray,
    upper_template: np.ndarray,
    q_template: np.ndarray,
    state_cols: np.ndarray,
    rows: np.ndarray,
    a_data: np.ndarray,
    b: np.ndarray,
    c_data: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    q: np.ndarray,
    a0: np.ndarray,
) -> None:
    """Write one iteration's QP values into the output arrays (see the module docstring).

    Parameters
    ----------
    x0, states, controls : ndarray
        The state (3,) and the linearization point: states (N+1, 3), controls (N, 2).
    dt : float
        Step length [s].
    mu, ca, cb, cc : ndarray
        Stage-major means (N, M, 2) and covariance entries ``Σ_00, Σ_01, Σ_11`` (N, M)
        of the M present obstacles.
    radii, z : ndarray
        Safety radii (M,) [m] and ``Φ⁻¹(1 − δ)`` (N, M).
    backoff : float
        [m] added to every chance row's offset.
    reference, goal, previous_control : ndarray
        (N, 2) [m], (2,) [m], (2,) [m/s, rad/s].
    heading : float
        The heading term's target [rad].
    weights : ndarray
        (5,): the tracking, terminal, rate (v, ω) and heading weights.
    a_template, a_pos, b_pos : ndarray
        The constant entries of ``A`` (nnz_A,) and the CSC positions of ``−A_k``,
        ``−B_k`` (see :func:`~sqpnav.kernels.unicycle.dynamics_values`).
    c_template, normal_pos : ndarray
        The constant CSC data of ``C`` (nnz_C,) and the CSC positions (2, N, Mc) of the
        chance rows' ``n_x``, ``n_y`` entries (capacity Mc ≥ M).
    lower_template, upper_template, q_template : ndarray
        The declared row bounds (n_ineq,) and the constant part of ``q`` (n,) (the
        slack penalty).
    state_cols : ndarray
        (N, 3) int64: the column of ``x_{k+1}[i]``.
    rows : ndarray
        (4,) int64: the chance rows' first row, Mc, the rate rows' first row (−1:
        none) and the column of ``u_0[0]``.
    a_data, b, c_data, lower, upper, q, a0 : ndarray
        The outputs: (nnz_A,), (3N,) without ``A_0 x_0``, (nnz_C,), (n_ineq,) twice,
        (n,), and (3, 3), zero on entry, which receives ``A_0``. The caller adds
        ``A_0 x_0`` to ``b[:3]`` and computes the cost constant with numpy's
        products and sums, as the builder does, so that every value is the
        builder's bit for bit.
    """
    N = controls.shape[0]
    M = mu.shape[1]
    # dynamics rows: x_{k+1} − A_k x_k − B_k u_k = c_k (the caller adds A_0 x_0 to c_0)
    a_data[:] = a_template
    dynamics_values(states, controls, dt, a0, a_data, a_pos, b_pos, b.reshape((N, 3)))
    # chance rows: normals into C's data, offsets (+ backoff) into the lower bounds
    c_data[:] = c_template
    lower[:] = lower_template
    upper[:] = upper_template
    chance0, capacity, rate0, u0 = rows[0], rows[1], rows[2], rows[3]
    for k in range(N):
        px = states[k + 1, 0]
        py = states[k + 1, 1]
        for j in range(M):
            nx, ny, offset = halfspace(
                px, py, mu[k, j, 0], mu[k, j, 1], ca[k, j], cb[k, j], cc[k, j], radii[j],
                z[k, j], x0,
            )  # fmt: skip
            c_data[normal_pos[0, k, j]] = nx
            c_data[normal_pos[1, k, j]] = ny
            lower[chance0 + k * capacity + j] = offset + backoff
    if rate0 >= 0:  # the first rate rows bound u_0 − u_{−1}
        for i in range(2):
            lower[rate0 + i] += previous_control[i]
            upper[rate0 + i] += previous_control[i]
    # the cost gradient, term by term as the terms write it
    q[:] = q_template
    g_track = -2.0 * weights[0]
    for k in range(N):
        q[state_cols[k, 0]] += g_track * reference[k, 0]
        q[state_cols[k, 1]] += g_track * reference[k, 1]
    g_goal = 2.0 * weights[1]
    q[state_cols[N - 1, 0]] -= g_goal * goal[0]
    q[state_cols[N - 1, 1]] -= g_goal * goal[1]
    for i in range(2):
        q[u0 + i] += -2.0 * weights[2 + i] * previous_control[i]
    g_head = -2.0 * weights[4] * heading
    for k in range(N):
        q[state_cols[k, 2]] += g_head
