"""PIQP session backend: a proximal interior-point workspace kept per sparsity pattern.

PIQP solves ``min ½ zᵀPz + cᵀz`` s.t. ``A z = b``, ``h_l ≤ G z ≤ h_u``,
``x_l ≤ z ≤ x_u`` — exactly the form of :class:`~sqpnav.qp.QuadraticProgram`
(``G = C``), infinite sides included, so the planner QP is handed over as it
is. The first solve for a pattern calls ``setup``; later solves call
``update`` with the new values in the same pattern (PIQP re-uses its
symbolic factorization). Interior-point methods start from their own point,
so ``warm`` is accepted and ignored.

Measured on N=25, M=10 closed-loop planner QPs: ~16 iterations and ≈0.8 ms,
against ≈13 iterations and ≈2–6 ms for the Clarabel session (same run;
``benchmarks/bench_planner.py --solver piqp``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import piqp

from sqpnav.errors import ConfigError
from sqpnav.qp.problem import QuadraticProgram, read_only, writeable
from sqpnav.solvers.base import CopyableSession, WarmStart, check_qp
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.structure import QPStructure
from sqpnav.solvers.tolerances import solver_options
from sqpnav.solvers.verification import finite_vector

__all__ = ["PiqpSession", "piqp_status"]

_STATUS = {
    "PIQP_SOLVED": SolveStatus.SOLVED,
    "PIQP_MAX_ITER_REACHED": SolveStatus.MAX_ITERATIONS,
    "PIQP_PRIMAL_INFEASIBLE": SolveStatus.PRIMAL_INFEASIBLE,
    "PIQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
    "PIQP_NUMERICS": SolveStatus.NUMERICAL_ERROR,
    "PIQP_UNSOLVED": SolveStatus.UNKNOWN,
    "PIQP_INVALID_SETTINGS": SolveStatus.NUMERICAL_ERROR,
}


#: settings the session sets unless ``options`` override them. Measured on the
#: N=25, M=10 closed-loop sequence of benchmarks/bench_planner.py against PIQP
#: at 1e-9: reuse + eq_cond take update + solve 0.785 → 0.69 ms median, same
#: iterations (14) and accuracy (controls within 5e-4, objective 7e-9
#: relative). Cost scaling keeps the iterations at 13–23 from N=25 to N=100
#: (without it: 14 → 51, max 137 at N=100, M=10), at the same accuracy against
#: Clarabel at 1e-10 (objective within 1e-9). Tolerances below 1e-5 change
#: nothing there: PIQP stops on its duality-gap test.
_SESSION_DEFAULTS: dict[str, Any] = {
    "preconditioner_reuse_on_update": True,
    "kkt_solver": piqp.KKTSolver.sparse_ldlt_eq_cond,
    "preconditioner_scale_cost": True,
}


def piqp_status(raw: str) -> SolveStatus:
    """Map PIQP's status name (e.g. ``"PIQP_SOLVED"``) to :class:`SolveStatus`."""
    return _STATUS.get(raw.split(".")[-1], SolveStatus.UNKNOWN)


