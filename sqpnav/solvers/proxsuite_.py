"""ProxSuite (ProxQP, sparse) backend in the two-sided form it needs.

ProxQP has been seen to report PRIMAL_INFEASIBLE on feasible planner QPs when
they are handed over as qpsolvers does (one-sided ``G z ≤ h`` rows with
``l = −inf``, chance rows negated) and the slack penalty is large. Given the
same constraints as two-sided rows ``l ≤ C z ≤ u`` with the chance rows in
their natural sign (``offset ≤ nᵀp + σ``) and the bounds as extra rows,
it solves them and agrees with OSQP, Clarabel and cvxpy (see the tests).

:class:`ProxsuiteSession` keeps one ``proxqp.sparse.QP`` per sparsity pattern:
``init`` once, then ``update(H, g, A, b, C, l, u)`` with new values in the
same pattern, and an explicit primal/dual warm start from the given
:class:`~sqpnav.solvers.base.WarmStart` (a cold start when none is given).

Speed: ProxQP's cost per inner iteration grows quickly with the problem size
on these QPs (measured, N=25: ≈0.4 ms at n=150, ≈3 ms at n=375, ≈13 ms at
n=625), with the sparse (``SparseCholesky``) and the dense backend alike,
and with or without the preconditioner; ≈55 inner iterations cold at
``eps_abs=1e-5`` give the ≈150 ms per solve seen for N=25, M=10. Settings
(``default_rho``, ``default_mu_in``, ``mu_update_factor``, merit function,
iterative refinement) change the iteration count but not the per-iteration
cost; warm starting from the previous solution is what reduces it.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np
import proxsuite
import scipy.sparse as sp

from sqpnav.qp.problem import QuadraticProgram, writeable
from sqpnav.solvers.base import CopyableSession, WarmStart, check_qp, usable_warm_start
from sqpnav.solvers.iteration_cap import IterationCap
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.structure import QPStructure, marked, stack_marked
from sqpnav.solvers.tolerances import solver_options

__all__ = ["ProxsuiteBackend", "ProxsuiteSession", "proxqp_status", "proxsuite_form"]

#: ProxQP's ``QPSolverOutput`` names → SolveStatus. ``SOLVED_CLOSEST_PRIMAL_FEASIBLE``
#: means the QP is infeasible and the closest feasible one was solved: not a solution.
_STATUS = {
    "PROXQP_SOLVED": SolveStatus.SOLVED,
    "PROXQP_MAX_ITER_REACHED": SolveStatus.MAX_ITERATIONS,
    "PROXQP_PRIMAL_INFEASIBLE": SolveStatus.PRIMAL_INFEASIBLE,
    "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE": SolveStatus.PRIMAL_INFEASIBLE,
    "PROXQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
    "PROXQP_NOT_RUN": SolveStatus.UNKNOWN,
}


def proxqp_status(raw: str) -> SolveStatus:
    """Map ProxQP's status (e.g. ``"QPSolverOutput.PROXQP_SOLVED"``) to :class:`SolveStatus`.

    Unknown names are ``UNKNOWN`` (never a success).
    """
    return _STATUS.get(str(raw).split(".")[-1], SolveStatus.UNKNOWN)


#: ProxQP's stand-in for an infinite bound
BIG = 1e20


def proxsuite_form(
    qp: QuadraticProgram,
) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray, np.ndarray]:
    """``C`` stacked with the rows of bounded variables, and its ``l``, ``u``, box index.

    The session's form (:meth:`_Pattern.stacked`), built for one QP.
    """
    pat = _Pattern(qp)
    K, lo, hi = pat.stacked(qp)
    return K, lo, hi, pat.box


class ProxsuiteBackend:
    """ProxQP sparse solver; builds its workspace every call (one-shot).

    Parameters
    ----------
    preset : str
        Tolerance preset.
    options : dict, optional
        Attributes of ``proxsuite.proxqp.Settings`` to set.
    """

    persistent = False
    name = "proxqp"

    def __init__(self, preset: str = "default", options: dict | None = None) -> None:
        # the preset also turns on ProxQP's duality-gap test (see solver_options)
        self.options = {**solver_options("proxqp", preset), **(options or {})}

    def reset(self) -> None:
        """Nothing is kept between calls."""

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp`` with ProxQP's sparse backend."""
        check_qp(qp)  # a malformed QP must not reach the solver (raises InputError)
        warm = usable_warm_start(warm, qp)  # non-finite or huge guesses: cold start
        t0 = time.perf_counter()
        C, lo, hi, box = proxsuite_form(qp)
        solver = proxsuite.proxqp.sparse.QP(qp.n, qp.A.shape[0], C.shape[0])
        for key, val in self.options.items():
            setattr(solver.settings, key, val)
        solver.settings.verbose = False
        if warm is not None and warm.z is not None:
            solver.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        solver.init(writeable(qp.P), qp.q, qp.A, qp.b, C, lo, hi)
        t1 = time.perf_counter()
        try:
            if warm is not None and warm.z is not None:
                solver.solve(warm.z, None, None)
            else:
                solver.solve()
        except Exception as exc:
            return QPResult.crashed(self.name, exc)
        t2 = time.perf_counter()
        return _proxqp_result(
            self.name, solver.results, qp.n, qp.C.shape[0], box, (t1 - t0) * 1e3, (t2 - t1) * 1e3
        )


