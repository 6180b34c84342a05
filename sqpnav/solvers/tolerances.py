"""One tolerance preset mapped to each solver's own option names.

Default tolerances differ by orders of magnitude between solvers (OSQP 1e-3,
ProxSuite 1e-5, Clarabel 1e-8), so sqpnav always sets them explicitly.
"""

from __future__ import annotations

from typing import Any

from sqpnav.errors import ConfigError

__all__ = [
    "ITERATION_CAPS",
    "PRESETS",
    "limit_options",
    "solver_options",
    "time_limit_options",
]

#: absolute/relative tolerance per preset
PRESETS: dict[str, float] = {"low": 1e-3, "default": 1e-5, "high": 1e-7}


#: iteration cap per solver, set by the planner (keyword names as the backends take
#: them). Measured on the planner's QPs (N = 25, M = 10): PIQP and Clarabel need
#: 13-23 interior-point iterations, ProxQP ~55 cold and ~11 warm, OSQP hundreds to
#: thousands of ADMM iterations. ProxQP has no time limit: without a cap a QP it
#: cannot solve ran 58 000 iterations (40 s); 500 is ~10x a cold solve
#: (about 0.3 s at N = 25, M = 10).
ITERATION_CAPS: dict[str, dict[str, int]] = {
    "piqp": {"max_iter": 250},
    "clarabel": {"max_iter": 200},
    "osqp": {"max_iter": 20000},
    "proxqp": {"max_iter": 500},
    "scs": {"max_iters": 20000},
    "qpalm": {"max_iter": 10000},
}

#: the option each solver takes as its time limit [s]
_TIME_LIMIT_KEYS = {
    "osqp": "time_limit",
    "clarabel": "time_limit",
    "scs": "time_limit_secs",
    "highs": "time_limit",
}


def time_limit_options(solver: str, seconds: float | None) -> dict[str, Any]:
    """The time-limit option of ``solver`` for ``seconds`` [s] (``{}``: none, or no such option).

    OSQP, Clarabel, SCS and HiGHS take one; PIQP and ProxQP do not (their
    iteration caps in :data:`ITERATION_CAPS` bound them instead).
    """
    if seconds is None:
        return {}
    key = _TIME_LIMIT_KEYS.get(solver)
    return {key: float(seconds)} if key else {}


def limit_options(solver: str, time_limit: float | None) -> dict[str, Any]:
    """Iteration cap and time limit [s] of ``solver``, as the planner passes them to backends."""
    return {**ITERATION_CAPS.get(solver, {}), **time_limit_options(solver, time_limit)}


def solver_options(solver: str, preset: str = "default") -> dict[str, Any]:
    """Solver-specific options for ``preset`` (keyword names as qpsolvers forwards them).

    Unknown solvers get an empty dict (their own defaults apply).
    """
    if preset not in PRESETS:
        raise ConfigError(f"tolerance preset must be one of {tuple(PRESETS)}, got {preset!r}")
    tol = PRESETS[preset]
    if solver == "osqp":
        return {
            "eps_abs": tol,
            "eps_rel": tol,
            "polish": True,
            "max_iter": 20000,
            "eps_prim_inf": 1e-6,
            "eps_dual_inf": 1e-6,
        }
    if solver == "clarabel":
        # The duality gap measures objective error, which is quadratic in the
        # solution error on these strongly convex QPs: a gap of tol² matches a
        # solution accurate to about tol (seen: gap 1e-5 left 3 cm errors).
        return {
            "tol_gap_abs": max(tol**2, 1e-14),
            "tol_gap_rel": max(tol**2, 1e-14),
            "tol_feas": tol,
            "tol_ktratio": min(1e-6, tol),
        }
    if solver == "proxqp":
        # residual-based stopping alone left objective errors above tol: also
        # require a small duality gap
        return {
            "eps_abs": tol,
            "eps_rel": 0.0,
            "check_duality_gap": True,
            "eps_duality_gap_abs": tol,
            "eps_duality_gap_rel": tol,
        }
    if solver in ("scs", "piqp", "qpalm"):
        return {"eps_abs": tol, "eps_rel": tol}
    if solver == "highs":
        return {"primal_feasibility_tolerance": tol, "dual_feasibility_tolerance": tol}
    return {}
