"""Clarabel session backend: one interior-point workspace per pattern, data updated in place.

Clarabel solves ``min ½ zᵀPz + qᵀz`` s.t. ``K z + s = h``, ``s ∈ cones``
with ``P`` upper triangular. The planner QP is handed over as::

    [ A      ]        [ b           ]   zero cone        (dynamics)
    [ C_up   ]        [ c_upper_up  ]   nonnegative cone (finite upper sides)
    [ −C_lo  ] z + s = [ −c_lower_lo ]   nonnegative cone (finite lower sides)
    [ E_ub   ]        [ ub_fin      ]   nonnegative cone (finite upper bounds)
    [ −E_lb  ]        [ −lb_fin     ]   nonnegative cone (finite lower bounds)

The first solve for a pattern builds the solver with presolve, chordal
decomposition and the dropping of structural zeros switched off (Clarabel
refuses data updates otherwise); later solves call
``update(P=<upper-triangle data>, q=, A=<data>, b=)`` with the value arrays
in the fixed CSC order. Which sides are finite is part of the pattern: a QP
whose finite sides differ rebuilds the solver. Clarabel is an interior-point
method without warm starts, so the ``warm`` argument is accepted and ignored.
"""

from __future__ import annotations

import time
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sp

from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import CopyableSession, WarmStart, check_qp
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.structure import QPStructure, marked, stack_marked, upper_triangle
from sqpnav.solvers.tolerances import solver_options

__all__ = ["ClarabelSession", "clarabel_status"]

_STATUS = {
    "Solved": SolveStatus.SOLVED,
    "AlmostSolved": SolveStatus.SOLVED_INACCURATE,
    "PrimalInfeasible": SolveStatus.PRIMAL_INFEASIBLE,
    "AlmostPrimalInfeasible": SolveStatus.PRIMAL_INFEASIBLE,
    "DualInfeasible": SolveStatus.DUAL_INFEASIBLE,
    "AlmostDualInfeasible": SolveStatus.DUAL_INFEASIBLE,
    "MaxIterations": SolveStatus.MAX_ITERATIONS,
    "MaxTime": SolveStatus.TIME_LIMIT,
    "NumericalError": SolveStatus.NUMERICAL_ERROR,
    "InsufficientProgress": SolveStatus.NUMERICAL_ERROR,
    # the sessions' only callback is the planner's time limit (set_time_limit)
    "CallbackTerminated": SolveStatus.TIME_LIMIT,
    "Unsolved": SolveStatus.UNKNOWN,
}

#: settings the session needs for in-place data updates
_SESSION_SETTINGS: dict[str, Any] = {
    "verbose": False,
    "presolve_enable": False,
    "chordal_decomposition_enable": False,
    "input_sparse_dropzeros": False,
}


def clarabel_status(raw: str) -> SolveStatus:
    """Map Clarabel's status name (e.g. ``"AlmostSolved"``) to :class:`SolveStatus`."""
    return _STATUS.get(raw.split(".")[-1], SolveStatus.UNKNOWN)


