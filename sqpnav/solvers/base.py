"""The backend protocol every solver module implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Protocol

import numpy as np

from sqpnav.errors import InputError
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.status import QPResult, SolveStatus

__all__ = [
    "MAX_WARM_MAGNITUDE",
    "CopyableSession",
    "SolverBackend",
    "WarmStart",
    "check_qp",
    "map_status_text",
    "usable_warm_start",
]

#: largest magnitude of a warm-start entry a backend uses; larger (or non-finite)
#: guesses are dropped (a cold start). Planner QP variables are positions [m],
#: headings [rad], controls and slacks: 1e12 is far beyond any of them, and a 1e300
#: guess made ProxQP run for 90 s.
MAX_WARM_MAGNITUDE = 1e12


class WarmStart:
    """Primal/dual guesses for a solve (any may be ``None``).

    ``z`` (n,), ``y_eq`` (n_eq,), ``y_ineq`` (n_ineq,), ``y_box`` (n,), in the
    conventions of :class:`~sqpnav.solvers.status.QPResult`.
    """

    __slots__ = ("y_box", "y_eq", "y_ineq", "z")

    def __init__(
        self,
        z: np.ndarray | None = None,
        y_eq: np.ndarray | None = None,
        y_ineq: np.ndarray | None = None,
        y_box: np.ndarray | None = None,
    ) -> None:
        self.z, self.y_eq, self.y_ineq, self.y_box = z, y_eq, y_ineq, y_box


class CopyableSession(ABC):
    """Mixin that makes a session backend picklable and deep-copyable.

    A session's workspace is a solver's own (C++) object, which cannot be copied.
    Pickling or copying drops it from the copy *and* makes the original rebuild
    its own at its next solve (``reset()``), so that both solve the next QPs
    exactly alike (a rebuilt workspace solves a little differently from one
    updated since an older setup, e.g. 7e-7 in PIQP's controls). The cost is one
    workspace setup (about a millisecond at N = 25, M = 10).
    """

    @abstractmethod
    def reset(self) -> None:
        """Drop the workspace (a session without one cannot be instantiated)."""

    def __getstate__(self) -> dict[str, Any]:
        """The session without its workspace (the original drops its own too)."""
        self.reset()
        return dict(self.__dict__)

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a session pickled by :meth:`__getstate__` (no workspace yet)."""
        self.__dict__.update(state)


class SolverBackend(Protocol):
    """Solves :class:`~sqpnav.qp.QuadraticProgram` instances.

    A *session* backend keeps a workspace between calls for QPs of the same
    pattern; a *one-shot* backend builds the solver every call.
    """

    name: str
    persistent: bool

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp``; never raises for solver failures (they become a status)."""
        ...

    def reset(self) -> None:
        """Forget any kept workspace (the next solve builds it anew)."""
        ...


def _usable_part(v: object, size: int) -> np.ndarray | None:
    if not isinstance(v, np.ndarray) or v.shape != (size,) or v.dtype.kind not in "iuf":
        return None
    a = np.asarray(v, dtype=np.float64)
    if not np.isfinite(a).all() or np.abs(a).max(initial=0.0) > MAX_WARM_MAGNITUDE:
        return None
    return a


def usable_warm_start(warm: object, qp: QuadraticProgram) -> WarmStart | None:
    """The parts of ``warm`` a backend may use for ``qp``, or ``None`` for a cold start.

    ``z`` must be a finite real (n,) array with entries within
    :data:`MAX_WARM_MAGNITUDE`, else the whole guess is dropped; a dual that is
    wrongly sized, non-finite or huge is dropped alone (``None``).
    """
    if not isinstance(warm, WarmStart):
        return None
    z = _usable_part(warm.z, qp.n)
    if z is None:
        return None
    return WarmStart(
        z,
        _usable_part(warm.y_eq, qp.A.shape[0]),
        _usable_part(warm.y_ineq, qp.C.shape[0]),
        _usable_part(warm.y_box, qp.n),
    )


def check_qp(qp: object) -> QuadraticProgram:
    """``qp`` when it is a well-formed :class:`~sqpnav.qp.QuadraticProgram`.

    Every backend calls this before handing the QP to its solver (values
    written into the arrays after construction are checked again); raises
    :class:`~sqpnav.errors.InputError` naming the bad field otherwise.
    """
    if not isinstance(qp, QuadraticProgram):
        raise InputError(f"qp must be a QuadraticProgram, got {type(qp).__name__}")
    qp.validate()
    return qp


#: words of a status text that mean no usable solution, checked before any success word
#: (``"infeasible_inaccurate"``, ``"Not solved"``, SCS's ``"unbounded (inaccurate -
#: reached max_iters)"`` are failures, whatever else the text says)
_FAILURE_WORDS: tuple[tuple[str, SolveStatus], ...] = (
    ("dual infeasible", SolveStatus.DUAL_INFEASIBLE),
    ("unbounded", SolveStatus.DUAL_INFEASIBLE),
    ("infeasible", SolveStatus.PRIMAL_INFEASIBLE),
    ("closest primal feasible", SolveStatus.PRIMAL_INFEASIBLE),
    ("not solved", SolveStatus.UNKNOWN),
    ("unsolved", SolveStatus.UNKNOWN),
    ("not run", SolveStatus.UNKNOWN),
    ("unfinished", SolveStatus.UNKNOWN),
    ("indeterminate", SolveStatus.UNKNOWN),
    ("interrupt", SolveStatus.UNKNOWN),
    ("sigint", SolveStatus.UNKNOWN),
    ("callback", SolveStatus.UNKNOWN),
    ("non convex", SolveStatus.NUMERICAL_ERROR),
    ("nonconvex", SolveStatus.NUMERICAL_ERROR),
    ("numer", SolveStatus.NUMERICAL_ERROR),
    ("insufficient progress", SolveStatus.NUMERICAL_ERROR),
    ("error", SolveStatus.NUMERICAL_ERROR),
    ("fail", SolveStatus.NUMERICAL_ERROR),
    ("nan", SolveStatus.NUMERICAL_ERROR),
    ("invalid", SolveStatus.NUMERICAL_ERROR),
)


def map_status_text(text: str, found: bool) -> SolveStatus:
    """Map a solver's status text to :class:`SolveStatus` (qpsolvers and ProxQP texts).

    Failure words (infeasible, unbounded, not solved, interrupted, numerical
    error, ...) win over success words, so that ``"infeasible_inaccurate"``
    or ``"Not solved"`` never map to a success. A solved or optimal text
    that also says inaccurate, almost or reduced accuracy (SCS's
    ``"solved (inaccurate - reached max_iters)"``) is ``SOLVED_INACCURATE``;
    iteration and time limits map to their statuses. An empty text falls back
    to ``found`` (qpsolvers' strict flag: ``SOLVED`` or ``UNKNOWN``); an
    unrecognized one is ``UNKNOWN`` whatever ``found`` says.
    """
    t = " ".join(str(text).lower().replace("_", " ").replace("-", " ").split())
    if not t:
        return SolveStatus.SOLVED if found else SolveStatus.UNKNOWN
    for word, status in _FAILURE_WORDS:
        if word in t:
            return status
    solved = "solved" in t or "optimal" in t or t == "success"
    if "suboptimal" in t:
        return SolveStatus.SOLVED_INACCURATE
    if solved and ("inaccurate" in t or "almost" in t or "reduced accuracy" in t):
        return SolveStatus.SOLVED_INACCURATE
    if "max" in t and "iter" in t:
        return SolveStatus.MAX_ITERATIONS
    if ("time" in t and "limit" in t) or "max time" in t:
        return SolveStatus.TIME_LIMIT
    if solved and "inaccurate" not in t:
        return SolveStatus.SOLVED
    return SolveStatus.UNKNOWN
