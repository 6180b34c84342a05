"""What the planner carries from one call to the next: :class:`PlannerMemory`.

A snapshot is immutable (read-only array copies); :func:`checked_memory`
validates one built by hand before :meth:`~sqpnav.planner.Planner.restore`
adopts it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

from sqpnav._validation import as_array
from sqpnav.errors import InputError
from sqpnav.solvers.base import MAX_WARM_MAGNITUDE, WarmStart

__all__ = ["PlannerMemory", "checked_memory", "frozen_copy"]


@dataclass(frozen=True)
class PlannerMemory:
    """A snapshot of :class:`~sqpnav.planner.Planner`'s between-call memory.

    See :meth:`~sqpnav.planner.Planner.memory`.

    Attributes
    ----------
    previous_controls : (N, 2) or None
        The last returned plan's controls [m/s, rad/s] (``None``: no plan yet);
        the next call starts from it shifted by one step.
    previous_control : (2,)
        The control assumed applied during the last step [m/s, rad/s].
    warm_start : WarmStart or None
        The QP solution kept for warm-starting the solver.
    multistart_backoff : (int, int)
        Current backoff length and steps still to skip before the next
        multistart [control steps] (see :class:`~sqpnav.config.SQPSettings`);
        ``(0, 0)``: none.
    start_schedule : (str or None, tuple of str)
        The multistart schedule under a deadline
        (:class:`~sqpnav.planner.multistart.StartSchedule`): the alternative
        start that gave the last plan (``None``: the warm start) and the starts
        the deadline cut in the last step; ``(None, ())``: no history.
    work_estimates : (float, float, float, float)
        The measured durations the deadline uses to decide what still fits
        (:class:`~sqpnav.planner.deadline.WorkEstimates`): one SQP iteration,
        the result assembly, an iteration's work after its QP solve and how
        far a solve that used its time limit up ran past it [s];
        ``(0.0, 0.0, 0.0, 0.0)``: none measured yet (a snapshot of three,
        from before the overrun was measured, restores an overrun of 0).

    The arrays of a snapshot taken by :meth:`~sqpnav.planner.Planner.memory`
    are read-only copies, so that a snapshot cannot change after it is taken.
    """

    previous_controls: np.ndarray | None
    previous_control: np.ndarray
    warm_start: WarmStart | None
    multistart_backoff: tuple[int, int] = (0, 0)
    start_schedule: tuple[str | None, tuple[str, ...]] = (None, ())
    work_estimates: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)


@overload
def frozen_copy(arr: np.ndarray) -> np.ndarray: ...


@overload
def frozen_copy(arr: None) -> None: ...


def frozen_copy(arr: np.ndarray | None) -> np.ndarray | None:
    """A read-only copy of ``arr`` (``None`` stays ``None``)."""
    if arr is None:
        return None
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


def frozen_warm_start(warm: WarmStart | None) -> WarmStart | None:
    """A warm start whose arrays are read-only copies (``None`` stays ``None``)."""
    if warm is None:
        return None
    return WarmStart(
        frozen_copy(warm.z),
        frozen_copy(warm.y_eq),
        frozen_copy(warm.y_ineq),
        frozen_copy(warm.y_box),
    )


def checked_memory(memory: object, horizon: int) -> PlannerMemory:
    """``memory`` with its arrays copied and checked, for a planner of horizon ``N``.

    Parameters
    ----------
    memory : PlannerMemory
        ``previous_controls`` (N, 2) or ``None``, ``previous_control`` (2,), finite;
        ``warm_start`` a :class:`~sqpnav.solvers.WarmStart` or ``None``, its
        arrays 1-D, finite and within ±:data:`~sqpnav.solvers.base.MAX_WARM_MAGNITUDE`
        (copied: a NaN or 1e300 guess made a ProxQP plan run for 90 s);
        ``multistart_backoff`` two integers ≥ 0; ``start_schedule`` a start
        name or ``None`` and a tuple of start names; ``work_estimates`` four (or three)
        finite durations ≥ 0 [s].
    horizon : int
        ``N``.

    Raises
    ------
    InputError
        Naming the first bad field and its value.
    """
    if not isinstance(memory, PlannerMemory):
        raise InputError(f"memory must be a PlannerMemory, got {type(memory).__name__}")
    prev = memory.previous_controls
    controls = None if prev is None else as_array("memory.previous_controls", prev, (horizon, 2))
    control = as_array("memory.previous_control", memory.previous_control, (2,))
    if memory.warm_start is not None and not isinstance(memory.warm_start, WarmStart):
        raise InputError(
            f"memory.warm_start must be a WarmStart or None, got {type(memory.warm_start).__name__}"
        )
    backoff = memory.multistart_backoff
    if not _is_pair_of(backoff, _is_count):
        raise InputError(f"memory.multistart_backoff must be two integers >= 0, got {backoff!r}")
    schedule = memory.start_schedule
    if (
        not isinstance(schedule, tuple)
        or len(schedule) != 2
        or not (schedule[0] is None or isinstance(schedule[0], str))
        or not isinstance(schedule[1], tuple)
        or not all(isinstance(n, str) for n in schedule[1])
    ):
        raise InputError(
            "memory.start_schedule must be (a start name or None, a tuple of start names), "
            f"got {schedule!r}"
        )
    est = memory.work_estimates
    if not (_is_tuple_of(est, _is_duration, 4) or _is_tuple_of(est, _is_duration, 3)):
        raise InputError(
            f"memory.work_estimates must be four (or three) finite durations >= 0, got {est!r}"
        )
    warm = _checked_warm_start(memory.warm_start)
    return PlannerMemory(
        controls,
        control,
        warm,
        (int(backoff[0]), int(backoff[1])),
        (schedule[0], schedule[1]),
        (float(est[0]), float(est[1]), float(est[2]), float(est[3]) if len(est) > 3 else 0.0),
    )


def _is_pair_of(value: object, element_ok: Callable[[Any], bool]) -> bool:
    """Whether ``value`` is a tuple of two elements, neither a bool, that pass ``element_ok``."""
    return _is_tuple_of(value, element_ok, 2)


def _is_tuple_of(value: object, element_ok: Callable[[Any], bool], size: int) -> bool:
    """Whether ``value`` is a tuple of ``size`` elements, none a bool, that pass ``element_ok``."""
    return (
        isinstance(value, tuple)
        and len(value) == size
        and all(not isinstance(v, bool) and element_ok(v) for v in value)
    )


def _is_count(v: object) -> bool:
    """Whether ``v`` is an integer ≥ 0."""
    return isinstance(v, int | np.integer) and bool(v >= 0)


def _is_duration(v: object) -> bool:
    """Whether ``v`` is a finite real number ≥ 0 (a duration [s])."""
    return isinstance(v, float | int | np.floating | np.integer) and bool(np.isfinite(v) and v >= 0)


def _checked_warm_start(warm: WarmStart | None) -> WarmStart | None:
    """A copy of ``warm`` with every array checked (finite, 1-D, bounded), or ``None``."""
    if warm is None:
        return None
    parts: list[np.ndarray | None] = []
    for name in ("z", "y_eq", "y_ineq", "y_box"):
        v = getattr(warm, name)
        if v is None:
            parts.append(None)
            continue
        a = as_array(f"memory.warm_start.{name}", v, (None,))
        big = np.abs(a) > MAX_WARM_MAGNITUDE
        if big.any():
            i = int(np.flatnonzero(big)[0])
            raise InputError(
                f"memory.warm_start.{name}[{i}] must be within ±{MAX_WARM_MAGNITUDE:g}, "
                f"got {a[i]:g}"
            )
        parts.append(a)
    return WarmStart(*parts)
