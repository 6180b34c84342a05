"""Summary statistics of ``sqpnav bench qp``.

The residuals of a solve are :meth:`QPResult.residuals
<sqpnav.solvers.status.QPResult.residuals>` (defined once in
:mod:`sqpnav.solvers.verification`, shared with the planner's check of every
solution). A solve *succeeds* when the solver reports it solved (inaccurate does not
count, as qpsolvers' ``found``) and each residual is within the preset's
tolerance ``ε`` relative to the size of the terms it is made of::

    r_p ≤ ε·(1 + max(‖Az‖, ‖b‖, ‖Cz‖, ‖z‖ over bounded entries))
    r_d ≤ ε·(1 + max(‖Pz‖, ‖q‖, ‖Aᵀy_eq‖, ‖Cᵀy_ineq‖, ‖y_box‖))
    r_g ≤ ε·(1 + max(|zᵀPz|, |qᵀz|, |bᵀy_eq|, |Σ u·y⁺ − l·y⁻|))

(OSQP's own criterion has this shape; the gap scale is Clarabel's.) A
success is *correct* when the objective is within ``10·ε`` of the reference
(relative to ``1 + |objective|``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["percentile", "shifted_geometric_mean"]


def shifted_geometric_mean(values: Sequence[float], shift: float) -> float:
    """``exp(mean(log(v + shift))) − shift`` (qpbenchmark's runtime aggregate).

    The shift keeps very small values from dominating the mean.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return math.nan
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def percentile(values: Sequence[float], q: float) -> float:
    """``q``-th percentile (linear interpolation; ``nan`` when empty)."""
    v = np.asarray(values, dtype=np.float64)
    return float(np.percentile(v, q)) if v.size else math.nan
