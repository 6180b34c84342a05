"""What a time-limited QP iterate may be used for.

A solver stopped by its time limit (OSQP's ``time_limit``, Clarabel's
termination callback, ProxQP's iteration cap from the time left) returns its
last iterate, which is not a solution: ADMM's iterate violates the rows by
its primal residual and is suboptimal by its dual residual. The planner's rule
(``docs/planner.md``, "Deadline per backend"):

1. the iterate is completed where that is exact: every variable is projected
   onto its bounds (controls within their limits, slacks ``σ ≥ 0``), then each
   chance row's slack is raised to the smallest value that meets its row
   (``σ_kj`` appears in row ``kj`` alone, with coefficient 1, so this changes
   no other row);
2. the completed point is used as an inexact solution when every row group —
   dynamics, chance rows, control-rate rows, bounds — is within the
   verification tolerance, the test every solution passes
   (:func:`~sqpnav.solvers.verification.check_solution`); else it stays a
   failed solve.

Optimality is not required: SQP takes the point as a step direction, the line
search accepts a step only when the exact merit does not increase, and the
margins the plan reports are those of the nonlinear rollout. So an inexact
step can be a worse step than the solution, never an unverified plan.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.verification import check_solution, finite_vector

__all__ = ["completed_iterate", "inexact_solution"]


def completed_iterate(qp: QuadraticProgram, z: np.ndarray) -> np.ndarray:
    """``z`` (n,) projected onto the bounds, each chance row's slack raised to meet its row.

    Returns a new array; ``z`` is not modified. The chance rows are the first
    ``qp.layout.n_chance`` rows of ``qp.C``, row ``r`` holding slack ``r`` of
    ``qp.layout.slack_slice`` with coefficient 1 (:class:`~sqpnav.qp.QPLayout`),
    and only a lower side.
    """
    out = np.clip(z, qp.lb, qp.ub)
    n_ch = qp.layout.n_chance
    if n_ch:
        rows = qp.C[:n_ch] @ out
        slack = qp.layout.slack_slice
        out[slack] += np.maximum(qp.c_lower[:n_ch] - rows, 0.0)
    return out


def inexact_solution(res: QPResult, qp: QuadraticProgram, tolerance: float) -> QPResult | None:
    """The time-limited ``res`` as an inexact solution of ``qp``, or ``None`` when it may not be.

    ``res`` must have status ``TIME_LIMIT`` and a finite iterate ``z`` (n,);
    the result has the completed iterate (:func:`completed_iterate`), status
    ``SOLVED_INACCURATE``, ``extras["inexact"] = True`` and the multipliers of
    ``res`` (a warm start for the next solve). ``tolerance``: the relative
    primal tolerance of :func:`~sqpnav.solvers.verification.check_solution`.
    """
    if res.status is not SolveStatus.TIME_LIMIT or not finite_vector(res.z, qp.n):
        return None
    assert res.z is not None
    z = completed_iterate(qp, res.z)
    if check_solution(qp, z, tolerance):
        return None
    raw = res.raw_status if isinstance(res.raw_status, str) else ""
    return replace(
        res,
        z=z,
        status=SolveStatus.SOLVED_INACCURATE,
        raw_status=f"{raw or 'time limit'}: inexact iterate (primal residual within tolerance)",
        extras={**res.extras, "inexact": True},
    )
