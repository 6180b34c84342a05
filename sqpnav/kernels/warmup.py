"""Compile (or load from numba's cache) every kernel before the first plan needs it."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from sqpnav import kernels
from sqpnav.kernels.chance import halfspace, halfspaces_into, margins_into, unreachable_into
from sqpnav.kernels.checks import (
    all_finite,
    assembled_values_ok,
    csc_product,
    objective_finite,
    same_finiteness,
    sides_ok,
    verified_product,
    worst_violation,
)
from sqpnav.kernels.fill import default_fill
from sqpnav.kernels.limits import within_box_rate
from sqpnav.kernels.merit import merit_into
from sqpnav.kernels.scatter import scatter
from sqpnav.kernels.unicycle import dynamics_values, rollout_into, steer_into

__all__ = ["compile_or_disable", "warm_up"]

_done = False


def warm_up() -> None:
    """Run every kernel once on a tiny problem (once per process; nothing without numba).

    With the argument types of the callers (:func:`~sqpnav.kernels.plain` arrays:
    float64 values, int64 positions, int32 sparse indices), so that these are the
    kernels' only compiled versions.

    :class:`~sqpnav.planner.Planner` calls this on construction, so that the
    compilation (seconds, once per machine with numba's cache) or the loading
    of the compiled code (milliseconds) never falls into a plan's deadline.
    """
    global _done
    if _done or not kernels.ENABLED:
        return
    compile_or_disable(_run_each)
    _done = True


def compile_or_disable(run: Callable[[], None]) -> None:
    """``run()`` (kernel calls that compile them); on any error, the numpy path from now on.

    A broken numba must not break the planner: :data:`sqpnav.kernels.ENABLED`
    becomes ``False`` with a ``RuntimeWarning`` naming the error.
    """
    try:
        run()
    except Exception as exc:
        kernels.ENABLED = False
        warnings.warn(
            f"sqpnav.kernels disabled, the numpy path is used: {type(exc).__name__}: {exc}",
            RuntimeWarning,
            stacklevel=3,
        )


def _run_each() -> None:
    """Every kernel once, with the callers' argument types."""
    f8, i4, i8 = np.float64, np.int32, np.int64
    x0 = np.zeros(3)
    U = np.zeros((1, 2, 2))
    states = np.empty((1, 3, 3))
    rollout_into(x0, U, 0.1, states)
    within_box_rate(np.zeros((2, 2)), np.zeros(2), -np.ones(2), np.ones(2), np.ones(2))
    steer_into(x0, np.ones((2, 2)), 1.0, np.zeros(2), 0.1, np.ones(2), -np.ones(2), np.ones(2),
               2.0, 0.3, np.empty((2, 2)))  # fmt: skip
    a_pos, b_pos = np.arange(5, dtype=i8), np.arange(5, 11, dtype=i8)
    dynamics_values(np.zeros((3, 3)), np.zeros((2, 2)), 0.1, np.zeros((3, 3)), np.zeros(20), a_pos,
                    b_pos, np.empty((2, 3)))  # fmt: skip
    mu, cov = np.ones((2, 1, 2)), np.ones((2, 1))
    radii, z, p0 = np.ones(1), np.ones((2, 1)), np.zeros(2)
    pos = np.zeros((2, 2))
    halfspace(0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.5, 1.0, p0)
    halfspaces_into(pos, mu, cov, cov, cov, radii, z, p0, np.empty((2, 1, 2)),
                    np.empty((2, 1)))  # fmt: skip
    default_fill(x0, np.zeros((3, 3)), np.zeros((2, 2)), 0.1, mu, cov, cov, cov, radii, z, 0.0,
                 pos, p0, p0, 0.0, np.ones(5), np.zeros(20), a_pos, b_pos, np.zeros(8),
                 np.arange(4, dtype=i8).reshape(2, 2, 1), np.zeros(6), np.zeros(6), np.zeros(9),
                 np.arange(6, dtype=i8).reshape(2, 3), np.array([0, 1, 2, 6], dtype=i8),
                 np.empty(20), np.empty(6), np.empty(8), np.empty(6), np.empty(6),
                 np.empty(9), np.zeros((3, 3)))  # fmt: skip
    margins_into(np.zeros((1, 2, 2)), mu, cov, cov, cov, radii, z, p0, np.empty((1, 2, 1)))
    unreachable_into(mu, cov, cov, cov, radii, z, p0, np.ones(2),
                     np.empty(1, dtype=np.bool_))  # fmt: skip
    w2 = np.ones(2)
    merit_into(x0, U, 0.1, np.zeros((2, 2)), p0, p0, 0.0, 1.0, 1.0, w2, w2, 1.0, mu, cov, cov,
                  cov, radii, z, 1.0, 1.0, np.ones(2), np.empty(1), np.empty(1),
                  np.empty((1, 2, 1)), states)  # fmt: skip
    v = np.zeros(3, dtype=f8)
    scatter(v, np.arange(3, dtype=i8), np.empty(3))
    all_finite(v)
    sides_ok(v, v)
    data, indices, indptr = np.ones(3), np.arange(3, dtype=i4), np.arange(4, dtype=i4)
    worst_violation(data, indices, indptr, v, data, indices, indptr, v, v, v, v, v)
    verified_product(data, indices, indptr, v, data, indices, indptr, v, v, v, v, data, indices,
                     indptr, v, np.empty(3))  # fmt: skip
    objective_finite(data, indices, indptr, v, v)
    csc_product(data, indices, indptr, v, np.empty(3))
    assembled_values_ok(v, v, v, v, v, v)
    same_finiteness(v, np.ones(3, dtype=np.bool_))
