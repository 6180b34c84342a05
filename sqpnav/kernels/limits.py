"""The planner's test of a control sequence against the box and rate limits, compiled.

:func:`within_box_rate` is the box and rate part of
:meth:`ControlLimits.within <sqpnav.planner.limits.ControlLimits.within>` (the
check of every returned plan), with the same comparisons in float64: the same
verdict.
"""

from __future__ import annotations

import numpy as np

from sqpnav.kernels import jit

__all__ = ["within_box_rate"]


@jit
def within_box_rate(
    controls: np.ndarray,
    previous_control: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    rate: np.ndarray,
) -> bool:
    """Whether controls (N, nu) lie in ``[lower, upper]`` and within ``rate`` of their predecessor.

    ``u_0``'s predecessor is ``previous_control`` (nu,); where that one's window
    ``[u_{−1} − rate, u_{−1} + rate]`` misses the box, ``u_0`` must be the bound
    nearest to it, exactly.
    """
    n, nu = controls.shape[0], controls.shape[1]
    for k in range(n):
        for i in range(nu):
            c = controls[k, i]
            if not (c >= lower[i] and c <= upper[i]):
                return False
    for k in range(n):
        for i in range(nu):
            c = controls[k, i]
            p = previous_control[i] if k == 0 else controls[k - 1, i]
            if c >= p - rate[i] and c <= p + rate[i]:
                continue
            if k == 0:  # u_{-1}'s window misses the box: u_0 must be the nearest bound
                low = previous_control[i] - rate[i]
                high = previous_control[i] + rate[i]
                if (low > upper[i] and c == upper[i]) or (high < lower[i] and c == lower[i]):
                    continue
            return False
    return True
