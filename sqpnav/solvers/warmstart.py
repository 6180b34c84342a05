"""Shifting a QP solution by one stage for the next control step."""

from __future__ import annotations

import numpy as np

from sqpnav.qp.layout import QPLayout
from sqpnav.solvers.base import WarmStart

__all__ = ["shift_warm_start"]


def _shift_blocks(v: np.ndarray, n_blocks: int, width: int) -> np.ndarray:
    """Drop the first of ``n_blocks`` blocks of ``width`` entries and repeat the last."""
    b = v.reshape(n_blocks, width)
    return np.concatenate([b[1:], b[-1:]]).ravel()


def shift_warm_start(warm: WarmStart | None, layout: QPLayout) -> WarmStart | None:
    """Primal (and dynamics-dual) guess for the next step: every stage moves one earlier.

    ``x_1..x_N → x_2..x_N, x_N``; likewise controls, slacks and the
    dynamics multipliers. The inequality and bound multipliers are kept only
    where their row layout is stage-wise too (chance rows and rate rows).
    Returns ``None`` when ``warm`` is ``None`` or does not fit ``layout``.
    """
    if warm is None or warm.z is None or warm.z.size != layout.n_variables:
        return None
    N, nx, nu, Mc = layout.horizon, layout.nx, layout.nu, layout.capacity
    xs, us, ss = layout.split(warm.z)
    z = layout.join(
        _shift_blocks(xs.ravel(), N, nx),
        _shift_blocks(us.ravel(), N, nu),
        _shift_blocks(ss.ravel(), N, Mc) if Mc else ss.ravel(),
        warm.z[layout.extra_slice],
    )
    y_eq = (
        _shift_blocks(warm.y_eq, N, nx)
        if warm.y_eq is not None and warm.y_eq.size == layout.n_eq
        else None
    )
    y_in = None
    if warm.y_ineq is not None and warm.y_ineq.size == layout.n_ineq:
        parts = [_shift_blocks(warm.y_ineq[: layout.n_chance], N, Mc) if Mc else warm.y_ineq[:0]]
        if layout.n_rate:
            rate = warm.y_ineq[layout.n_chance : layout.n_chance + layout.n_rate]
            parts.append(_shift_blocks(rate, N, nu))
        parts.append(warm.y_ineq[layout.n_chance + layout.n_rate :])
        y_in = np.concatenate(parts)
    y_box = None
    if warm.y_box is not None and warm.y_box.size == layout.n_variables:
        bx, bu, bs = layout.split(warm.y_box)
        y_box = layout.join(
            _shift_blocks(bx.ravel(), N, nx),
            _shift_blocks(bu.ravel(), N, nu),
            _shift_blocks(bs.ravel(), N, Mc) if Mc else bs.ravel(),
            warm.y_box[layout.extra_slice],
        )
    return WarmStart(z, y_eq, y_in, y_box)
