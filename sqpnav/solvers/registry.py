"""Solver registry: names → backends.

Three kinds of backend exist, one module each:

* session backends keep a warm-started workspace (``SESSION_BACKENDS``);
* direct one-shot backends call a solver's own API in the form it needs
  (``DIRECT_BACKENDS``: ProxQP, see :mod:`sqpnav.solvers.proxsuite_`);
* :class:`~sqpnav.solvers.qpsolvers_.QpsolversBackend` for every solver
  qpsolvers knows.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import qpsolvers

from sqpnav.errors import ConfigError, SolverNotFound
from sqpnav.solvers.base import SolverBackend
from sqpnav.solvers.clarabel_ import ClarabelSession
from sqpnav.solvers.osqp_ import OsqpSession
from sqpnav.solvers.piqp_ import PiqpSession
from sqpnav.solvers.proxsuite_ import ProxsuiteBackend, ProxsuiteSession
from sqpnav.solvers.qpsolvers_ import QpsolversBackend

__all__ = [
    "DIRECT_BACKENDS",
    "SESSION_BACKENDS",
    "available_solvers",
    "make_backend",
    "register_session",
]

BackendFactory = Callable[[str, dict[str, Any] | None], SolverBackend]

#: solver name → factory(preset, options) of a persistent session backend
SESSION_BACKENDS: dict[str, BackendFactory] = {
    "osqp": lambda preset, options: OsqpSession(preset, options),
    "clarabel": lambda preset, options: ClarabelSession(preset, options),
    "proxqp": lambda preset, options: ProxsuiteSession(preset, options),
    "piqp": lambda preset, options: PiqpSession(preset, options),
}
#: solver name → factory(preset, options) of a direct one-shot backend
DIRECT_BACKENDS: dict[str, BackendFactory] = {
    "proxqp": lambda preset, options: ProxsuiteBackend(preset, options),
}


def register_session(name: str, factory: BackendFactory) -> None:
    """Register a session backend factory for solver ``name``."""
    SESSION_BACKENDS[name] = factory


def available_solvers() -> list[str]:
    """Installed sparse QP solvers usable by the planner (qpsolvers names)."""
    names = set(qpsolvers.sparse_solvers) | set(SESSION_BACKENDS) | set(DIRECT_BACKENDS)
    return sorted(n for n in names if n in qpsolvers.available_solvers)


def make_backend(
    solver: str,
    mode: str = "auto",
    preset: str = "default",
    options: dict[str, Any] | None = None,
) -> SolverBackend:
    """Create the backend for ``solver``.

    ``mode="session"`` requires a session backend; ``"oneshot"`` builds the
    solver on every call (ProxQP through its direct backend, the others through
    qpsolvers); ``"auto"`` picks a session when there is one. Sessions exist
    for PIQP, OSQP, Clarabel and ProxQP; they give the same solutions as the one-shot
    path (tests/test_solver_sessions.py) and are faster on every planner QP
    sequence measured (see docs/solvers.md), so ``"auto"`` is the fastest
    path that passes the cvxpy checks.
    Raises :class:`~sqpnav.errors.SolverNotFound` for unknown or missing solvers.
    """
    if mode not in ("auto", "session", "oneshot"):
        raise ConfigError(f"solver_mode must be 'auto', 'session' or 'oneshot', got {mode!r}")
    if solver not in qpsolvers.available_solvers:
        raise SolverNotFound(
            f"solver {solver!r} is not installed; available: {', '.join(available_solvers())}"
        )
    if mode in ("auto", "session") and solver in SESSION_BACKENDS:
        return SESSION_BACKENDS[solver](preset, options)
    if mode == "session":
        raise SolverNotFound(
            f"no session backend for solver {solver!r}; sessions exist for: "
            f"{', '.join(sorted(SESSION_BACKENDS)) or 'none'}"
        )
    if solver in DIRECT_BACKENDS:
        return DIRECT_BACKENDS[solver](preset, options)
    if solver not in qpsolvers.sparse_solvers:
        raise SolverNotFound(
            f"solver {solver!r} is not a sparse solver; available: {', '.join(available_solvers())}"
        )
    return QpsolversBackend(solver, preset, options)