class PiqpSession(CopyableSession):
    """Persistent PIQP sparse solver for planner QPs.

    Parameters
    ----------
    preset : str
        Tolerance preset (see :mod:`sqpnav.solvers.tolerances`).
    options : dict, optional
        ``piqp.Settings`` attributes overriding the preset and the session
        defaults (see ``_SESSION_DEFAULTS``).
    refresh_every : int
        An ``update`` keeps the Ruiz scaling computed at setup
        (``preconditioner_reuse_on_update``; ~35 µs instead of ~100 µs per
        update at N=25, M=10); every ``refresh_every``-th update recomputes it,
        so the scaling follows the QP values as the robot moves.

    Attributes
    ----------
    setups : int
        How many times the workspace was built (pattern changes and resets).
    """

    name = "piqp"
    persistent = True
    #: interior point: primal/dual guesses are not used (the planner skips building them)
    uses_warm_start = False

    def __init__(
        self,
        preset: str = "default",
        options: dict[str, Any] | None = None,
        refresh_every: int = 25,
    ) -> None:
        self.options = {**_SESSION_DEFAULTS, **solver_options("piqp", preset), **(options or {})}
        if int(refresh_every) < 1:
            raise ConfigError(f"refresh_every must be >= 1, got {refresh_every!r}")
        self.refresh_every = int(refresh_every)
        self.setups = 0
        self._updates = 0
        self._solver: Any = None
        self._structure: QPStructure | None = None
        self._constant: tuple[Any, ...] = ()

    def reset(self) -> None:
        """Drop the workspace and its update count; the next solve builds it again.

        After a reset the session solves exactly as a new one does (the
        preconditioner refresh every ``refresh_every`` updates counts from the
        setup).
        """
        self._solver = None
        self._structure = None
        self._updates = 0
        self._constant = ()

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp``; solver failures become a status, never an exception."""
        check_qp(qp)  # a malformed QP must not reach the solver (raises InputError)
        t0 = time.perf_counter()
        try:
            if self._solver is None or self._structure is None or not self._structure.matches(qp):
                solver = piqp.SparseSolver()
                for key, val in self.options.items():
                    setattr(solver.settings, key, val)
                solver.settings.verbose = False
                # PIQP's bindings need writeable arrays; the builder's shared P and
                # bounds are read-only
                solver.setup(*(writeable(v) for v in _data(qp)))
                self._solver, self._structure = solver, QPStructure(qp)
                self.setups += 1
                self._updates = 0
            else:
                self._updates += 1
                reuse = bool(self.options.get("preconditioner_reuse_on_update", False))
                refresh = reuse and self._updates % self.refresh_every == 0
                if refresh:
                    self._solver.settings.preconditioner_reuse_on_update = False
                # read-only P / bounds that are the very arrays of the last QP hold
                # the same values: leave them out of the update
                P, lb, ub = (
                    None if new is old and read_only(new) else writeable(new)
                    for new, old in zip((qp.P, qp.lb, qp.ub), self._constant, strict=True)
                )
                self._solver.update(
                    P=P,
                    c=_writeable_vector(qp.q),
                    A=writeable(qp.A),
                    b=_writeable_vector(qp.b),
                    G=writeable(qp.C),
                    h_l=_writeable_vector(qp.c_lower),
                    h_u=_writeable_vector(qp.c_upper),
                    x_l=lb,
                    x_u=ub,
                )
                if refresh:
                    self._solver.settings.preconditioner_reuse_on_update = reuse
            self._constant = (qp.P, qp.lb, qp.ub)
            t1 = time.perf_counter()
            status_raw = self._solver.solve()
            t2 = time.perf_counter()
        except Exception as exc:  # a solver crash is a status, not an exception
            self.reset()
            return QPResult.crashed(self.name, exc, setup_ms=(time.perf_counter() - t0) * 1e3)
        raw, status = _status(status_raw)
        res = self._solver.result
        # PIQP's result arrays are read-only views of its workspace: x and y are copied,
        # the differences of the inequality multipliers are new arrays already
        z = np.array(res.x, dtype=np.float64)
        finite = finite_vector(z, z.size)
        if not finite:
            status = SolveStatus.NUMERICAL_ERROR if status.ok else status
        usable = status.ok
        return QPResult(
            z=z if finite else None,
            status=status,
            solver=self.name,
            iterations=int(res.info.iter),
            setup_ms=(t1 - t0) * 1e3,
            solve_ms=(t2 - t1) * 1e3,
            # PIQP's Lagrangian: f + yᵀ(Az − b) + z_uᵀ(Gz − h_u) − z_lᵀ(Gz − h_l) + …
            y_eq=np.array(res.y, dtype=np.float64) if usable else None,
            y_ineq=_difference(res.z_u, res.z_l) if usable else None,
            y_box=_difference(res.z_bu, res.z_bl) if usable else None,
            raw_status=raw,
        )


_STATUSES: dict[Any, tuple[str, SolveStatus]] = {}


def _status(status: Any) -> tuple[str, SolveStatus]:
    """PIQP's status name and its :class:`SolveStatus` (:func:`piqp_status`), cached per status."""
    try:
        return _STATUSES[status]
    except (KeyError, TypeError):
        name = str(status).split(".")[-1]
        out = (name, piqp_status(name))
    try:
        _STATUSES[status] = out
    except TypeError:  # an unhashable status: not cached
        pass
    return out


def _writeable_vector(value: Any) -> Any:
    """:func:`~sqpnav.qp.problem.writeable` of a numpy vector, without its sparse test."""
    if type(value) is np.ndarray:
        return value if value.flags.writeable else value.copy()
    return writeable(value)


def _difference(upper: Any, lower: Any) -> np.ndarray:
    """``upper − lower`` of two multiplier vectors, float64 (a new array)."""
    if (
        type(upper) is np.ndarray
        and type(lower) is np.ndarray
        and upper.dtype == np.float64
        and lower.dtype == np.float64
    ):
        return np.subtract(upper, lower)
    return np.array(upper, dtype=np.float64) - np.array(lower, dtype=np.float64)


def _data(qp: QuadraticProgram) -> tuple[Any, ...]:
    """The arguments of ``piqp.SparseSolver.setup`` for ``qp``."""
    return (qp.P, qp.q, qp.A, qp.b, qp.C, qp.c_lower, qp.c_upper, qp.lb, qp.ub)
