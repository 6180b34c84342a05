"""One-shot backend through :mod:`qpsolvers` (any solver qpsolvers knows)."""

from __future__ import annotations

import time
import warnings

import numpy as np
import qpsolvers

from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import WarmStart, check_qp, map_status_text, usable_warm_start
from sqpnav.solvers.osqp_ import osqp_status
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.tolerances import solver_options

__all__ = ["QpsolversBackend", "scs_status"]

#: SCS's exit flags (``info["status_val"]``, documented in SCS's "exit flags" table) →
#: SolveStatus; the inaccurate certificates of infeasibility are failures
_SCS_STATUS_VAL = {
    1: SolveStatus.SOLVED,  # SOLVED
    2: SolveStatus.SOLVED_INACCURATE,  # SOLVED_INACCURATE
    0: SolveStatus.UNKNOWN,  # UNFINISHED
    -1: SolveStatus.DUAL_INFEASIBLE,  # UNBOUNDED
    -2: SolveStatus.PRIMAL_INFEASIBLE,  # INFEASIBLE
    -3: SolveStatus.UNKNOWN,  # INDETERMINATE
    -4: SolveStatus.NUMERICAL_ERROR,  # FAILED
    -5: SolveStatus.UNKNOWN,  # SIGINT
    -6: SolveStatus.DUAL_INFEASIBLE,  # UNBOUNDED_INACCURATE
    -7: SolveStatus.PRIMAL_INFEASIBLE,  # INFEASIBLE_INACCURATE
}


def scs_status(status_val: int) -> SolveStatus:
    """Map SCS's integer exit flag to :class:`SolveStatus` (unknown flags: ``UNKNOWN``)."""
    try:
        return _SCS_STATUS_VAL.get(int(status_val), SolveStatus.UNKNOWN)
    except (TypeError, ValueError):
        return SolveStatus.UNKNOWN


class QpsolversBackend:
    """Calls ``qpsolvers.solve_problem`` with the preset's options, every time anew.

    Parameters
    ----------
    solver : str
        A name from ``qpsolvers.available_solvers``.
    preset : str
        Tolerance preset (see :mod:`sqpnav.solvers.tolerances`).
    options : dict, optional
        Extra solver options that override the preset.
    """

    persistent = False

    def __init__(self, solver: str, preset: str = "default", options: dict | None = None) -> None:
        self.name = solver
        self.options = {**solver_options(solver, preset), **(options or {})}

    def reset(self) -> None:
        """Nothing is kept between calls."""

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Convert ``qp`` to a :class:`qpsolvers.Problem` and solve it."""
        check_qp(qp)  # a malformed QP must not reach the solver (raises InputError)
        warm = usable_warm_start(warm, qp)  # non-finite or huge guesses: cold start
        t0 = time.perf_counter()
        problem = qp.to_qpsolvers()
        initvals = warm.z if warm is not None else None
        t1 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sol = qpsolvers.solve_problem(
                    problem, self.name, initvals=initvals, verbose=False, **self.options
                )
        except Exception as exc:  # a solver crash is a status, not an exception
            return QPResult.crashed(
                self.name, exc, setup_ms=(t1 - t0) * 1e3, solve_ms=(time.perf_counter() - t1) * 1e3
            )
        if self.name == "osqp" and sol.x is not None and _polish_failed(sol.extras):
            # OSQP's solution polishing failed: the ADMM iterate is only accurate
            # to eps (seen to be off by >1e-3 on QPs with active slacks). Refine
            # once with 100x tighter tolerances, warm-started at the iterate.
            refined = dict(self.options)
            refined["eps_abs"] = self.options.get("eps_abs", 1e-5) * 1e-2
            refined["eps_rel"] = self.options.get("eps_rel", 1e-5) * 1e-2
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    sol2 = qpsolvers.solve_problem(problem, self.name, initvals=sol.x, **refined)
                except Exception:
                    sol2 = None
            if sol2 is not None and sol2.x is not None and sol2.found:
                sol = sol2
        t2 = time.perf_counter()
        raw = _raw_status(sol.extras)
        status = _status(self.name, sol.extras, raw, bool(sol.found))
        z = None if sol.x is None else np.asarray(sol.x, dtype=np.float64)
        if z is not None and not np.all(np.isfinite(z)):
            # seen with SCS on a QP it could not solve: a NaN vector is no solution
            status, z = SolveStatus.NUMERICAL_ERROR, None
        return QPResult(
            z=z,
            status=status,
            solver=self.name,
            iterations=_iterations(sol.extras),
            setup_ms=(t1 - t0) * 1e3 + 1e3 * float(getattr(sol, "build_time", 0.0) or 0.0),
            solve_ms=(t2 - t1) * 1e3,
            y_eq=_finite_or_none(sol.y),
            y_ineq=_finite_or_none(_ineq_duals(qp, sol.z)),
            y_box=_finite_or_none(sol.z_box),
            raw_status=raw,
        )


def _finite_or_none(v: object) -> np.ndarray | None:
    """``v`` as a float64 array when it is one and finite, else ``None`` (no NaN duals)."""
    if v is None:
        return None
    a = np.asarray(v, dtype=np.float64)
    return a if np.all(np.isfinite(a)) else None


def _polish_failed(extras: dict) -> bool:
    info = extras.get("info")
    return info is not None and getattr(info, "status_polish", 1) != 1


def _status(solver: str, extras: dict, raw: str, found: bool) -> SolveStatus:
    """The status from the solver's integer status value where its table is known, else its text."""
    info = extras.get("info")
    val = getattr(info, "status_val", None)
    if val is None and isinstance(info, dict):
        val = info.get("status_val")
    if val is not None and solver == "osqp":
        return osqp_status(val)
    if val is not None and solver == "scs":
        return scs_status(val)
    return map_status_text(raw, found)


def _raw_status(extras: dict) -> str:
    info = extras.get("info")
    if info is not None:
        st = getattr(info, "status", None)
        if st is None and isinstance(info, dict):
            st = info.get("status")
        if st is not None:
            return str(st)
    if "status" in extras:
        return str(extras["status"])
    return ""


def _iterations(extras: dict) -> int | None:
    info = extras.get("info")
    for key in ("iter", "iterations"):
        val = getattr(info, key, None) if info is not None else None
        if val is None and isinstance(info, dict):
            val = info.get(key)
        if val is None:
            val = extras.get(key)
        if val is not None:
            try:
                return int(val)
            except (TypeError, ValueError):
                return None
    return None


def _ineq_duals(qp: QuadraticProgram, zg: np.ndarray | None) -> np.ndarray | None:
    """Duals of ``C`` rows from the duals of ``G = [C_up; −C_lo]``."""
    if zg is None:
        return None
    zg = np.asarray(zg, dtype=np.float64)
    up = np.flatnonzero(np.isfinite(qp.c_upper))
    lo = np.flatnonzero(np.isfinite(qp.c_lower))
    y = np.zeros(qp.c_lower.size)
    y[up] += zg[: up.size]
    y[lo] -= zg[up.size : up.size + lo.size]
    return y
