"""OSQP session backend: one workspace per sparsity pattern, values updated in place.

OSQP solves ``min ½ zᵀPz + qᵀz`` s.t. ``l ≤ K z ≤ u`` with ``P`` upper
triangular. The planner QP is handed over in the form qpsolvers builds::

    K = [C_up; −C_lo; A; I],   l = [−inf; −inf; b; lb],   u = [c_upper; −c_lower; b; ub]

with ``C_up`` / ``C_lo`` the rows of ``C`` whose upper / lower side is finite
and ``I`` one identity row per variable (see ``_Pattern``). The first call for a pattern
runs ``setup``; every later call with the same pattern only writes values:
``update(Px=, Ax=, q=, l=, u=)`` in the fixed CSC order, then
``warm_start(x=, y=)`` from the given :class:`~sqpnav.solvers.base.WarmStart`
(or a cold start from zero and the initial ρ when none is given, so the start
never depends on what the session solved before; the Ruiz scaling is the one
computed at setup). A different layout, shape, sparsity
pattern or set of bounded variables rebuilds the workspace.
"""

from __future__ import annotations

import math
import time
import warnings
from types import SimpleNamespace
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import CopyableSession, WarmStart, check_qp, usable_warm_start
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.structure import QPStructure, marked, stack_marked, upper_triangle
from sqpnav.solvers.tolerances import solver_options

__all__ = ["OsqpSession", "osqp_status"]

#: OSQP's status values (``osqp.SolverStatus``, documented at
#: osqp.org/docs/interfaces/status_values.html) → SolveStatus; the inaccurate
#: infeasibility certificates are failures, not inaccurate solutions
_STATUS_VAL = {
    1: SolveStatus.SOLVED,  # OSQP_SOLVED
    2: SolveStatus.SOLVED_INACCURATE,  # OSQP_SOLVED_INACCURATE
    3: SolveStatus.PRIMAL_INFEASIBLE,  # OSQP_PRIMAL_INFEASIBLE
    4: SolveStatus.PRIMAL_INFEASIBLE,  # OSQP_PRIMAL_INFEASIBLE_INACCURATE
    5: SolveStatus.DUAL_INFEASIBLE,  # OSQP_DUAL_INFEASIBLE
    6: SolveStatus.DUAL_INFEASIBLE,  # OSQP_DUAL_INFEASIBLE_INACCURATE
    7: SolveStatus.MAX_ITERATIONS,  # OSQP_MAX_ITER_REACHED
    8: SolveStatus.TIME_LIMIT,  # OSQP_TIME_LIMIT_REACHED
    9: SolveStatus.NUMERICAL_ERROR,  # OSQP_NON_CVX
    10: SolveStatus.UNKNOWN,  # OSQP_SIGINT
    11: SolveStatus.UNKNOWN,  # OSQP_UNSOLVED
}


def osqp_status(status_val: int) -> SolveStatus:
    """Map OSQP's integer status value (``info.status_val``) to :class:`SolveStatus`.

    Unknown values are ``UNKNOWN`` (never a success).
    """
    try:
        return _STATUS_VAL.get(int(status_val), SolveStatus.UNKNOWN)
    except (TypeError, ValueError):
        return SolveStatus.UNKNOWN


#: option names that OSQP 1.x renamed (qpsolvers-style names are accepted)
_RENAMED = {"polish": "polishing", "warm_start": "warm_starting"}

#: settings fixed by the session. OSQP 1.x's defaults are kept otherwise: they
#: are deterministic (``adaptive_rho=1`` adapts ρ every 50 iterations, not by
#: time) and give the same iterates as a one-shot solve of the same QP
#: OSQP's own default time limit [s] (``1e10``: none)
_NO_TIME_LIMIT = 1e10
#: the smallest time limit [s] handed to OSQP (its ``0`` means no limit)
_MIN_TIME_LIMIT = 1e-6
_SESSION_DEFAULTS: dict[str, Any] = {"verbose": False, "warm_starting": True}


