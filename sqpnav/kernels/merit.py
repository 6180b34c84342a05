"""The merit function of the default terms with the unicycle, in one compiled pass.

:func:`merit_into` computes what :func:`~sqpnav.sqp.reference_merit` computes for the
default terms (tracking, terminal, effort, rate, heading, the people's chance
constraint) and :class:`~sqpnav.models.Unicycle` — rollout, costs, exact chance
margins and their penalty — in one loop over the batch, the stages and the
obstacles: the rollout and the margins with the kernels of
:mod:`sqpnav.kernels.unicycle` and :mod:`sqpnav.kernels.chance` (bit-identical),
the terms' sums in the same order of terms (numpy sums in pairs, the kernel in
sequence: equal to about 1e-15 relative). :mod:`sqpnav.compiled_merit` decides
when it applies.
"""

from __future__ import annotations

import numpy as np

from sqpnav.kernels import jit
from sqpnav.kernels.chance import margins_into
from sqpnav.kernels.unicycle import rollout_into

__all__ = ["merit_into"]


@jit
def merit_into(
    x0: np.ndarray,
    U: np.ndarray,
    dt: float,
    ref: np.ndarray,
    goal: np.ndarray,
    u_prev: np.ndarray,
    th_ref: float,
    w_pos: float,
    w_term: float,
    w_ctrl: np.ndarray,
    w_rate: np.ndarray,
    w_head: float,
    mu: np.ndarray,
    ca: np.ndarray,
    cb: np.ndarray,
    cc: np.ndarray,
    radii: np.ndarray,
    z: np.ndarray,
    lam: float,
    quad: float,
    stage_w: np.ndarray,
    phi: np.ndarray,
    J: np.ndarray,
    margins: np.ndarray,
    states: np.ndarray,
) -> None:
    """Fill ``phi`` (B,), ``J`` (B,), ``margins`` (B, N, M), ``states`` (B, N+1, 3)."""
    B, N = U.shape[0], U.shape[1]
    M = mu.shape[1]
    rollout_into(x0, U, dt, states)
    margins_into(states[:, 1:, :2], mu, ca, cb, cc, radii, z, x0[:2], margins)
    for b in range(B):
        # --- costs, in the order of the default terms
        track = 0.0
        head = 0.0
        for k in range(N):
            ex = states[b, k + 1, 0] - ref[k, 0]
            ey = states[b, k + 1, 1] - ref[k, 1]
            track += ex * ex + ey * ey
            eh = states[b, k + 1, 2] - th_ref
            head += eh * eh
        gx = states[b, N, 0] - goal[0]
        gy = states[b, N, 1] - goal[1]
        e0 = 0.0
        e1 = 0.0
        r0 = 0.0
        r1 = 0.0
        for k in range(N):
            u0 = U[b, k, 0]
            u1 = U[b, k, 1]
            e0 += u0 * u0
            e1 += u1 * u1
            if k > 0:
                d0 = u0 - U[b, k - 1, 0]
                d1 = u1 - U[b, k - 1, 1]
                r0 += d0 * d0
                r1 += d1 * d1
        f0 = U[b, 0, 0] - u_prev[0]
        f1 = U[b, 0, 1] - u_prev[1]
        total = w_pos * track
        total = total + w_term * (gx * gx + gy * gy)
        total = total + w_ctrl[0] * e0
        total = total + w_ctrl[1] * e1
        total = total + w_rate[0] * (r0 + f0 * f0)
        total = total + w_rate[1] * (r1 + f1 * f1)
        total = total + w_head * head
        # --- the penalty of the chance margins
        pen = 0.0
        for k in range(N):
            per_stage = 0.0
            for j in range(M):
                m = margins[b, k, j]
                if m < 0.0:
                    viol = -m
                    per_stage += lam * viol + quad * viol * viol
            pen += per_stage * stage_w[k]
        J[b] = total
        phi[b] = total + pen