class _Pattern:
    """Structure of the two-sided form of one planner QP, and its value maps."""

    def __init__(self, qp: QuadraticProgram) -> None:
        self.structure = QPStructure(qp)
        self.box = np.flatnonzero(np.isfinite(qp.lb) | np.isfinite(qp.ub))
        # source vector: [C.data, 1 (n)]
        self.perm, self.K_indices, self.K_indptr, self.K_shape = stack_marked(
            [marked(qp.C), marked(sp.identity(qp.n, format="csc"), qp.C.nnz)[self.box]]
        )
        self.ones = np.ones(qp.n)
        self.n_eq, self.n_in = qp.A.shape[0], qp.C.shape[0]

    def matches(self, qp: QuadraticProgram) -> bool:
        """Whether ``qp`` has exactly this structure (see :class:`QPStructure`)."""
        return self.structure.matches(qp)

    def stacked(self, qp: QuadraticProgram) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """``[C; E_box]`` with its two-sided bounds (infinite sides as ``±BIG``)."""
        K = sp.csc_matrix(
            (np.concatenate([qp.C.data, self.ones])[self.perm], self.K_indices, self.K_indptr),
            shape=self.K_shape,
        )
        lo = np.clip(np.concatenate([qp.c_lower, qp.lb[self.box]]), -BIG, BIG)
        hi = np.clip(np.concatenate([qp.c_upper, qp.ub[self.box]]), -BIG, BIG)
        return K, lo, hi


