"""A backend wrapper that corrupts a share of the solves, to test what uses them.

:class:`FaultInjectingBackend` wraps any :class:`~sqpnav.solvers.base.SolverBackend`
(the documented way to replace a planner's solver) and, with a given
probability per solve, hands back one of the faults of :data:`FAULTS` instead
of the real result, while still reporting success where the fault says so.
The planner must never act on such a solution: see ``docs/planner.md``
("Verified plans") and ``benchmarks/bench_faults.py``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from sqpnav.errors import ConfigError
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import SolverBackend, WarmStart
from sqpnav.solvers.status import QPResult, SolveStatus

__all__ = ["FAULTS", "FaultInjectingBackend", "InjectedFault"]

#: the fault classes, each a corruption of the real result ``z`` (n,):
#:
#: ``random``      standard normal entries ×10, status ``solved``
#: ``huge``        every entry 1e6, ``solved``
#: ``scaled``      ``5·z``, ``solved``
#: ``integer``     ``z`` rounded to an ``int64`` array, ``solved``
#: ``complex``     ``z`` as a ``complex128`` array, ``solved``
#: ``object``      ``z`` as an ``object`` array, ``solved``
#: ``nan``         ``z`` with a NaN in a random quarter of its entries, ``solved``
#: ``wrong_size``  ``z`` without its last entry, ``solved``
#: ``wrong_type``  ``z`` as a Python list, ``solved``
#: ``raising``     the solve raises ``RuntimeError``
#: ``hanging``     the solve runs ``hang_s`` past ``time_limit`` and returns the
#:                 iterate it had then (``z`` + noise) with status ``time_limit``
#: ``inaccurate``  ``z`` + N(0, 0.1²) noise with status ``solved_inaccurate``
#: ``bad_status``  the real ``z`` with the status string ``"solved"`` (not a SolveStatus)
FAULTS: tuple[str, ...] = (
    "random",
    "huge",
    "scaled",
    "integer",
    "complex",
    "object",
    "nan",
    "wrong_size",
    "wrong_type",
    "raising",
    "hanging",
    "inaccurate",
    "bad_status",
)


class InjectedFault(RuntimeError):
    """What the ``raising`` fault raises."""


class FaultInjectingBackend:
    """Wraps ``inner`` and replaces a share of its results by a fault.

    Parameters
    ----------
    inner : SolverBackend
        The real backend (always called, so its session state stays realistic).
    faults : str or sequence of str
        Fault classes of :data:`FAULTS`; each corrupted solve draws one uniformly.
    rate : float
        Probability in [0, 1] that a solve is corrupted.
    seed : int
        Seed of the draws (same seed, same faults at the same solves).
    time_limit : float
        The ``hanging`` fault's time limit [s] (keep it short in tests).
    hang_s : float
        How far past ``time_limit`` the ``hanging`` fault runs [s].

    Attributes
    ----------
    solves : int
        Solves so far.
    injected : dict[str, int]
        Corrupted solves per fault class.
    last_fault : str or None
        The fault of the last solve (``None``: it was not corrupted).
    """

    def __init__(
        self,
        inner: SolverBackend,
        faults: str | Sequence[str] = FAULTS,
        rate: float = 0.3,
        seed: int = 0,
        time_limit: float = 0.002,
        hang_s: float = 0.001,
    ) -> None:
        names = (faults,) if isinstance(faults, str) else tuple(faults)
        bad = [f for f in names if f not in FAULTS]
        if bad or not names:
            raise ConfigError(f"faults must be among {FAULTS}, got {names!r}")
        if not 0.0 <= float(rate) <= 1.0:
            raise ConfigError(f"rate must be in [0, 1], got {rate!r}")
        if not (time_limit >= 0.0 and hang_s >= 0.0):
            raise ConfigError(f"time_limit and hang_s must be >= 0, got {time_limit!r}, {hang_s!r}")
        self.inner = inner
        self.name: str = str(getattr(inner, "name", type(inner).__name__))
        self.persistent: bool = bool(getattr(inner, "persistent", False))
        self.faults = names
        self.rate = float(rate)
        self.time_limit, self.hang_s = float(time_limit), float(hang_s)
        self._rng = np.random.default_rng(seed)
        self.solves = 0
        self.injected: dict[str, int] = dict.fromkeys(names, 0)
        self.last_fault: str | None = None

    def __getattr__(self, attr: str) -> Any:  # e.g. uses_warm_start of the inner backend
        if attr == "inner":
            raise AttributeError(attr)
        return getattr(self.inner, attr)

    def reset(self) -> None:
        """Reset the inner backend."""
        self.inner.reset()

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> Any:
        """The inner result, or (with probability ``rate``) a fault of it."""
        self.solves += 1
        res = self.inner.solve(qp, warm)
        self.last_fault = None
        if self._rng.random() >= self.rate:
            return res
        fault = self.faults[int(self._rng.integers(len(self.faults)))]
        self.last_fault = fault
        self.injected[fault] += 1
        return self._corrupt(fault, qp, res)

    def _corrupt(self, fault: str, qp: QuadraticProgram, res: QPResult) -> Any:
        rng = self._rng
        z = res.z if res.z is not None else np.zeros(qp.n)
        solved = SolveStatus.SOLVED
        if fault == "raising":
            raise InjectedFault("injected solver fault")
        if fault == "hanging":
            time.sleep(self.time_limit + self.hang_s)  # a solver still iterating
            bad = z + rng.normal(0.0, 0.1, z.shape)
            return replace(res, z=bad, status=SolveStatus.TIME_LIMIT, raw_status="time limit")
        if fault == "inaccurate":
            bad = z + rng.normal(0.0, 0.1, z.shape)
            return replace(res, z=bad, status=SolveStatus.SOLVED_INACCURATE)
        if fault == "bad_status":
            return replace(res, z=z, status="solved")  # type: ignore[arg-type]
        out: Any
        if fault == "random":
            out = 10.0 * rng.standard_normal(qp.n)
        elif fault == "huge":
            out = np.full(qp.n, 1e6)
        elif fault == "scaled":
            out = 5.0 * z
        elif fault == "integer":
            out = np.rint(z).astype(np.int64)
        elif fault == "complex":
            out = z.astype(np.complex128)
        elif fault == "object":
            out = z.astype(object)
        elif fault == "nan":
            out = z.copy()
            out[rng.random(z.shape) < 0.25] = np.nan
            out[int(rng.integers(z.size))] = np.nan
        elif fault == "wrong_size":
            out = z[:-1].copy()
        else:  # wrong_type
            out = z.tolist()
        return replace(res, z=out, status=solved, raw_status="solved")