class _Pattern:
    """The structure a workspace was built for, and the index maps derived from it.

    Rows, in order: ``C_up`` (rows of ``C`` with a finite upper side),
    ``−C_lo`` (finite lower side, negated), ``A`` (dynamics), ``I`` (every
    variable). This is the form :mod:`qpsolvers` hands to OSQP, so a cold
    session solve takes exactly the iterates of a one-shot qpsolvers solve
    (a different row order changes OSQP's scaling and, through it, whether
    solution polishing succeeds).
    """

    def __init__(self, qp: QuadraticProgram) -> None:
        self.structure = QPStructure(qp)
        n = qp.n
        self.n = n
        self.up = np.flatnonzero(np.isfinite(qp.c_upper))
        self.lo = np.flatnonzero(np.isfinite(qp.c_lower))
        self.P_triu, self.P_up_indices, self.P_up_indptr = upper_triangle(qp.P)
        # source vector: [C.data, −C.data, A.data, 1 (n)]
        nC, nA = qp.C.nnz, qp.A.nnz
        self.perm, self.K_indices, self.K_indptr, self.K_shape = stack_marked(
            [
                marked(qp.C)[self.up],
                marked(qp.C, nC)[self.lo],
                marked(qp.A, 2 * nC),
                marked(sp.identity(n, format="csc"), 2 * nC + nA),
            ]
        )
        self.n_up, self.n_lo = self.up.size, self.lo.size
        self.n_eq, self.n_in = qp.A.shape[0], qp.C.shape[0]
        self.m = self.n_up + self.n_lo + self.n_eq + n
        self._ones = np.ones(n)
        self._neg_inf = np.full(self.n_up + self.n_lo, -np.inf)

    def values(
        self, qp: QuadraticProgram
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``P`` upper-triangle data, ``K`` data, ``q``, ``l``, ``u`` in this pattern."""
        Cd = qp.C.data
        Px = qp.P.data[self.P_triu]
        Ax = np.concatenate([Cd, -Cd, qp.A.data, self._ones])[self.perm]
        lo = np.concatenate([self._neg_inf, qp.b, qp.lb])
        hi = np.concatenate([qp.c_upper[self.up], -qp.c_lower[self.lo], qp.b, qp.ub])
        return Px, Ax, qp.q, lo, hi

    def duals(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``y_eq``, ``y_ineq``, ``y_box`` from OSQP's ``y`` (m,)."""
        nu_, nl, ne = self.n_up, self.n_lo, self.n_eq
        y_in = np.zeros(self.n_in)
        y_in[self.up] += y[:nu_]
        y_in[self.lo] -= y[nu_ : nu_ + nl]
        o = nu_ + nl
        return y[o : o + ne].copy(), y_in, y[o + ne :].copy()

    def to_osqp_y(
        self, y_eq: np.ndarray | None, y_ineq: np.ndarray | None, y_box: np.ndarray | None
    ) -> np.ndarray:
        """OSQP's ``y`` (m,) from the planner's dual convention (zeros where ``None``)."""
        y = np.zeros(self.m)
        nu_, nl, ne = self.n_up, self.n_lo, self.n_eq
        if y_ineq is not None and y_ineq.size == self.n_in:
            y[:nu_] = np.maximum(y_ineq[self.up], 0.0)
            y[nu_ : nu_ + nl] = np.maximum(-y_ineq[self.lo], 0.0)
        o = nu_ + nl
        if y_eq is not None and y_eq.size == ne:
            y[o : o + ne] = y_eq
        if y_box is not None and y_box.size == self.n:
            y[o + ne :] = y_box
        return y

    def matches(self, qp: QuadraticProgram) -> bool:
        """Whether ``qp`` has exactly this structure (see :class:`QPStructure`)."""
        return self.structure.matches(qp)


def _snapshot(res: Any) -> SimpleNamespace:
    """A copy of the parts of an OSQP result the session reads (the workspace moves on)."""
    i = res.info
    info = SimpleNamespace(
        status=i.status,
        status_val=i.status_val,
        status_polish=i.status_polish,
        iter=i.iter,
        obj_val=i.obj_val,
        prim_res=i.prim_res,
        dual_res=i.dual_res,
        duality_gap=i.duality_gap,
    )
    return SimpleNamespace(x=np.array(res.x, dtype=np.float64), y=np.array(res.y), info=info)


class OsqpSession(CopyableSession):
    """Persistent, warm-started OSQP workspace for planner QPs.

    Parameters
    ----------
    preset : str
        Tolerance preset (see :mod:`sqpnav.solvers.tolerances`).
    options : dict, optional
        OSQP settings overriding the preset (qpsolvers-style names such as
        ``polish`` are translated to OSQP 1.x names).
    refine : bool
        When solution polishing is on and fails, continue the ADMM iterations
        from where they stopped with tolerances ×0.1 and polish again (once).
        ADMM's solution error can be far above its residuals on these
        ill-conditioned QPs (e.g. 3e-2 in the controls at ``eps=1e-5``); a
        successful polish recovers the exact active-set solution.

    Attributes
    ----------
    setups : int
        How many times a workspace was built (pattern changes + resets).
    """

    name = "osqp"
    persistent = True

    def __init__(
        self, preset: str = "default", options: dict[str, Any] | None = None, refine: bool = True
    ) -> None:
        opts = {**_SESSION_DEFAULTS, **solver_options("osqp", preset), **(options or {})}
        self.options = {_RENAMED.get(k, k): v for k, v in opts.items()}
        self.refine = refine and bool(self.options.get("polishing", False))
        self.setups = 0
        self._solver: Any = None
        self._pattern: _Pattern | None = None
        tl = self.options.get("time_limit")
        self._time_limit: float | None = None if tl is None else float(tl)
        #: the time limit [s] now in the workspace's settings (of one ``solve`` call)
        self._applied: float | None = self._time_limit

    def reset(self) -> None:
        """Drop the workspace; the next solve runs ``setup`` again."""
        self._solver = None
        self._pattern = None

    def set_time_limit(self, seconds: float | None) -> None:
        """Time limit [s] of each next :meth:`solve` call: ``min(seconds, options' time_limit)``.

        ``None`` restores the configured limit. The limit covers the whole call:
        the value update, the ADMM iterations and the refinement (OSQP's own
        limit counts per ``solve`` of its workspace, so the session hands it
        what is left of this one after the update, and the refinement what is
        left after the first solve). A solve that reaches it returns OSQP's
        ``run time limit reached`` (a failed solve; the iterate is returned as
        ``z`` with its multipliers, see :meth:`solve`). The planner sets it to
        the time left in its budget before every solve.
        """
        configured = self.options.get("time_limit")
        cap = _NO_TIME_LIMIT if configured is None else float(configured)
        limit = cap if seconds is None else min(float(seconds), cap)
        self._time_limit = float(limit)

    def _apply_limit(self, seconds: float) -> None:
        """Write the time limit [s] of the next workspace ``solve`` (when it changed)."""
        seconds = min(max(float(seconds), _MIN_TIME_LIMIT), _NO_TIME_LIMIT)
        if self._solver is not None and seconds != self._applied:
            self._solver.update_settings(time_limit=seconds)
            self._applied = seconds

    def _setup(self, qp: QuadraticProgram) -> None:
        pat = _Pattern(qp)
        Px, Ax, q, lo, hi = pat.values(qp)
        P = sp.csc_matrix((Px, pat.P_up_indices, pat.P_up_indptr), shape=qp.P.shape)
        K = sp.csc_matrix((Ax, pat.K_indices, pat.K_indptr), shape=pat.K_shape)
        solver = osqp.OSQP()
        opts = dict(self.options)
        if self._time_limit is not None:
            opts["time_limit"] = self._time_limit
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solver.setup(P, q, K, lo, hi, **opts)
        self._solver, self._pattern = solver, pat
        self._applied = opts.get("time_limit")
        self.setups += 1

    # ----------------------------------------------------------------- solve
    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp``, reusing the workspace when its pattern is unchanged.

        Never raises for solver failures: they are returned as a status.
        """
        check_qp(qp)  # a malformed QP must not reach the solver (raises InputError)
        warm = usable_warm_start(warm, qp)  # non-finite or huge guesses: cold start
        t0 = time.perf_counter()
        try:
            pat = self._pattern
            if self._solver is None or pat is None or not pat.matches(qp):
                self._setup(qp)
                pat = self._pattern
                assert pat is not None
            else:
                Px, Ax, q, lo, hi = pat.values(qp)
                self._solver.update(Px=Px, Ax=Ax, q=q, l=lo, u=hi)
            self._warm_start(warm, pat, qp.n)
            left = self._time_left(time.perf_counter() - t0)
            if math.isfinite(left) or self._applied != self._time_limit:
                self._apply_limit(left if math.isfinite(left) else _NO_TIME_LIMIT)
        except Exception as exc:  # a solver error is a status, not an exception
            self.reset()
            return QPResult.crashed(self.name, exc, setup_ms=(time.perf_counter() - t0) * 1e3)
        t1 = time.perf_counter()
        try:
            res = self._solver.solve(raise_error=False)
            iters = int(res.info.iter)
            if self.refine and res.info.status_val == 1 and res.info.status_polish != 1:
                left = self._time_left(time.perf_counter() - t0)
                if left > 0.0:
                    res, iters = self._refine(res, iters, left)
        except Exception as exc:
            self.reset()
            return QPResult.crashed(
                self.name, exc, setup_ms=(t1 - t0) * 1e3, solve_ms=(time.perf_counter() - t1) * 1e3
            )
        t2 = time.perf_counter()
        info = res.info
        raw = str(info.status)
        if info.status_polish == 1:
            raw = "solved (polished)" if raw == "solved" else raw
        status = osqp_status(info.status_val)
        x, y = res.x, res.y
        z = np.array(x, dtype=np.float64)
        finite = bool(np.all(np.isfinite(z)))
        if status.ok and not finite:
            status = SolveStatus.NUMERICAL_ERROR
        y_arr = np.asarray(y, dtype=np.float64)
        if not status.ok:
            z_out = z if finite else None
            # the iterate a time limit stopped comes with its multipliers: the planner may
            # take it as an inexact step (GuardedBackend) and warm-start the next solve
            duals = (
                pat.duals(y_arr)
                if status is SolveStatus.TIME_LIMIT and finite and np.all(np.isfinite(y_arr))
                else (None, None, None)
            )
            return QPResult(
                z_out,
                status,
                self.name,
                iterations=iters,
                setup_ms=(t1 - t0) * 1e3,
                solve_ms=(t2 - t1) * 1e3,
                y_eq=duals[0],
                y_ineq=duals[1],
                y_box=duals[2],
                raw_status=raw,
            )
        y_eq, y_in, y_box = pat.duals(y_arr)
        return QPResult(
            z=z,
            status=status,
            solver=self.name,
            iterations=iters,
            setup_ms=(t1 - t0) * 1e3,
            solve_ms=(t2 - t1) * 1e3,
            y_eq=y_eq,
            y_ineq=y_in,
            y_box=y_box,
            raw_status=raw,
            extras={
                "objective": float(info.obj_val),
                "primal_residual": float(info.prim_res),
                "dual_residual": float(info.dual_res),
                "duality_gap": float(info.duality_gap),
            },
        )

    def _time_left(self, spent: float) -> float:
        """What remains [s] of the time limit once ``spent`` [s] of it went (``inf``: no limit)."""
        limit = self._time_limit
        if limit is None or limit >= _NO_TIME_LIMIT:
            return math.inf
        return limit - spent

    def _refine(self, first: Any, iters: int, time_left: float = math.inf) -> tuple[Any, int]:
        """Continue from ``first``'s iterate with tolerances ×0.1, then restore them.

        The refined result replaces ``first`` only when its polish succeeded or
        neither residual got worse: continued ADMM can also drift (seen: 20000
        more iterations ending at a dual residual 25× the first one's).
        ``time_left`` [s]: what the session's time limit leaves after the first
        solve; the continuation runs under it (OSQP's limit counts per ``solve``
        call, so without this a refined solve could take twice the limit), and a
        continuation stopped by it keeps ``first``.
        """
        kept = _snapshot(first)
        eps_abs, eps_rel = self.options.get("eps_abs", 1e-3), self.options.get("eps_rel", 1e-3)
        bounded = math.isfinite(time_left)
        self._solver.update_settings(eps_abs=0.1 * eps_abs, eps_rel=0.1 * eps_rel)
        if bounded:
            self._apply_limit(time_left)
        try:
            res = self._solver.solve(raise_error=False)
        finally:
            self._solver.update_settings(eps_abs=eps_abs, eps_rel=eps_rel)
        total = iters + int(res.info.iter)
        info = res.info
        better = info.status_val == 1 and (
            info.status_polish == 1
            or (info.prim_res <= kept.info.prim_res and info.dual_res <= kept.info.dual_res)
        )
        return (res if better else kept), total

    def _warm_start(self, warm: WarmStart | None, pat: _Pattern, n: int) -> None:
        """Write the primal/dual guess (a cold start from zero when none is given)."""
        if warm is None or warm.z is None or warm.z.size != n:
            # a cold start also restarts ρ: adaptive ρ left the previous solve's value
            self._solver.update_settings(rho=float(self.options.get("rho", 0.1)))
            self._solver.warm_start(x=np.zeros(n), y=np.zeros(pat.m))
            return
        self._solver.warm_start(x=warm.z, y=pat.to_osqp_y(warm.y_eq, warm.y_ineq, warm.y_box))