class _Pattern:
    """Structure of the conic form and the maps from planner QP values into it."""

    def __init__(self, qp: QuadraticProgram) -> None:
        self.structure = QPStructure(qp)
        n = qp.n
        self.up = np.flatnonzero(np.isfinite(qp.c_upper))
        self.lo = np.flatnonzero(np.isfinite(qp.c_lower))
        self.ub = np.flatnonzero(np.isfinite(qp.ub))
        self.lb = np.flatnonzero(np.isfinite(qp.lb))
        self.P_triu, self.P_up_indices, self.P_up_indptr = upper_triangle(qp.P)
        # source vector: [A.data, C.data, −C.data, 1 (n), −1 (n)]
        nA, nC = qp.A.nnz, qp.C.nnz
        eye = sp.identity(n, format="csc")
        e0 = nA + 2 * nC
        self.perm, self.K_indices, self.K_indptr, self.K_shape = stack_marked(
            [
                marked(qp.A),
                marked(qp.C, nA)[self.up],
                marked(qp.C, nA + nC)[self.lo],
                marked(eye, e0)[self.ub],
                marked(eye, e0 + n)[self.lb],
            ]
        )
        self.n_eq = qp.A.shape[0]
        self.n_in = qp.C.shape[0]
        self.sizes = (self.up.size, self.lo.size, self.ub.size, self.lb.size)
        self._ones = np.ones(n)

    def matches(self, qp: QuadraticProgram) -> bool:
        """Whether ``qp`` has exactly this structure (see :class:`QPStructure`)."""
        return self.structure.matches(qp)

    def values(self, qp: QuadraticProgram) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Upper-triangle ``P`` data, ``K`` data and ``h`` for ``qp``."""
        Px = qp.P.data[self.P_triu]
        src = np.concatenate([qp.A.data, qp.C.data, -qp.C.data, self._ones, -self._ones])
        h = np.concatenate(
            [qp.b, qp.c_upper[self.up], -qp.c_lower[self.lo], qp.ub[self.ub], -qp.lb[self.lb]]
        )
        return Px, src[self.perm], h

    def cones(self) -> list[Any]:
        """Zero cone for the dynamics, one nonnegative cone for the rest."""
        return [clarabel.ZeroConeT(self.n_eq), clarabel.NonnegativeConeT(sum(self.sizes))]


class ClarabelSession(CopyableSession):
    """Persistent Clarabel solver for planner QPs.

    Parameters
    ----------
    preset : str
        Tolerance preset (see :mod:`sqpnav.solvers.tolerances`).
    options : dict, optional
        ``clarabel.DefaultSettings`` attributes overriding the preset.

    Attributes
    ----------
    setups : int
        How many times the solver was built (pattern changes and resets).
    """

    name = "clarabel"
    persistent = True
    #: interior point: primal/dual guesses are not used (the planner skips building them)
    uses_warm_start = False

    def __init__(self, preset: str = "default", options: dict[str, Any] | None = None) -> None:
        self.options = {
            **solver_options("clarabel", preset),
            **(options or {}),
            **_SESSION_SETTINGS,
        }
        self.setups = 0
        self._solver: Any = None
        self._pattern: _Pattern | None = None
        self._extra_limit: float | None = None

    def reset(self) -> None:
        """Drop the solver; the next solve builds it again."""
        self._solver = None
        self._pattern = None

    def set_time_limit(self, seconds: float | None) -> None:
        """Time limit [s] of the next solves, on top of the configured ``time_limit``.

        ``None`` removes it. Clarabel's settings are fixed once the solver is
        built, so the limit is a termination callback that stops the
        interior-point iterations once ``seconds`` have passed since the solve
        began (status ``InsufficientProgress`` or ``MaxTime``-like: a failed solve).
        """
        self._extra_limit = None if seconds is None else float(seconds)

    def _settings(self) -> Any:
        st = clarabel.DefaultSettings()
        for key, val in self.options.items():
            setattr(st, key, val)
        return st

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp`` (``warm`` is ignored: interior-point methods start from their own point)."""
        check_qp(qp)  # a malformed QP must not reach the solver (raises InputError)
        t0 = time.perf_counter()
        try:
            pat = self._pattern
            if self._solver is None or pat is None or not pat.matches(qp):
                pat = _Pattern(qp)
                Px, Kx, h = pat.values(qp)
                P = sp.csc_matrix((Px, pat.P_up_indices, pat.P_up_indptr), shape=qp.P.shape)
                K = sp.csc_matrix((Kx, pat.K_indices, pat.K_indptr), shape=pat.K_shape)
                self._solver = clarabel.DefaultSolver(P, qp.q, K, h, pat.cones(), self._settings())
                self._pattern = pat
                self.setups += 1
            else:
                Px, Kx, h = pat.values(qp)
                self._solver.update(P=Px, q=qp.q, A=Kx, b=h)
        except Exception as exc:
            self.reset()
            return QPResult.crashed(self.name, exc, setup_ms=(time.perf_counter() - t0) * 1e3)
        t1 = time.perf_counter()
        try:
            if self._extra_limit is not None:
                end = t1 + self._extra_limit
                self._solver.set_termination_callback(lambda _info: time.perf_counter() > end)
            else:
                self._solver.unset_termination_callback()
            sol = self._solver.solve()
        except Exception as exc:
            self.reset()
            return QPResult.crashed(
                self.name, exc, setup_ms=(t1 - t0) * 1e3, solve_ms=(time.perf_counter() - t1) * 1e3
            )
        t2 = time.perf_counter()
        raw = str(sol.status).split(".")[-1]
        status = clarabel_status(raw)
        z = np.asarray(sol.x, dtype=np.float64)
        if not np.all(np.isfinite(z)):
            status = SolveStatus.NUMERICAL_ERROR if status.ok else status
            z_out = None
        else:
            z_out = z
        if not status.ok:
            return QPResult(
                z_out,
                status,
                self.name,
                iterations=int(sol.iterations),
                setup_ms=(t1 - t0) * 1e3,
                solve_ms=(t2 - t1) * 1e3,
                raw_status=raw,
            )
        dual = np.asarray(sol.z, dtype=np.float64)
        ne = pat.n_eq
        nu_, nl, nub, nlb = pat.sizes
        o = ne
        y_in = np.zeros(pat.n_in)
        y_in[pat.up] += dual[o : o + nu_]
        o += nu_
        y_in[pat.lo] -= dual[o : o + nl]
        o += nl
        y_box = np.zeros(qp.n)
        y_box[pat.ub] += dual[o : o + nub]
        o += nub
        y_box[pat.lb] -= dual[o : o + nlb]
        return QPResult(
            z=z,
            status=status,
            solver=self.name,
            iterations=int(sol.iterations),
            setup_ms=(t1 - t0) * 1e3,
            solve_ms=(t2 - t1) * 1e3,
            y_eq=dual[:ne].copy(),
            y_ineq=y_in,
            y_box=y_box,
            raw_status=raw,
            extras={
                "objective": float(sol.obj_val),
                "primal_residual": float(sol.r_prim),
                "dual_residual": float(sol.r_dual),
            },
        )
