"""Residuals of a QP solution, and the check every solution passes before it is used.

One definition serves the planner (which rejects a solution that fails it) and
``sqpnav bench qp`` (which counts a solve as a success only when its residuals
are small). The quantities are those of qpsolvers' ``Solution``
(``primal_residual``, ``dual_residual``, ``duality_gap``, ``is_optimal``), in
the conventions of :class:`~sqpnav.solvers.status.QPResult`
(``∇f + Aᵀy_eq + Cᵀy_ineq + y_box = 0``; ``y > 0`` at an upper side, ``y < 0``
at a lower side), all in the max-norm:

* primal residual ``r_p = max(|Az − b|, (l − Cz)⁺, (Cz − u)⁺, (lb − z)⁺, (z − ub)⁺)``;
* dual residual ``r_d = ‖Pz + q + Aᵀy_eq + Cᵀy_ineq + y_box‖∞``, or the
  largest multiplier on an infinite side when that is larger (dual infeasibility);
* duality gap ``r_g = |zᵀPz + qᵀz + bᵀy_eq + Σ (u·y⁺ − l·y⁻)|`` over the rows of
  ``C`` and the bounds (the primal minus the dual objective; multipliers on
  infinite sides are left out here, they count in ``r_d``).

Each residual is compared with a tolerance ``ε`` relative to the size of the
terms it is made of (OSQP's criterion has this shape; the gap scale is
Clarabel's)::

    r_p ≤ ε·(1 + max(‖Az‖, ‖b‖, ‖Cz‖, ‖z‖ over bounded entries))
    r_d ≤ ε·(1 + max(‖Pz‖, ‖q‖, ‖Aᵀy_eq‖, ‖Cᵀy_ineq‖, ‖y_box‖))
    r_g ≤ ε·(1 + max(|zᵀPz|, |qᵀz|, |bᵀy_eq|, |Σ u·y⁺ − l·y⁻|))

:func:`check_solution` is the planner's test (primal only: the planner acts on
``z``, and duals are optional). It splits the primal residual by row group
(:data:`ROW_GROUPS`: the dynamics equalities, the chance-constraint rows, the
control-rate rows and the variable bounds), each relative to its own terms
(``max(‖rows·z‖, ‖finite sides‖)``; for the bounds ``max(‖finite bounds‖)``),
so that a violated group is named and a large term in one group does not hide
an error in another; and it requires a finite objective. See
``docs/solvers.md`` ("Verification") for the tolerance the planner uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sqpnav import kernels
from sqpnav.kernels import csc_arrays, plain
from sqpnav.kernels.checks import all_finite, verified_product

if TYPE_CHECKING:
    from sqpnav.qp.problem import QuadraticProgram

__all__ = [
    "ROW_GROUPS",
    "VERIFICATION_FACTOR",
    "Residuals",
    "check_solution",
    "checked_objective",
    "finite_vector",
    "group_residuals",
    "solution_residuals",
]

#: the primal row groups :func:`check_solution` tests, in the order it reports them
ROW_GROUPS: tuple[str, ...] = ("dynamics", "chance", "rate", "bounds")

#: the planner accepts a solution whose row-group residuals are within this
#: factor times the tolerance preset's ε (relative). Measured on closed loops
#: (circle crossing, N = 10, every session backend, preset ``default``): the
#: largest residual was 0.35·ε (ProxQP), PIQP and Clarabel below 1e-6·ε.
VERIFICATION_FACTOR = 10.0


@dataclass(frozen=True)
class Residuals:
    """Primal/dual residuals, duality gap and the scales of their tolerance tests.

    Attributes
    ----------
    primal, dual, gap : float
        ``r_p``, ``r_d``, ``r_g`` (module docstring); ``inf`` when undefined
        (no finite solution, or missing multipliers for ``dual`` and ``gap``).
    primal_scale, dual_scale, gap_scale : float
        The sizes of the terms each is made of (the ``max(...)`` above).
    """

    primal: float
    dual: float
    gap: float
    primal_scale: float
    dual_scale: float
    gap_scale: float

    def within(self, eps: float) -> bool:
        """Whether all three are within ``eps`` relative to ``1 + scale``."""
        return (
            self.primal <= eps * (1.0 + self.primal_scale)
            and self.dual <= eps * (1.0 + self.dual_scale)
            and self.gap <= eps * (1.0 + self.gap_scale)
        )


def _amax(v: np.ndarray) -> float:
    return float(np.abs(v).max(initial=0.0))


def _outside(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """``max((lo − v)⁺, (v − hi)⁺)`` (0 for empty arrays; ``±inf`` sides never count)."""
    return float(np.maximum(lo - v, v - hi).max(initial=0.0))


def _finite_amax(*arrays: np.ndarray) -> float:
    return max((_amax(a[np.isfinite(a)]) for a in arrays), default=0.0)


def _support(y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
    """``Σ u·y⁺ − l·y⁻`` over finite sides, and the largest multiplier on an infinite side."""
    yp, ym = np.maximum(y, 0.0), np.maximum(-y, 0.0)
    fh, fl = np.isfinite(hi), np.isfinite(lo)
    bad = max(float(yp[~fh].max(initial=0.0)), float(ym[~fl].max(initial=0.0)))
    sup = float(np.sum(np.where(fh, hi, 0.0) * yp) - np.sum(np.where(fl, lo, 0.0) * ym))
    return sup, bad


def _is_vector(v: object, n: int) -> bool:
    return isinstance(v, np.ndarray) and v.dtype == np.float64 and v.shape == (n,)


def finite_vector(v: object, n: int) -> bool:
    """Whether ``v`` is a finite float64 ``numpy`` vector of shape ``(n,)``."""
    if not _is_vector(v, n):
        return False
    assert isinstance(v, np.ndarray)
    if kernels.ENABLED:  # the same test, compiled
        return bool(all_finite(plain(v)))
    return bool(np.isfinite(v).all())


def solution_residuals(
    qp: QuadraticProgram,
    z: np.ndarray | None,
    y_eq: np.ndarray | None = None,
    y_ineq: np.ndarray | None = None,
    y_box: np.ndarray | None = None,
) -> Residuals:
    """:class:`Residuals` of the primal ``z`` (n,) and the multipliers on ``qp``.

    ``z`` that is missing, not a finite float64 vector of size ``qp.n`` gives
    infinite residuals; missing (or malformed) multipliers give an infinite
    dual residual and gap.
    """
    if z is None or not _is_vector(z, qp.n) or not np.isfinite(z).all():
        return Residuals(math.inf, math.inf, math.inf, 0.0, 0.0, 0.0)
    with np.errstate(all="ignore"):
        Az, Cz = qp.A @ z, qp.C @ z
        primal = max(
            _amax(Az - qp.b), _outside(Cz, qp.c_lower, qp.c_upper), _outside(z, qp.lb, qp.ub)
        )
        bounded = np.isfinite(qp.lb) | np.isfinite(qp.ub)
        p_scale = max(_amax(Az), _amax(qp.b), _amax(Cz), _amax(z[bounded]))
        if not (
            _is_vector(y_eq, qp.A.shape[0])
            and _is_vector(y_ineq, qp.C.shape[0])
            and _is_vector(y_box, qp.n)
        ):
            return Residuals(primal, math.inf, math.inf, p_scale, 0.0, 0.0)
        assert y_eq is not None and y_ineq is not None and y_box is not None
        Pz = qp.P @ z
        ATy, CTy = qp.A.T @ y_eq, qp.C.T @ y_ineq
        s_in, bad_in = _support(y_ineq, qp.c_lower, qp.c_upper)
        s_box, bad_box = _support(y_box, qp.lb, qp.ub)
        dual = max(_amax(Pz + qp.q + ATy + CTy + y_box), bad_in, bad_box)
        d_scale = max(_amax(v) for v in (Pz, qp.q, ATy, CTy, y_box))
        zPz, qz, by = float(z @ Pz), float(qp.q @ z), float(qp.b @ y_eq)
        sup = s_in + s_box
        gap = abs(zPz + qz + by + sup)
        g_scale = max(abs(zPz), abs(qz), abs(by), abs(sup))
    nan_free = [0.0 if math.isnan(v) else v for v in (p_scale, d_scale, g_scale)]
    fix = [math.inf if math.isnan(v) else v for v in (primal, dual, gap)]
    return Residuals(fix[0], fix[1], fix[2], nan_free[0], nan_free[1], nan_free[2])


def group_residuals(qp: QuadraticProgram, z: np.ndarray) -> dict[str, tuple[float, float]]:
    """Primal residual and its scale per row group of :data:`ROW_GROUPS` at ``z`` (n,).

    The chance rows are the first ``qp.layout.n_chance`` rows of ``C``, the
    rate rows the others (see :class:`~sqpnav.qp.QPLayout`). ``z`` must be a
    finite vector of size ``qp.n``.
    """
    n_ch = qp.layout.n_chance
    with np.errstate(all="ignore"):
        Az, Cz = qp.A @ z, qp.C @ z
        lo, hi = qp.c_lower, qp.c_upper
        out = {"dynamics": (_amax(Az - qp.b), max(_amax(Az), _amax(qp.b)))}
        for name, rows in (("chance", slice(0, n_ch)), ("rate", slice(n_ch, None))):
            c, l_, u_ = Cz[rows], lo[rows], hi[rows]
            out[name] = (_outside(c, l_, u_), max(_amax(c), _finite_amax(l_, u_)))
        out["bounds"] = (_outside(z, qp.lb, qp.ub), _finite_amax(qp.lb, qp.ub))
    return out


def check_solution(qp: QuadraticProgram, z: object, tolerance: float) -> str:
    """Why ``z`` must not be used as a solution of ``qp`` (``""`` when it may).

    See :func:`checked_objective`, which also gives the objective the check computed.
    """
    return checked_objective(qp, z, tolerance)[0]


def checked_objective(qp: QuadraticProgram, z: object, tolerance: float) -> tuple[str, float]:
    """Why ``z`` must not be used as a solution of ``qp`` (``""`` when it may).

    ``z`` passes when it is a float64 ``numpy`` vector of shape ``(qp.n,)``, finite,
    with a finite objective, and every row group's primal residual (see
    :func:`group_residuals`) is within ``tolerance·(1 + scale)``. The reason
    names the first failed test, e.g. ``"dynamics residual 0.31 > 1e-4·(1 + 2.5)"``.
    Never raises, never warns.

    Every solution of a planning step runs through this, so the common case is
    fast: when the largest violation of all rows is within ``tolerance`` (which
    implies every group's test, the scales being ≥ 0), the groups are not
    computed one by one.

    Returns
    -------
    tuple of (str, float)
        The reason (``""`` when ``z`` may be used) and the objective
        :meth:`QuadraticProgram.objective <sqpnav.qp.QuadraticProgram.objective>` at
        ``z`` (NaN when a test before it failed), which SQP's line search then
        takes instead of evaluating it again.
    """
    nan = math.nan
    if z is None:
        return "no solution", nan
    if not isinstance(z, np.ndarray):
        return f"a solution of type {type(z).__name__}, expected a numpy array", nan
    if z.dtype != np.float64:
        return f"a solution of dtype {z.dtype}, expected float64", nan
    if z.shape != (qp.n,):
        return f"a solution of shape {z.shape}, expected ({qp.n},)", nan
    if kernels.ENABLED:  # the same tests, compiled
        return _check_compiled(qp, z, tolerance)
    if not np.isfinite(z).all():
        return "a non-finite solution", nan
    with np.errstate(all="ignore"):
        Cz = qp.C @ z
        worst = max(
            float(np.abs(qp.A @ z - qp.b).max(initial=0.0)),
            float(np.maximum(qp.c_lower - Cz, Cz - qp.c_upper).max(initial=0.0)),
            float(np.maximum(qp.lb - z, z - qp.ub).max(initial=0.0)),
        )
        if not worst <= tolerance:  # some group may fail: test each against its scale
            for name, (r, scale) in group_residuals(qp, z).items():
                if not r <= tolerance * (1.0 + scale):  # also rejects a NaN residual
                    return f"{name} residual {r:.3g} > {tolerance:.3g}·(1 + {scale:.3g})", nan
        obj = qp.objective(z)
    return _objective_check(obj)


def _objective_check(obj: float) -> tuple[str, float]:
    if not math.isfinite(obj):
        return f"a non-finite objective ({obj})", obj
    return "", obj


def _check_compiled(qp: QuadraticProgram, z: np.ndarray, tolerance: float) -> tuple[str, float]:
    """:func:`checked_objective` after its type tests, with :mod:`sqpnav.kernels.checks`.

    One compiled pass gives the finiteness of ``z``, the worst violation and ``P z``
    (:func:`~sqpnav.kernels.checks.verified_product`); the objective is then
    :meth:`QuadraticProgram.objective_from_product`, the same number as
    :meth:`QuadraticProgram.objective`.
    """
    z = plain(z)
    pz = np.empty(z.shape[0])
    worst = verified_product(
        *csc_arrays(qp.A), plain(qp.b), *csc_arrays(qp.C),
        plain(qp.c_lower), plain(qp.c_upper), plain(qp.lb), plain(qp.ub),
        *csc_arrays(qp.P), z, pz,
    )  # fmt: skip
    if worst < 0.0:
        return "a non-finite solution", math.nan
    if not worst <= tolerance:  # some group may fail: test each against its scale
        for name, (r, scale) in group_residuals(qp, z).items():
            if not r <= tolerance * (1.0 + scale):  # also rejects a NaN residual
                return f"{name} residual {r:.3g} > {tolerance:.3g}·(1 + {scale:.3g})", math.nan
    with np.errstate(all="ignore"):
        obj = qp.objective_from_product(z, pz)
    return _objective_check(obj)
