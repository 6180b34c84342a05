"""Variable and constraint layout of the planner QP.

Variables ``z = [x_1..x_N, u_0..u_{N−1}, σ, e]`` with ``x_k ∈ R^nx``,
``u_k ∈ R^nu``, one slack ``σ_kj`` per stage ``k = 1..N`` and obstacle slot
``j < capacity`` (row-major in ``(k, j)``) and the ``extra_variables`` of
additional terms (:mod:`sqpnav.terms`). Inequality rows: the chance rows, the
rate rows, then the ``extra_rows`` of additional terms.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from sqpnav._validation import positive_int
from sqpnav.errors import ConfigError

__all__ = ["QPLayout"]


@dataclass(frozen=True)
class QPLayout:
    """Index bookkeeping for horizon ``N`` and obstacle capacity ``capacity``.

    Attributes
    ----------
    horizon : int
    capacity : int
        Number of obstacle slots (present obstacles + inactive padding).
    nx, nu : int
        State and control dimensions.
    rate_rows : bool
        Whether the control-rate (acceleration) rows exist.
    extra_variables, extra_rows : int
        Variables and inequality rows of additional terms, after the others.
    """

    horizon: int
    capacity: int
    nx: int = 3
    nu: int = 2
    rate_rows: bool = True
    extra_variables: int = 0
    extra_rows: int = 0

    def __post_init__(self) -> None:
        positive_int("horizon", self.horizon)
        if isinstance(self.capacity, bool) or not isinstance(self.capacity, int | np.integer):
            raise ConfigError(f"capacity must be an integer >= 0, got {self.capacity!r}")
        if self.capacity < 0:
            raise ConfigError(f"capacity must be an integer >= 0, got {self.capacity!r}")
        positive_int("nx", self.nx)
        positive_int("nu", self.nu)
        for name in ("extra_variables", "extra_rows"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise ConfigError(f"{name} must be an integer >= 0, got {v!r}")

    @cached_property
    def n_states(self) -> int:
        """Number of state variables ``nx·N``."""
        return self.nx * self.horizon

    @cached_property
    def n_controls(self) -> int:
        """Number of control variables ``nu·N``."""
        return self.nu * self.horizon

    @cached_property
    def n_slacks(self) -> int:
        """Number of slack variables ``N·capacity``."""
        return self.horizon * self.capacity

    @cached_property
    def n_variables(self) -> int:
        """Total number of QP variables."""
        return self.n_states + self.n_controls + self.n_slacks + self.extra_variables

    @cached_property
    def n_eq(self) -> int:
        """Number of equality (dynamics) rows."""
        return self.nx * self.horizon

    @cached_property
    def n_chance(self) -> int:
        """Number of chance-constraint rows ``N·capacity``."""
        return self.horizon * self.capacity

    @cached_property
    def n_rate(self) -> int:
        """Number of control-rate rows."""
        return self.nu * self.horizon if self.rate_rows else 0

    @cached_property
    def n_ineq(self) -> int:
        """Number of general inequality rows (chance + rate + extra)."""
        return self.n_chance + self.n_rate + self.extra_rows

    @cached_property
    def state_slice(self) -> slice:
        """Slice of ``x_1..x_N`` in ``z``."""
        return slice(0, self.n_states)

    @cached_property
    def control_slice(self) -> slice:
        """Slice of ``u_0..u_{N−1}`` in ``z``."""
        return slice(self.n_states, self.n_states + self.n_controls)

    @cached_property
    def slack_slice(self) -> slice:
        """Slice of ``σ`` in ``z``."""
        start = self.n_states + self.n_controls
        return slice(start, start + self.n_slacks)

    @cached_property
    def extra_slice(self) -> slice:
        """Slice of the additional terms' variables in ``z``."""
        return slice(self.n_variables - self.extra_variables, self.n_variables)

    def state_col(self, k: np.ndarray | int, i: np.ndarray | int) -> np.ndarray:
        """Column of ``x_k[i]`` for ``k = 1..N``."""
        return np.asarray(self.nx * (np.asarray(k) - 1) + np.asarray(i))

    def control_col(self, k: np.ndarray | int, i: np.ndarray | int) -> np.ndarray:
        """Column of ``u_k[i]`` for ``k = 0..N−1``."""
        return np.asarray(self.n_states + self.nu * np.asarray(k) + np.asarray(i))

    def slack_col(self, k: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
        """Column of ``σ_kj`` for ``k = 1..N``, slot ``j``."""
        return np.asarray(
            self.n_states + self.n_controls + self.capacity * (np.asarray(k) - 1) + np.asarray(j)
        )

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """States (N, nx), controls (N, nu), slacks (N, capacity) of a solution ``z``."""
        return (
            z[self.state_slice].reshape(self.horizon, self.nx),
            z[self.control_slice].reshape(self.horizon, self.nu),
            z[self.slack_slice].reshape(self.horizon, self.capacity),
        )

    def join(
        self,
        states: np.ndarray,
        controls: np.ndarray,
        slacks: np.ndarray,
        extra: np.ndarray | None = None,
    ) -> np.ndarray:
        """The inverse of :meth:`split` (``extra``: the additional variables, default 0)."""
        e = np.zeros(self.extra_variables) if extra is None else np.ravel(extra)
        return np.concatenate([states.ravel(), controls.ravel(), slacks.ravel(), e])