class ProxsuiteSession(CopyableSession):
    """Persistent ProxQP (sparse) workspace for planner QPs.

    Parameters
    ----------
    preset : str
        Tolerance preset.
    options : dict, optional
        Attributes of ``proxsuite.proxqp.Settings`` to set.
    update_preconditioner : bool
        Whether :meth:`solve` recomputes the Ruiz preconditioner on updates
        (default). Keeping the one computed at ``init`` for later QPs of a
        closed loop left a duality gap above tolerance on the benchmark set.
    warm_duals : bool
        Pass the dual guesses of a :class:`WarmStart` too (default), or the
        primal guess only.
    warm_mu : (float, float)
        ``(mu_eq, mu_in)`` for warm-started solves. ProxQP's defaults
        (``1e-3``, ``1e-1``) suit a cold start; with them a primal-dual warm
        start is *slower* than a cold start on planner QPs (median 288 vs 50
        iterations on the closed loop of ``sqpnav demo``, some hitting ``max_iter``); with
        ``(1e-7, 1e-5)`` the warm start takes a median of 11 iterations.

    Attributes
    ----------
    setups : int
        How many patterns were set up (pattern changes and resets; a cold solve
        of a known pattern re-runs ``init`` without counting here).
    """

    persistent = True
    name = "proxqp"

    def __init__(
        self,
        preset: str = "default",
        options: dict | None = None,
        update_preconditioner: bool = True,
        warm_duals: bool = True,
        warm_mu: tuple[float, float] = (1e-7, 1e-5),
    ) -> None:
        # the preset also turns on ProxQP's duality-gap test (see solver_options)
        self.options = {**solver_options("proxqp", preset), **(options or {})}
        self.update_preconditioner = update_preconditioner
        self.warm_duals = warm_duals
        self.warm_mu = (float(warm_mu[0]), float(warm_mu[1]))
        self.setups = 0
        self._solver: Any = None
        self._pattern: _Pattern | None = None
        # ProxQP has no time limit: the planner's is turned into max_iter
        self._budget = IterationCap(int(self.options.get("max_iter", 1)), safety=2.0)

    def reset(self) -> None:
        """Drop the workspace (the next solve runs ``init`` again) and the time-limit state."""
        self._solver = None
        self._pattern = None
        self._budget.reset()

    def set_time_limit(self, seconds: float | None) -> None:
        """Time limit [s] of the next solves, as an iteration cap (:class:`IterationCap`).

        The cap is the time left after the workspace update divided by the
        measured time per iteration of the previous solves (the configured
        ``max_iter`` before the first one); a solve it stops returns
        ``TIME_LIMIT``. ``None``: the configured ``max_iter`` only.
        """
        self._budget.set_limit(seconds)

    def _mu(self, solver: Any, warm: bool) -> tuple[float, float]:
        if warm:
            return self.warm_mu
        return float(solver.settings.default_mu_eq), float(solver.settings.default_mu_in)

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp``, updating the kept workspace when the pattern is unchanged."""
        check_qp(qp)  # a malformed QP must not reach the solver (raises InputError)
        warm = usable_warm_start(warm, qp)  # non-finite or huge guesses: cold start
        t0 = time.perf_counter()
        PI = proxsuite.proxqp.InitialGuess
        use_warm = warm is not None and warm.z is not None and warm.z.size == qp.n
        try:
            pat = self._pattern
            # a cold solve re-runs ``init`` (≈2 ms, small next to ProxQP's solve): a
            # cold ``update`` + solve can inherit internal state of the last solve
            cold = self._solver is None or pat is None or not use_warm or not pat.matches(qp)
            kind = "setup" if cold else "update"
            if self._budget.iterations(kind) == 0:  # not one iteration fits the time limit
                return self._budget.skipped(self.name, kind)
            if cold:
                if pat is None or not pat.matches(qp):
                    pat = _Pattern(qp)
                    self.setups += 1
                K, lo, hi = pat.stacked(qp)
                solver = proxsuite.proxqp.sparse.QP(qp.n, pat.n_eq, K.shape[0])
                for key, val in self.options.items():
                    setattr(solver.settings, key, val)
                solver.settings.verbose = False
                self._budget.cap = int(solver.settings.max_iter)
                mu = self._mu(solver, use_warm)
                solver.init(writeable(qp.P), qp.q, qp.A, qp.b, K, lo, hi, mu_eq=mu[0], mu_in=mu[1])
                self._solver, self._pattern = solver, pat
            else:
                assert pat is not None  # not cold: a kept pattern
                K, lo, hi = pat.stacked(qp)
                mu = self._mu(self._solver, use_warm)
                self._solver.update(
                    writeable(qp.P),
                    qp.q,
                    qp.A,
                    qp.b,
                    K,
                    lo,
                    hi,
                    update_preconditioner=self.update_preconditioner,
                    mu_eq=mu[0],
                    mu_in=mu[1],
                )
            self._solver.settings.initial_guess = PI.WARM_START if use_warm else PI.NO_INITIAL_GUESS
        except Exception as exc:
            self.reset()
            return QPResult.crashed(self.name, exc, setup_ms=(time.perf_counter() - t0) * 1e3)
        t1 = time.perf_counter()
        max_iter = max(self._budget.iterations(kind, t1 - t0), 1)
        if int(self._solver.settings.max_iter) != max_iter:
            self._solver.settings.max_iter = max_iter
        try:
            if use_warm:
                assert warm is not None
                y = warm.y_eq if warm.y_eq is not None and warm.y_eq.size == pat.n_eq else None
                zin = None
                if not self.warm_duals:
                    y = None
                elif warm.y_ineq is not None and warm.y_ineq.size == pat.n_in:
                    yb = (
                        warm.y_box[pat.box]
                        if warm.y_box is not None and warm.y_box.size == qp.n
                        else np.zeros(pat.box.size)
                    )
                    zin = np.concatenate([warm.y_ineq, yb])
                self._solver.solve(warm.z, y, zin)
            else:
                self._solver.solve()
        except Exception as exc:
            self.reset()
            return QPResult.crashed(
                self.name, exc, setup_ms=(t1 - t0) * 1e3, solve_ms=(time.perf_counter() - t1) * 1e3
            )
        t2 = time.perf_counter()
        res = _proxqp_result(
            self.name,
            self._solver.results,
            qp.n,
            pat.n_in,
            pat.box,
            (t1 - t0) * 1e3,
            (t2 - t1) * 1e3,
        )
        # ProxQP's max_iter counts its outer iterations
        self._budget.record(kind, t2 - t1, int(self._solver.results.info.iter_ext))
        status = self._budget.status(res.status, max_iter)
        if status is not res.status:
            res = replace(
                res, status=status, raw_status=f"{res.raw_status} (time limit: max_iter {max_iter})"
            )
        return res


def _proxqp_result(
    name: str,
    res: Any,
    n: int,
    n_in: int,
    box: np.ndarray,
    setup_ms: float,
    solve_ms: float,
) -> QPResult:
    """A :class:`QPResult` from ProxQP's results; ``box`` are the variables with bound rows.

    Duals are returned only for a solved status; a non-finite primal is a
    numerical error and is not returned.
    """
    raw = str(res.info.status)
    status = proxqp_status(raw)
    z = np.array(res.x, dtype=np.float64)
    if not np.all(np.isfinite(z)):
        status = SolveStatus.NUMERICAL_ERROR
    if not status.ok:
        return QPResult(
            None if status is SolveStatus.NUMERICAL_ERROR else z,
            status,
            name,
            iterations=int(res.info.iter),
            setup_ms=setup_ms,
            solve_ms=solve_ms,
            raw_status=raw,
        )
    dual = np.array(res.z)
    y_box = np.zeros(n)
    y_box[box] = dual[n_in:]
    return QPResult(
        z=z,
        status=status,
        solver=name,
        iterations=int(res.info.iter),
        setup_ms=setup_ms,
        solve_ms=solve_ms,
        y_eq=np.array(res.y),
        y_ineq=dual[:n_in],
        y_box=y_box,
        raw_status=raw,
    )
