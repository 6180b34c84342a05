"""The QP of one SQP iteration in one compiled pass, for the default configuration.

:class:`DefaultFill` is a :class:`~sqpnav.qp.QPBuilder`'s fast path for its most
common configuration: the default terms (:func:`~sqpnav.terms.default_terms`, in
their order: reference tracking, terminal cost, control effort, control rate,
heading, the Gaussian chance constraints, the rate limit) with no other term, and
the :class:`~sqpnav.models.Unicycle`. For that configuration the rows, columns and
constant values of every term are fixed once the layout is, so the linearization of
the chance constraints and the value fill of every term reduce to one compiled pass
(:func:`~sqpnav.kernels.fill.default_fill`) that writes the QP's data arrays in the
builder's patterns. :meth:`DefaultFill.of` gives ``None`` for every other
configuration (another term, another model, numba missing): the modular path —
``ConstraintData.halfspaces`` and :meth:`QPBuilder.build
<sqpnav.qp.QPBuilder.build>`, term by term — stays the reference
(``tests/test_default_fill.py`` holds the two to be bit-identical on random
configurations and the plans of closed loops to 1e-9) and the path of every other configuration.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.kernels import plain
from sqpnav.kernels.fill import default_fill
from sqpnav.models.unicycle import Unicycle
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.risk.constraints import ConstraintData
from sqpnav.terms import (
    ControlEffort,
    ControlRate,
    GaussianChanceConstraint,
    HeadingTracking,
    RateLimit,
    ReferenceTracking,
    TerminalCost,
)

if TYPE_CHECKING:
    from sqpnav.qp.builder import QPBuilder

__all__ = ["DEFAULT_TERM_TYPES", "DefaultFill"]

#: the term types of the configuration the fast path serves, in assembly order
DEFAULT_TERM_TYPES: tuple[type, ...] = (
    ReferenceTracking,
    TerminalCost,
    ControlEffort,
    ControlRate,
    HeadingTracking,
    GaussianChanceConstraint,
    RateLimit,
)


class DefaultFill:
    """The default configuration's QP values from one compiled call (see the module docstring).

    Parameters
    ----------
    builder : QPBuilder
        A builder of the default configuration (use :meth:`of`, which checks it).
    """

    def __init__(self, builder: QPBuilder) -> None:
        L = builder.layout
        N, Mc = L.horizon, L.capacity
        self.builder = builder
        terms = builder.terms
        slots = dict(zip((type(t) for t in terms), builder._slots, strict=True))
        track, goal, _, rate, heading, chance, _ = terms
        assert isinstance(rate, ControlRate) and isinstance(chance, GaussianChanceConstraint)
        self._weights = plain(
            [track.weight, goal.weight, rate.weights[0], rate.weights[1], heading.weight]  # type: ignore[attr-defined]
        )
        self._term_weights = (track.weight, goal.weight, rate.weights, heading.weight)  # type: ignore[attr-defined]
        self._horizon = N
        # the constant part of q: the slack penalty, as the chance term writes it
        q0 = np.zeros(L.n_variables)
        chance.gradient(L, slots[GaussianChanceConstraint], None, q0)
        self._q0 = plain(q0)
        self._state_cols = plain(np.arange(L.n_variables)[L.state_slice].reshape(N, L.nx), np.int64)
        # the constant CSC data of C: the declared row values scattered
        c_template = np.zeros(builder.C_pattern.nnz)
        c_template[builder._c_position] = builder._c_values
        self._c_template = plain(c_template)
        chance_slots = slots[GaussianChanceConstraint]
        seg = next(seg for t, _, seg in builder._row_terms if t is chance)
        n = N * Mc  # the segment holds [n_x (N·Mc), n_y (N·Mc), 1 (N·Mc)]
        pos = builder._c_position[seg]
        self._normal_pos = plain(np.stack([pos[:n], pos[n : 2 * n]]).reshape(2, N, Mc), np.int64)
        rate_rows = [s.rows.start for t, s, _ in builder._row_terms if type(t) is RateLimit]
        self._rows = plain(
            [
                chance_slots.rows.start,
                Mc,
                rate_rows[0] if rate_rows and L.n_rate else -1,
                L.control_slice.start,
            ],
            np.int64,
        )
        self._lower, self._upper = plain(builder._lower), plain(builder._upper)
        self._a_template = plain(builder._a_data)

    @classmethod
    def of(cls, builder: QPBuilder) -> DefaultFill | None:
        """The fast path of ``builder``, or ``None`` when its configuration is not the default.

        The default: the terms of :data:`DEFAULT_TERM_TYPES` exactly (type and order,
        the heading on state 2) and the :class:`~sqpnav.models.Unicycle` whose dynamics
        rows the compiled kernel writes. The caller uses it only while
        :data:`sqpnav.kernels.ENABLED` (numba installed and not switched off).
        """
        terms = builder.terms
        if (
            not builder._unicycle_rows
            or type(builder.model) is not Unicycle
            or len(terms) != len(DEFAULT_TERM_TYPES)
            or any(type(t) is not k for t, k in zip(terms, DEFAULT_TERM_TYPES, strict=True))
            or terms[4].index != 2  # type: ignore[attr-defined]
            or builder.layout.nu != 2
            or builder.layout.extra_variables != 0
            or builder.layout.extra_rows != 0
        ):
            return None
        return cls(builder)

    def build(
        self,
        x0: np.ndarray,
        states: np.ndarray,
        controls: np.ndarray,
        obstacles: ConstraintData,
        backoff: float,
        reference: np.ndarray,
        goal: np.ndarray,
        previous_control: np.ndarray,
        heading: float,
    ) -> QuadraticProgram:
        """The QP linearized at ``states`` (N+1, 3), ``controls`` (N, 2) [m, rad; m/s, rad/s].

        The same QP as ``builder.build(StepData(x0, states, controls, normals, offsets
        + backoff, reference, goal, previous_control, heading, obstacles))`` with the
        half-spaces ``normals, offsets = obstacles.halfspaces(states[1:, :2], x0[:2])``
        (bit for bit). ``x0`` (3,), ``obstacles`` with at most the layout's capacity,
        ``backoff`` [m], ``reference`` (N, 2), ``goal`` (2,), ``previous_control``
        (2,), ``heading`` [rad].
        """
        b = self.builder
        mu, (ca, cb, cc) = obstacles.stage_major()
        a_data = np.empty(self._a_template.shape[0])
        c_data = np.empty(self._c_template.shape[0])
        rhs = np.empty(3 * controls.shape[0])
        lower = np.empty(self._lower.shape[0])
        upper = np.empty(self._lower.shape[0])
        q = np.empty(self._q0.shape[0])
        a0 = np.zeros((3, 3))
        default_fill(
            plain(x0),
            plain(states),
            plain(controls),
            float(b.dt),
            plain(mu),
            plain(ca),
            plain(cb),
            plain(cc),
            plain(obstacles.safety_radii),
            plain(obstacles.z),
            float(backoff),
            plain(reference),
            plain(goal),
            plain(previous_control),
            float(heading),
            self._weights,
            self._a_template,
            b._a_pos,
            b._b_pos,
            self._c_template,
            self._normal_pos,
            self._lower,
            self._upper,
            self._q0,
            self._state_cols,
            self._rows,
            a_data,
            rhs,
            c_data,
            lower,
            upper,
            q,
            a0,
        )
        rhs[:3] += a0 @ x0
        # the cost constant as the terms compute it (the sums in numpy's order)
        w = self._term_weights
        constant = 0.0
        constant += w[0] * float((reference * reference).sum())
        constant += w[1] * float(goal @ goal)
        constant += float(w[2] @ (previous_control * previous_control))
        constant += w[3] * self._horizon * heading**2
        return QuadraticProgram.assembled(
            P=b._P,
            q=q,
            A=b.A_pattern.with_data(a_data),
            b=rhs,
            C=b.C_pattern.with_data(c_data),
            c_lower=lower,
            c_upper=upper,
            lb=b._lb,
            ub=b._ub,
            layout=b.layout,
            constant=constant,
        )
