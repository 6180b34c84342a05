"""The unicycle's rollout and linearization, compiled (:class:`~sqpnav.models.Unicycle`).

:func:`rollout_into` is :meth:`Unicycle.rollout <sqpnav.models.Unicycle.rollout>`'s
recursion (the heading by a cumulative sum of ``dt·ω``… exactly: ``θ_k = θ_0 +
dt·Σω``, the positions ``p_k = p_0 + dt·Σ v·(cos θ, sin θ)``), bit-identical to it;
:func:`dynamics_values` writes the QP's dynamics rows of
:meth:`QPBuilder.build <sqpnav.qp.QPBuilder.build>` — the entries ``−A_k``,
``−B_k`` of :meth:`Unicycle.jacobians <sqpnav.models.Unicycle.jacobians>` at
their CSC positions and the offsets ``c_k = f(x̄_k, ū_k) − A_k x̄_k − B_k ū_k``
(``c_0`` plus ``A_0 x_0``, added by the caller) — with the same arithmetic in
the same order. :func:`steer_into` is the unicycle's pursuit rollout
(:meth:`Unicycle.steer <sqpnav.models.Unicycle.steer>`) with the same scalar
arithmetic, except that the distance is the C library's ``hypot``, which differs
from Python's ``math.hypot`` in the last bit in a fraction of the cases.
"""

from __future__ import annotations

import math

import numpy as np

from sqpnav.kernels import jit

__all__ = ["dynamics_values", "rollout_into", "steer_into"]


@jit
def rollout_into(x0: np.ndarray, U: np.ndarray, dt: float, states: np.ndarray) -> None:
    """States (B, N+1, 3) of controls (B, N, 2) from ``x0`` (3,), written into ``states``."""
    B, N = U.shape[0], U.shape[1]
    for b in range(B):
        states[b, 0, 0] = x0[0]
        states[b, 0, 1] = x0[1]
        states[b, 0, 2] = x0[2]
        sw = 0.0
        sx = 0.0
        sy = 0.0
        for k in range(N):
            th = states[b, k, 2]
            v = U[b, k, 0]
            sx += v * math.cos(th)
            sy += v * math.sin(th)
            sw += U[b, k, 1]
            states[b, k + 1, 0] = x0[0] + dt * sx
            states[b, k + 1, 1] = x0[1] + dt * sy
            states[b, k + 1, 2] = x0[2] + dt * sw


@jit
def dynamics_values(
    xb: np.ndarray,
    ub: np.ndarray,
    dt: float,
    a0: np.ndarray,
    a_data: np.ndarray,
    a_pos: np.ndarray,
    b_pos: np.ndarray,
    c: np.ndarray,
) -> None:
    """Dynamics entries into ``a_data`` (CSC order), offsets ``c`` (N, 3) without ``A_0 x_0``.

    ``xb`` (N+1, 3) nominal states (only ``x̄_0..x̄_{N−1}`` are read), ``ub``
    (N, 2) nominal controls; ``a0`` (3, 3), zero on entry, receives ``A_0``
    (the caller adds ``A_0 x_0`` to ``c_0``); ``a_pos`` holds the
    CSC positions of ``−A_k`` (k = 1..N−1, entries ``(0,0), (1,1), (2,2), (0,2),
    (1,2)`` of :meth:`~sqpnav.models.Unicycle.a_pattern`), ``b_pos`` those of
    ``−B_k`` (k = 0..N−1, entries ``(0,0), (1,0), (2,1)``).
    """
    N = ub.shape[0]
    for k in range(N):
        px = xb[k, 0]
        py = xb[k, 1]
        th = xb[k, 2]
        v = ub[k, 0]
        w = ub[k, 1]
        co = math.cos(th)
        si = math.sin(th)
        a02 = -dt * v * si
        a12 = dt * v * co
        b00 = dt * co
        b10 = dt * si
        # f − A x̄ − B ū with A = [[1, 0, a02], [0, 1, a12], [0, 0, 1]],
        # B = [[b00, 0], [b10, 0], [0, dt]]
        f0 = px + dt * v * co
        f1 = py + dt * v * si
        f2 = th + dt * w
        ax0 = 1.0 * px + 0.0 * py + a02 * th
        ax1 = 0.0 * px + 1.0 * py + a12 * th
        ax2 = 0.0 * px + 0.0 * py + 1.0 * th
        bu0 = b00 * v + 0.0 * w
        bu1 = b10 * v + 0.0 * w
        bu2 = 0.0 * v + dt * w
        c0 = f0 - ax0 - bu0
        c1 = f1 - ax1 - bu1
        c2 = f2 - ax2 - bu2
        if k == 0:  # the caller adds A_0 x_0 (numpy's matrix product, whose sums differ)
            a0[0, 0] = 1.0
            a0[1, 1] = 1.0
            a0[2, 2] = 1.0
            a0[0, 2] = a02
            a0[1, 2] = a12
        else:
            i = 5 * (k - 1)
            a_data[a_pos[i]] = -1.0
            a_data[a_pos[i + 1]] = -1.0
            a_data[a_pos[i + 2]] = -1.0
            a_data[a_pos[i + 3]] = -a02
            a_data[a_pos[i + 4]] = -a12
        c[k, 0] = c0
        c[k, 1] = c1
        c[k, 2] = c2
        i = 3 * k
        a_data[b_pos[i]] = -b00
        a_data[b_pos[i + 1]] = -b10
        a_data[b_pos[i + 2]] = -dt


@jit
def steer_into(
    x0: np.ndarray,
    targets: np.ndarray,
    speed: float,
    previous_control: np.ndarray,
    dt: float,
    rate: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    gain: float,
    pass_radius: float,
    out: np.ndarray,
) -> None:
    """Pursuit controls (N, 2) through the way points ``targets`` (T, 2) [m], into ``out``.

    From the pose ``x0`` (3,) and the last control ``previous_control`` (2,): at
    each stage the first way point not within ``pass_radius`` [m] (never past the
    last), ``ω = gain·error`` and ``v = min(speed, distance/dt)·cos⁺(error)``, each
    clipped to ``rate`` (2,) around the last control, then to ``[lower, upper]``;
    the pose moves along its heading, then turns.
    """
    px, py, th = x0[0], x0[1], x0[2]
    lv, lw = previous_control[0], previous_control[1]
    rv, rw = rate[0], rate[1]
    vlo, wlo = lower[0], lower[1]
    vhi, whi = upper[0], upper[1]
    last = targets.shape[0] - 1
    ti = 0
    two_pi = 2.0 * math.pi
    for k in range(out.shape[0]):
        while ti < last and math.hypot(targets[ti, 0] - px, targets[ti, 1] - py) < pass_radius:
            ti += 1
        dx, dy = targets[ti, 0] - px, targets[ti, 1] - py
        err = (math.atan2(dy, dx) - th + math.pi) % two_pi - math.pi
        v = min(speed, math.hypot(dx, dy) / dt) * max(0.0, math.cos(err))
        v = min(max(min(max(v, lv - rv), lv + rv), vlo), vhi)
        w = min(max(min(max(gain * err, lw - rw), lw + rw), wlo), whi)
        out[k, 0] = v
        out[k, 1] = w
        lv, lw = v, w
        px, py, th = px + dt * v * math.cos(th), py + dt * v * math.sin(th), th + dt * w
