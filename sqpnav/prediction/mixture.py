"""Gaussian-mixture predictions and the three ways to constrain them (docs/prediction.md).

An obstacle ``j`` whose future position is a mixture
``o ~ Σ_m π_jm N(μ_jm, Σ_jm)`` is turned into ordinary Gaussian chance
constraints by :meth:`MixturePrediction.as_constraints`, one of

``"envelope"``
    one Gaussian per obstacle whose δ'-half-space lies inside every mode's
    δ'-half-space, in every direction and for every ``δ' ≤ δ_max``
    (:func:`envelope_gaussian`), so ``Pr_mix(collision) ≤ δ'``;
``"modes"``
    every mode with ``π_m > 0`` is its own constrained obstacle with risk
    ``δ``: ``Pr_mix = Σ_m π_m Pr_m ≤ Σ_m π_m δ = δ``;
``"budget"``
    per-mode risks ``δ_m`` with ``Σ_m π_m δ_m ≤ δ``: the lightest modes whose
    total weight fits in a share of the budget are left unconstrained
    (``δ_m = 1``), the others share the rest equally (:func:`budget_deltas`).

The derivations are in ``docs/prediction.md``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav._validation import (
    FloatArray,
    as_array,
    check_psd_2x2,
    in_range,
    radii_array,
    set_frozen_arrays,
)
from sqpnav.errors import ConfigError, InputError
from sqpnav.prediction.gaussian import (
    GaussianPrediction,
    _psd_sqrt,
    check_sample_args,
    check_truncation,
    restore_frozen,
)
from sqpnav.prediction.source import ConstraintRows
from sqpnav.risk.allocation import allocate_risk
from sqpnav.risk.chance import z_value

if TYPE_CHECKING:
    from sqpnav.config import PlannerConfig

__all__ = [
    "DEFAULT_DROP_FRACTION",
    "BudgetStrategy",
    "EnvelopeStrategy",
    "MixtureConstraints",
    "MixturePrediction",
    "MixtureStrategy",
    "ModesStrategy",
    "budget_deltas",
    "envelope_gaussian",
    "mixture_strategy",
    "register_strategy",
]

IntArray = NDArray[np.int64]

#: share ``η`` of each obstacle's budget that the ``"budget"`` strategy may spend
#: on leaving light modes unconstrained
DEFAULT_DROP_FRACTION = 0.5
#: tolerance on ``Σ_m π_m = 1``
WEIGHT_SUM_TOLERANCE = 1e-6
_PSD_TOL = 1e-9
#: relative inflation of the envelope's scale factors, absorbing floating-point rounding
_ROUNDING_GUARD = 1.0 + 1e-9


# --------------------------------------------------------------------------- envelope
def _regularize(mats: FloatArray) -> FloatArray:
    """``A + εI`` (..., 2, 2) with ``ε = 1e-12·(tr A) + 1e-18``: positive definite, ``⪰ A``."""
    eps = 1e-12 * np.trace(mats, axis1=-2, axis2=-1) + 1e-18
    return mats + eps[..., None, None] * np.eye(2)


def _max_quadratic_ratio(d: FloatArray, T: FloatArray) -> FloatArray:
    """``max_m d_mᵀ T⁻¹ d_m`` (...) for vectors d (..., K, 2) and PD matrices T (..., 2, 2)."""
    lam, vec = np.linalg.eigh(T)
    y = np.einsum("...ba,...kb->...ka", vec, d)  # coordinates in the eigenbasis
    return (np.sum(y**2 / lam[..., None, :], axis=-1).max(axis=-1)) * _ROUNDING_GUARD


def envelope_gaussian(
    weights: ArrayLike,
    means: ArrayLike,
    covariances: ArrayLike,
    delta_max: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """A conservative Gaussian envelope ``N(μ_e, Σ_e)`` of 2-D mixtures, vectorized.

    Guarantee: for every unit ``n``, every risk ``δ' ≤ δ_max`` (``z' = Φ⁻¹(1 − δ')``)
    and every mode ``m`` with ``π_m > 0``,

        nᵀμ_e + z'·sqrt(nᵀΣ_e n) ≥ nᵀμ_m + z'·sqrt(nᵀΣ_m n),

    i.e. the envelope's δ'-half-space ``{p: nᵀ(p − μ_e) ≥ R + z' s_e}`` lies inside
    every mode's δ'-half-space, so a robot position there has
    ``Pr_mix(nᵀ(p − o) ≤ R) = Σ_m π_m Pr_m(·) ≤ δ'`` and hence
    ``Pr_mix(‖p − o‖ ≤ R) ≤ δ'``.

    Construction (``z₀ = Φ⁻¹(1 − δ_max)``, sums over the modes with ``π_m > 0``):
    ``μ_e`` is the unweighted mean of the mode means, ``d_m = μ_m − μ_e``;
    ``S = c_S·T`` with ``T = mean_m d_m d_mᵀ`` and ``c_S = max_m d_mᵀT⁻¹d_m`` so
    ``S ⪰ d_m d_mᵀ``; ``C = c_C·Σ̄`` with ``Σ̄ = mean_m Σ_m`` and
    ``c_C = max_m λ_max(Σ̄⁻¹Σ_m)`` so ``C ⪰ Σ_m``; then

        Σ_e = (1 + ε)·C + (1 + 1/ε)·S / z₀²,   ε = sqrt(tr S / (z₀² tr C)),

    which gives ``z₀ s_e ≥ z₀ sqrt(nᵀCn) + sqrt(nᵀSn) ≥ z₀ s_m + nᵀ(μ_m − μ_e)``
    (``(√a + √b)² ≤ (1+ε)a + (1+1/ε)b``) and ``s_e ≥ s_m``, hence the inequality
    for every ``z' ≥ z₀``. (``T`` and ``Σ̄`` are regularized by ``≈1e-12·tr``
    so that they are invertible, and ``c_S, c_C`` inflated by ``1e-9`` against
    rounding; both only enlarge the envelope.)

    Parameters
    ----------
    weights : (..., K)
        Mode weights ``π`` ≥ 0, at least one positive per mixture (only their
        positivity matters here).
    means : (..., K, 2)
        Mode means [m].
    covariances : (..., K, 2, 2)
        Mode covariances [m²] (symmetric PSD).
    delta_max : (...) or scalar
        Largest risk in (0, 0.5) the envelope must be valid for (broadcast
        against the leading shape ``...``).

    Returns
    -------
    mean : (..., 2)
        Envelope mean [m].
    covariance : (..., 2, 2)
        Envelope covariance [m²].

    Raises :class:`~sqpnav.errors.InputError` for malformed arrays and
    :class:`~sqpnav.errors.ConfigError` for ``delta_max`` outside (0, 0.5).
    """
    w = as_array("weights", weights)
    if w.ndim < 1 or w.shape[-1] < 1:
        raise InputError(f"weights must have shape (..., K) with K >= 1, got {w.shape}")
    mu = as_array("means", means)
    if mu.shape != (*w.shape, 2):
        raise InputError(f"means must have shape {(*w.shape, 2)} to match weights, got {mu.shape}")
    cov = as_array("covariances", covariances)
    if cov.shape != (*w.shape, 2, 2):
        raise InputError(
            f"covariances must have shape {(*w.shape, 2, 2)} to match weights, got {cov.shape}"
        )
    check_psd_2x2("covariances", cov)
    if np.any(w < 0):
        idx = [int(i) for i in np.argwhere(w < 0)[0]]
        raise InputError(f"weights{idx} must be >= 0, got {w[tuple(idx)]}")
    none = ~np.any(w > 0, axis=-1)
    if np.any(none):
        where = f"{[int(i) for i in np.argwhere(none)[0]]}" if none.ndim else ""
        raise InputError(f"weights{where} must have at least one positive mode weight")
    dmax = as_array("delta_max", delta_max)
    try:
        fits = np.broadcast_shapes(dmax.shape, w.shape[:-1]) == w.shape[:-1]
    except ValueError:
        fits = False
    if not fits:
        raise InputError(f"delta_max must broadcast to {w.shape[:-1]}, got shape {dmax.shape}")
    _check_delta_max(dmax)
    return _envelope(w, mu, cov, dmax)


def _check_delta_max(dmax: FloatArray) -> None:
    bad = ~((dmax > 0.0) & (dmax < 0.5))
    if np.any(bad):
        raise ConfigError(f"envelope delta_max must be in (0, 0.5), got {dmax[bad].flat[0]}")


def _envelope(
    w: FloatArray, mu: FloatArray, cov: FloatArray, dmax: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The kernel of :func:`envelope_gaussian` (inputs already validated)."""
    if np.any(dmax >= 0.5):
        raise ConfigError(f"envelope delta_max must be < 0.5, got {float(dmax.max())}")
    z0 = np.broadcast_to(z_value(dmax), w.shape[:-1])
    active = (w > 0).astype(np.float64)  # (..., K)
    count = active.sum(axis=-1)  # (...)
    center = np.einsum("...k,...ka->...a", active, mu) / count[..., None]
    d = (mu - center[..., None, :]) * active[..., None]  # (..., K, 2)
    # S = c_S·T ⪰ d_m d_mᵀ  ⇔  c_S ≥ d_mᵀ T⁻¹ d_m, evaluated in T's eigenbasis (accurate
    # even when T is nearly singular, e.g. two modes: all d_m on one line)
    T = _regularize(np.einsum("...ka,...kb->...ab", d, d) / count[..., None, None])
    c_s = _max_quadratic_ratio(d, T)
    S = c_s[..., None, None] * T  # 0 when all modes share the mean
    # C = c_C·Σ̄ ⪰ Σ_m  ⇔  c_C ≥ λ_max(Σ̄^{-1/2} Σ_m Σ̄^{-1/2})
    cov_bar = _regularize(np.einsum("...k,...kab->...ab", active, cov) / count[..., None, None])
    w_bar, v_bar = np.linalg.eigh(cov_bar)
    white = v_bar / np.sqrt(w_bar)[..., None, :]  # columns v_i / sqrt(λ_i)
    whitened = np.einsum("...ba,...kbc,...cd->...kad", white, cov, white)
    lam = np.linalg.eigvalsh(whitened)[..., -1] * active  # (..., K)
    C = (lam.max(axis=-1) * _ROUNDING_GUARD)[..., None, None] * cov_bar
    tr_s = np.trace(S, axis1=-2, axis2=-1) / z0**2
    tr_c = np.trace(C, axis1=-2, axis2=-1)
    # the trace-optimal ε-split, with its limits S = 0 (Σ_e = C) and C = 0 (Σ_e = S/z₀²)
    both = (tr_s > 0) & (tr_c > 0)
    eps = np.sqrt(np.where(both, tr_s, 1.0) / np.where(both, tr_c, 1.0))
    a = np.where(tr_s > 0, 1.0 + eps, 1.0)
    b = np.where(tr_c > 0, 1.0 + 1.0 / eps, 1.0)
    sigma = a[..., None, None] * C + (b / z0**2)[..., None, None] * S
    sigma = 0.5 * (sigma + np.swapaxes(sigma, -1, -2))
    return center, sigma


# ----------------------------------------------------------------------------- budget
def budget_deltas(
    weights: ArrayLike, delta: ArrayLike, drop_fraction: float = DEFAULT_DROP_FRACTION
) -> tuple[FloatArray, FloatArray]:
    """Per-mode risks of the ``"budget"`` strategy for one obstacle.

    Rule: sort the modes with ``π_m > 0`` by weight, lightest first, and leave
    unconstrained (``δ_m = 1``) the longest prefix whose total weight
    ``D ≤ η·min_k δ_k`` (``η = drop_fraction``). Every other mode gets
    ``δ_km = (δ_k − D)/(1 − D)``, so that for every stage

        Σ_m π_m δ_km = D·1 + (1 − D)·(δ_k − D)/(1 − D) = δ_k,

    and ``0 < δ_km ≤ δ_k ≤ 0.5``. Zero-weight modes are unconstrained and cost
    nothing. ``η = 0`` keeps every mode (the ``"modes"`` strategy, up to zero
    weights).

    Parameters
    ----------
    weights : (K,)
        Mode weights ``π`` (≥ 0, summing to 1).
    delta : (N,)
        The obstacle's risk per stage, in (0, 0.5].
    drop_fraction : float
        ``η`` in [0, 1).

    Returns
    -------
    deltas : (N, K)
        ``δ_km``; ``1.0`` marks an unconstrained mode.
    dropped_weight : float array, shape ()
        ``D``, the weight left unconstrained.
    """
    eta = _drop_fraction(drop_fraction)
    w = as_array("weights", weights, (None,))
    if w.size < 1 or np.any(w < 0) or abs(float(w.sum()) - 1.0) > WEIGHT_SUM_TOLERANCE:
        raise InputError(f"weights must be K >= 1 values >= 0 summing to 1, got {w.tolist()}")
    dk = np.atleast_1d(as_array("delta", delta))
    if dk.ndim != 1 or dk.size < 1:
        raise InputError(f"delta must have shape (N,) with N >= 1, got {dk.shape}")
    return _budget_deltas(w, dk, eta)


def _drop_fraction(value: float) -> float:
    return in_range("drop_fraction", value, 0.0, 1.0, low_open=False, high_open=True)


def _budget_deltas(
    w: FloatArray, dk: FloatArray, drop_fraction: float
) -> tuple[FloatArray, FloatArray]:
    """The kernel of :func:`budget_deltas` (``w`` (K,), ``dk`` (N,) float arrays)."""
    z_value(dk)  # validates (0, 0.5]
    order = np.argsort(w, kind="stable")
    positive = w[order] > 0
    cum = np.cumsum(np.where(positive, w[order], 0.0))
    drop_sorted = (~positive) | (cum <= drop_fraction * float(dk.min()))
    # a prefix: once a mode is kept, all heavier ones are kept
    drop_sorted = np.logical_and.accumulate(drop_sorted)
    drop = np.zeros(w.shape, dtype=bool)
    drop[order] = drop_sorted
    D = float(np.sum(w[drop]))
    kept = (dk - D) / (1.0 - D)  # (N,)
    out = np.where(drop[None, :], 1.0, kept[:, None])
    return out, np.asarray(D)


# ------------------------------------------------------------------------ constraints
@dataclass(frozen=True, eq=False)
class MixtureConstraints:
    """The Gaussian obstacles a mixture is constrained by, with their risk levels.

    ``M'`` constrained Gaussian rows (:attr:`gaussians`), each a mode or an
    envelope of one source obstacle, plus what the planner needs to use and
    report them. A :class:`~sqpnav.prediction.ConstraintSource`: the planner
    takes it as is (its rows, with these ``deltas`` and :meth:`mixture_report`).

    Attributes
    ----------
    gaussians : GaussianPrediction
        The ``M'`` rows; ``means``, ``covariances``, ``radii``, ``num_obstacles``
        and ``horizon`` are its.
    deltas : (N, M')
        Risk level of every row at stages ``1..N`` (the planner's horizon); the
        planner uses these unless :meth:`Planner.plan` gets ``deltas=``.
    delta_upper : (N, M')
        Largest risk the row's guarantee holds for (``0.5`` for modes; the
        envelope's ``δ_max``); iterative risk allocation stays below it.
    risk_weights : (M',)
        Weight of the row in the collision bound: ``π_m`` for a mode, 1 for an
        envelope. ``Pr(collision with source j at stage k) ≤ Σ_rows w·δ + D_j``.
    source_obstacle : (M',) int
        The mixture obstacle ``j`` of every row.
    source_mode : (M',) int
        The mode ``m`` of every row (``-1`` for an envelope over all modes).
    dropped_risk : (M,)
        ``D_j``, the weight of obstacle ``j``'s unconstrained modes (risk 1 each).
    dropped : tuple of (int, int)
        The unconstrained ``(obstacle, mode)`` pairs with positive weight.
    mode_weights : (M, K)
        The mixture weights.
    strategy : str
        ``"envelope"``, ``"modes"`` or ``"budget"``.
    """

    gaussians: GaussianPrediction
    deltas: FloatArray
    delta_upper: FloatArray
    risk_weights: FloatArray
    source_obstacle: IntArray
    source_mode: IntArray
    dropped_risk: FloatArray
    dropped: tuple[tuple[int, int], ...]
    mode_weights: FloatArray
    strategy: str

    def __init__(
        self,
        means: ArrayLike,
        covariances: ArrayLike,
        radii: ArrayLike,
        *,
        deltas: ArrayLike,
        delta_upper: ArrayLike,
        risk_weights: ArrayLike,
        source_obstacle: ArrayLike,
        source_mode: ArrayLike,
        dropped_risk: ArrayLike,
        dropped: Sequence[tuple[int, int]],
        mode_weights: ArrayLike,
        strategy: str,
    ) -> None:
        object.__setattr__(self, "gaussians", GaussianPrediction(means, covariances, radii))
        m = self.num_obstacles
        dl = as_array("deltas", deltas, (None, m))
        up = as_array("delta_upper", delta_upper, dl.shape)
        fields: dict[str, Any] = {
            "deltas": dl,
            "delta_upper": up,
            "risk_weights": as_array("risk_weights", risk_weights, (m,)),
            "source_obstacle": np.array(source_obstacle, dtype=np.int64).reshape(m),
            "source_mode": np.array(source_mode, dtype=np.int64).reshape(m),
            "dropped_risk": as_array("dropped_risk", dropped_risk, (None,)),
            "mode_weights": as_array("mode_weights", mode_weights, (None, None)),
        }
        set_frozen_arrays(self, **fields)
        object.__setattr__(self, "dropped", tuple((int(a), int(b)) for a, b in dropped))
        object.__setattr__(self, "strategy", str(strategy))

    @property
    def means(self) -> FloatArray:
        """Row means (M', S, 2) [m] (:attr:`gaussians`)."""
        return self.gaussians.means

    @property
    def covariances(self) -> FloatArray:
        """Row covariances (M', S, 2, 2) [m²]."""
        return self.gaussians.covariances

    @property
    def radii(self) -> FloatArray:
        """Row radii (M',) [m]."""
        return self.gaussians.radii

    @property
    def num_obstacles(self) -> int:
        """Number of rows ``M'``."""
        return self.gaussians.num_obstacles

    @property
    def horizon(self) -> int:
        """Predicted steps ``N`` of the rows."""
        return self.gaussians.horizon

    def __setstate__(self, state: dict) -> None:
        """Unpickling and :func:`copy.deepcopy` keep the arrays read-only."""
        restore_frozen(self, state)

    def constraint_rows(self, config: PlannerConfig) -> ConstraintRows:
        """The rows with their ``deltas`` and :meth:`mixture_report` (see ConstraintSource)."""
        return ConstraintRows(self.gaussians, self.deltas, self.mixture_report)

    @property
    def num_sources(self) -> int:
        """Number of mixture obstacles ``M`` the rows come from."""
        return int(self.mode_weights.shape[0])

    def fixed_risk(self) -> float:
        """Total risk of the unconstrained modes over the ``N`` stages, ``N·Σ_j D_j``."""
        return float(self.deltas.shape[0] * self.dropped_risk.sum())

    def collision_bounds(self, deltas: ArrayLike | None = None) -> FloatArray:
        """Guaranteed ``Pr(‖p_k − o_j‖ ≤ R_j)`` bound (N, M) per stage and source obstacle.

        Valid where every row of obstacle ``j`` at stage ``k`` has margin ≥ 0.
        ``Σ_rows w·δ + D_j``, clipped to 1; ``nan`` where an envelope row is used
        above its ``delta_upper`` (no guarantee).

        Parameters
        ----------
        deltas : (N, M'), optional
            The risks actually used (default: :attr:`deltas`).
        """
        dl = self.deltas if deltas is None else np.asarray(deltas, dtype=np.float64)
        n = dl.shape[0]
        out = np.repeat(self.dropped_risk[:, None], n, axis=1)  # (M, N), a writable copy
        np.add.at(out, self.source_obstacle, (dl * self.risk_weights[None, :]).T)
        over = dl > self.delta_upper[:n] * (1.0 + 1e-9)
        if np.any(over):
            bad = np.zeros(out.shape, dtype=bool)
            np.logical_or.at(bad, self.source_obstacle, over.T)
            out = np.where(bad, np.nan, out)
        out = out.T
        return np.minimum(out, 1.0)

    def mixture_report(self, deltas: ArrayLike | None = None) -> dict[str, Any]:
        """What was constrained with which risk, for ``PlanResult.extras["mixture"]``.

        Returns
        -------
        dict
            ``strategy``; ``obstacle``, ``mode``, ``weight`` (M',) per row;
            ``deltas`` (N, M') used; ``bound`` (N, M) per source obstacle (see
            :meth:`collision_bounds`); ``dropped`` (list of ``(obstacle, mode)``
            left unconstrained, i.e. ``δ = 1``); ``modes``: one entry per
            ``(obstacle, mode)`` with its weight and ``delta`` — an (N,) array,
            ``1.0`` when dropped, or ``None`` for the modes an envelope covers.
        """
        dl = np.array(self.deltas if deltas is None else deltas, dtype=np.float64)
        modes: list[dict[str, Any]] = []
        M, K = self.mode_weights.shape
        for j in range(M):
            for m in range(K):
                rows = np.flatnonzero((self.source_obstacle == j) & (self.source_mode == m))
                if rows.size:
                    delta: Any = dl[:, rows[0]].copy()
                elif self.strategy == "envelope":
                    delta = None
                else:
                    delta = np.ones(dl.shape[0])
                modes.append(
                    {
                        "obstacle": j,
                        "mode": m,
                        "weight": float(self.mode_weights[j, m]),
                        "delta": delta,
                    }
                )
        return {
            "strategy": self.strategy,
            "obstacle": self.source_obstacle.copy(),
            "mode": self.source_mode.copy(),
            "weight": self.risk_weights.copy(),
            "deltas": dl,
            "bound": self.collision_bounds(dl),
            "dropped": list(self.dropped),
            "modes": modes,
        }


# ---------------------------------------------------------------------------- mixture
@dataclass(frozen=True, eq=False)
class MixturePrediction:
    """Per-obstacle Gaussian-mixture predictions over the horizon.

    Obstacle ``j`` at stage ``k`` is at ``o ~ Σ_m π_jm N(μ_jmk, Σ_jmk)``: the
    mode (the obstacle's intention) is drawn once per obstacle, the stage
    marginals are Gaussian per mode.

    Attributes
    ----------
    weights : ndarray, shape (M, K)
        Mode probabilities ``π_jm`` (≥ 0, summing to 1 per obstacle).
    means : ndarray, shape (M, K, N+1, 2)
        Mode mean positions [m]; stage 0 is the current time.
    covariances : ndarray, shape (M, K, N+1, 2, 2)
        Mode position covariances [m²], symmetric PSD.
    radii : ndarray, shape (M,)
        Obstacle radii [m].

    The constructor copies and validates its inputs (finite, shapes, weights,
    PSD); an :class:`~sqpnav.errors.InputError` names the field, obstacle,
    mode and stage. Weights are renormalized to sum exactly to 1.
    """

    weights: FloatArray
    means: FloatArray
    covariances: FloatArray
    radii: FloatArray

    def __init__(
        self, weights: ArrayLike, means: ArrayLike, covariances: ArrayLike, radii: ArrayLike
    ) -> None:
        mu = as_array("means", means)
        if mu.ndim != 4 or mu.shape[3] != 2 or mu.shape[1] < 1 or mu.shape[2] < 1:
            raise InputError(f"means must have shape (M, K, N+1, 2), got {mu.shape}")
        M, K, S = mu.shape[:3]
        w = as_array("weights", weights)
        if w.shape != (M, K):
            raise InputError(f"weights must have shape (M, K) = ({M}, {K}), got {w.shape}")
        if np.any(w < 0):
            j, m = (int(i) for i in np.argwhere(w < 0)[0])
            raise InputError(
                f"weights[{j}, {m}] (obstacle {j}, mode {m}) must be >= 0, got {w[j, m]}"
            )
        sums = w.sum(axis=1)
        bad = np.abs(sums - 1.0) > WEIGHT_SUM_TOLERANCE
        if np.any(bad):
            j = int(np.argmax(bad))
            raise InputError(f"weights of obstacle {j} must sum to 1, got {sums[j]}")
        w = w / sums[:, None]
        cov = as_array("covariances", covariances)
        if cov.shape != (M, K, S, 2, 2):
            raise InputError(
                f"covariances must have shape (M, K, N+1, 2, 2) = ({M}, {K}, {S}, 2, 2), "
                f"got {cov.shape}"
            )
        _check_mode_psd(cov)
        cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
        r = radii_array("radii", radii, M)
        set_frozen_arrays(self, weights=w, means=mu, covariances=cov, radii=r)

    # ------------------------------------------------------------------ shape
    @property
    def num_obstacles(self) -> int:
        """Number of obstacles ``M``."""
        return int(self.means.shape[0])

    def __setstate__(self, state: dict) -> None:
        """Unpickling and :func:`copy.deepcopy` keep the arrays read-only."""
        restore_frozen(self, state)

    @property
    def num_modes(self) -> int:
        """Number of modes ``K`` per obstacle."""
        return int(self.means.shape[1])

    @property
    def horizon(self) -> int:
        """Number of predicted steps ``N`` (the arrays hold ``N + 1`` stages)."""
        return int(self.means.shape[2]) - 1

    # --------------------------------------------------------- constructors
    @classmethod
    def from_components(
        cls, components: Sequence[GaussianPrediction], weights: ArrayLike
    ) -> MixturePrediction:
        """Stack ``K`` Gaussian predictions of the same ``M`` obstacles as modes.

        Parameters
        ----------
        components : sequence of K GaussianPrediction
            Mode ``m`` of every obstacle; same shapes and radii.
        weights : (K,) or (M, K)
            Mode weights (shared by all obstacles when 1-D).
        """
        if isinstance(components, GaussianPrediction) or not components:
            raise InputError("components must be a non-empty sequence of GaussianPrediction")
        first = components[0]
        for m, c in enumerate(components):
            if not isinstance(c, GaussianPrediction):
                raise InputError(
                    f"components[{m}] must be a GaussianPrediction, got {type(c).__name__}"
                )
            if c.means.shape != first.means.shape:
                raise InputError(
                    f"components[{m}] has means of shape {c.means.shape}, "
                    f"expected {first.means.shape}"
                )
            if not np.array_equal(c.radii, first.radii):
                raise InputError(f"components[{m}] has different radii than components[0]")
        w = as_array("weights", weights)
        if w.ndim == 1:
            w = np.broadcast_to(w, (first.num_obstacles, w.shape[0]))
        return cls(
            w,
            np.stack([c.means for c in components], axis=1),
            np.stack([c.covariances for c in components], axis=1),
            first.radii,
        )

    @classmethod
    def from_gaussian(cls, prediction: GaussianPrediction) -> MixturePrediction:
        """The one-mode mixture of a Gaussian prediction."""
        return cls.from_components([prediction], [1.0])

    # -------------------------------------------------------------- queries
    def component(self, mode: int) -> GaussianPrediction:
        """Mode ``mode`` (an integer in ``[0, K)``) of every obstacle, as a Gaussian prediction."""
        K = self.num_modes
        if isinstance(mode, bool) or not isinstance(mode, int | np.integer) or not 0 <= mode < K:
            raise InputError(f"mode must be an integer in [0, {K}), got {mode!r}")
        return GaussianPrediction(self.means[:, mode], self.covariances[:, mode], self.radii)

    def moment_matched(self) -> GaussianPrediction:
        """The Gaussian with the mixture's mean and covariance (per obstacle and stage).

        ``μ̄ = Σ π_m μ_m``, ``Σ̄ = Σ π_m (Σ_m + (μ_m − μ̄)(μ_m − μ̄)ᵀ)``. Not
        conservative: a light, distant mode barely moves ``μ̄, Σ̄``, so a chance
        constraint on it can hold with ``Pr_mix(collision) ≈ π_m > δ``.
        Provided for comparison; the planner's ``"envelope"`` uses
        :meth:`envelope`.
        """
        w = self.weights[:, :, None]
        mean = np.einsum("jmk,jmka->jka", w, self.means)
        d = self.means - mean[:, None]
        cov = np.einsum("jmk,jmkab->jkab", w, self.covariances + d[..., :, None] * d[..., None, :])
        return GaussianPrediction(mean, cov, self.radii)

    def envelope(self, delta_max: ArrayLike) -> GaussianPrediction:
        """The conservative envelope of :func:`envelope_gaussian` per obstacle and stage.

        Parameters
        ----------
        delta_max : scalar, (M,) or (M, N+1)
            The envelope is valid for every risk ``δ' ≤ delta_max``, in (0, 0.5).

        Returns
        -------
        GaussianPrediction
            Means (M, N+1, 2) [m], covariances (M, N+1, 2, 2) [m²], the radii.
        """
        M, S = self.num_obstacles, self.horizon + 1
        d = as_array("delta_max", delta_max)
        if d.shape not in ((), (M,), (M, S)):
            raise InputError(f"delta_max must be a scalar, ({M},) or ({M}, {S}), got {d.shape}")
        _check_delta_max(d)
        dmax = np.broadcast_to(d.reshape(d.shape + (1,) * (2 - d.ndim)), (M, S))
        w = np.broadcast_to(self.weights[:, None, :], (*dmax.shape, self.num_modes))
        mu, cov = _envelope(
            w,
            np.swapaxes(self.means, 1, 2),
            np.swapaxes(self.covariances, 1, 2),
            dmax,
        )
        return GaussianPrediction(mu, cov, self.radii)

    def with_robot_uncertainty(self, robot_covariance: ArrayLike) -> MixturePrediction:
        """Add the robot's position covariance (2, 2) or (N+1, 2, 2) to every mode.

        Use this rather than ``Planner.plan(robot_covariance=...)`` with the
        ``"envelope"`` strategy: the envelope covers the modes' relative-position
        covariances only if the robot's is inside them when it is built.
        """
        rc = as_array("robot_covariance", robot_covariance)
        if rc.shape == (2, 2):
            rc = np.broadcast_to(rc, (self.horizon + 1, 2, 2))
        elif rc.shape != (self.horizon + 1, 2, 2):
            raise InputError(
                f"robot_covariance must have shape (2, 2) or ({self.horizon + 1}, 2, 2), "
                f"got {rc.shape}"
            )
        check_psd_2x2("robot_covariance", rc)
        return MixturePrediction(
            self.weights, self.means, self.covariances + rc[None, None], self.radii
        )

    def truncated(self, horizon: int) -> MixturePrediction:
        """The first ``horizon + 1`` stages (an integer ``0 <= horizon <= self.horizon``)."""
        horizon = check_truncation(horizon, self.horizon)
        return MixturePrediction(
            self.weights,
            self.means[:, :, : horizon + 1],
            self.covariances[:, :, : horizon + 1],
            self.radii,
        )

    @overload
    def sample(
        self, rng: np.random.Generator, n: int, return_modes: Literal[False] = False
    ) -> FloatArray: ...

    @overload
    def sample(
        self, rng: np.random.Generator, n: int, return_modes: Literal[True]
    ) -> tuple[FloatArray, IntArray]: ...

    def sample(
        self, rng: np.random.Generator, n: int, return_modes: bool = False
    ) -> FloatArray | tuple[FloatArray, IntArray]:
        """Draw ``n`` samples of every obstacle's positions from the mixture.

        The mode is drawn once per sample and obstacle (with probabilities
        ``π_j``); the stages are then drawn independently from that mode's
        marginals (per-stage chance constraints only speak about marginals).

        Returns
        -------
        positions : (n, M, N+1, 2)
            Sampled positions [m].
        modes : (n, M) int
            The drawn modes (only with ``return_modes=True``).

        ``rng`` is a :class:`numpy.random.Generator`, ``n >= 0`` an integer.
        """
        n = check_sample_args(rng, n)
        M, K, S = self.means.shape[:3]
        cum = np.cumsum(self.weights, axis=1)
        u = rng.random((n, M))
        modes = np.minimum((u[:, :, None] >= cum[None, :, :]).sum(axis=2), K - 1)
        chol = _psd_sqrt(self.covariances)  # (M, K, S, 2, 2)
        out = np.empty((n, M, S, 2))
        for j in range(M):
            for m in range(K):
                sel = np.flatnonzero(modes[:, j] == m)
                if sel.size == 0:
                    continue
                z = rng.standard_normal((sel.size, S, 2))
                out[sel, j] = self.means[j, m][None] + np.einsum("kab,ckb->cka", chol[j, m], z)
        if return_modes:
            return out, modes.astype(np.int64)
        return out

    # ---------------------------------------------------------- constraints
    def constraint_rows(self, config: PlannerConfig) -> ConstraintRows:
        """:meth:`as_constraints` with the configured strategy, as rows (ConstraintSource)."""
        return self.as_constraints(config).constraint_rows(config)

    def as_constraints(
        self,
        config: PlannerConfig,
        *,
        strategy: str | None = None,
        drop_fraction: float = DEFAULT_DROP_FRACTION,
        envelope_delta_max: float | None = None,
    ) -> MixtureConstraints:
        """The Gaussian obstacles and risk levels the planner constrains.

        The per-obstacle risk ``δ_kj`` (N, M) comes from the configured
        allocation (``allocate_risk(config.risk, N, M)`` over the ``M`` mixture
        obstacles) and is spread over the modes by ``strategy``
        (default ``config.mixture_strategy``):

        ``"envelope"``: one row per obstacle, :meth:`envelope` with
        ``δ_max = δ_kj`` (or ``envelope_delta_max`` when given, which lets
        iterative risk allocation raise ``δ`` up to it), risk ``δ_kj``.
        ``"modes"``: one row per mode with ``π > 0``, risk ``δ_kj`` each.
        ``"budget"``: :func:`budget_deltas` with ``η = drop_fraction``.

        In all three, ``Pr_mix(‖p_k − o_j‖ ≤ R_j) ≤ δ_kj`` whenever the rows of
        obstacle ``j`` at stage ``k`` have non-negative margins.

        Parameters
        ----------
        config : PlannerConfig
        strategy : {"envelope", "modes", "budget"}, optional
        drop_fraction : float
            ``η`` in [0, 1) of the ``"budget"`` strategy.
        envelope_delta_max : float, optional
            Validity limit (< 0.5) of the envelope, ≥ every ``δ_kj``.
        """
        from sqpnav.config import PlannerConfig  # here: sqpnav.config imports this package

        if not isinstance(config, PlannerConfig):
            raise ConfigError(f"config must be a PlannerConfig, got {type(config).__name__}")
        strategy = config.mixture_strategy if strategy is None else strategy
        N, M = config.horizon, self.num_obstacles
        if self.horizon < N:
            raise InputError(f"prediction covers {self.horizon} steps but the horizon is {N}")
        base = allocate_risk(config.risk, N, M)  # (N, M) for stages 1..N
        S = self.horizon + 1
        chosen = mixture_strategy(strategy)
        return chosen.rows(
            self,
            base,
            S,
            drop_fraction=drop_fraction,
            envelope_delta_max=envelope_delta_max,
        )


# --------------------------------------------------------------------------- strategies
class MixtureStrategy(ABC):
    """How the modes of a mixture become Gaussian rows with risk levels (a registered class).

    Subclass, set :attr:`name` and :func:`register_strategy` an instance; then
    ``MixturePrediction.as_constraints(config, strategy=name)`` uses it. Every
    strategy must guarantee ``Pr_mix(‖p_k − o_j‖ ≤ R_j) ≤ δ_kj`` whenever the
    rows of obstacle ``j`` at stage ``k`` have non-negative margins.
    """

    name: str = ""

    @abstractmethod
    def rows(
        self,
        mixture: MixturePrediction,
        base: FloatArray,
        stages: int,
        *,
        drop_fraction: float,
        envelope_delta_max: float | None,
    ) -> MixtureConstraints:
        """The rows of ``mixture`` for per-obstacle risks ``base`` (N, M) at stages ``1..N``.

        ``stages`` is the number of predicted stages ``S = N_pred + 1``; the other
        keywords are the options of :meth:`MixturePrediction.as_constraints`.
        """


_STRATEGIES: dict[str, MixtureStrategy] = {}


def register_strategy(strategy: MixtureStrategy) -> MixtureStrategy:
    """Register ``strategy`` under ``strategy.name`` (replacing one of that name)."""
    if not isinstance(strategy, MixtureStrategy) or not strategy.name:
        raise ConfigError(f"strategy must be a named MixtureStrategy, got {strategy!r}")
    _STRATEGIES[strategy.name] = strategy
    return strategy


def mixture_strategy(name: str) -> MixtureStrategy:
    """The registered strategy ``name`` (:class:`ConfigError` naming the known ones)."""
    try:
        return _STRATEGIES[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"mixture_strategy must be one of {tuple(_STRATEGIES)}, got {name!r}"
        ) from None


class EnvelopeStrategy(MixtureStrategy):
    """One Gaussian per obstacle whose half-spaces lie inside every mode's (``"envelope"``)."""

    name = "envelope"

    def rows(
        self,
        mixture: MixturePrediction,
        base: FloatArray,
        stages: int,
        *,
        drop_fraction: float,
        envelope_delta_max: float | None,
    ) -> MixtureConstraints:
        """One row per obstacle with risk ``δ_kj``, valid up to ``δ_max``."""
        N, M = base.shape
        S = stages
        dmax = base.T.copy()  # (M, N)
        if envelope_delta_max is not None:
            try:
                envelope_delta_max = in_range(
                    "envelope_delta_max",
                    envelope_delta_max,
                    0,
                    0.5,
                    low_open=True,
                    high_open=True,
                )
            except ConfigError:
                envelope_delta_max = float("nan")
            if not 0.0 < envelope_delta_max < 0.5 or np.any(base > envelope_delta_max):
                raise ConfigError(
                    "envelope_delta_max must be in (0, 0.5) and >= every allocated "
                    f"delta ({float(base.max()) if base.size else 0.0}), "
                    f"got {envelope_delta_max!r}"
                )
            dmax[:] = envelope_delta_max
        if np.any(dmax >= 0.5):
            raise ConfigError(
                "the 'envelope' mixture strategy needs delta < 0.5 "
                "(at delta = 0.5 the modes' half-spaces have no common Gaussian envelope)"
            )
        # stage 0 and stages beyond N reuse the nearest constrained stage's δ_max
        full = np.concatenate(
            [dmax[:, :1], dmax, np.repeat(dmax[:, -1:], S - N - 1, axis=1)], axis=1
        )
        env = mixture.envelope(full)
        return MixtureConstraints(
            env.means,
            env.covariances,
            mixture.radii,
            deltas=base,
            delta_upper=full[:, 1 : N + 1].T,
            risk_weights=np.ones(M),
            source_obstacle=np.arange(M),
            source_mode=np.full(M, -1),
            dropped_risk=np.zeros(M),
            dropped=[],
            mode_weights=mixture.weights,
            strategy="envelope",
        )


class _ModeRows(MixtureStrategy):
    """One row per mode, with the per-mode risks of :func:`budget_deltas` at ``η``."""

    def fraction(self, drop_fraction: float) -> float:
        """``η`` of this strategy."""
        return 0.0

    def rows(
        self,
        mixture: MixturePrediction,
        base: FloatArray,
        stages: int,
        *,
        drop_fraction: float,
        envelope_delta_max: float | None,
    ) -> MixtureConstraints:
        """Rows of the kept modes; the dropped modes' weight is fixed risk."""
        eta = self.fraction(drop_fraction)
        strategy = self.name
        N, M = base.shape
        K = mixture.num_modes
        rows_j: list[int] = []
        rows_m: list[int] = []
        cols: list[FloatArray] = []
        dropped: list[tuple[int, int]] = []
        D = np.zeros(M)
        for j in range(M):
            dl, Dj = _budget_deltas(mixture.weights[j], base[:, j], eta)
            D[j] = float(Dj)
            for m in range(K):
                if mixture.weights[j, m] <= 0:
                    continue
                if dl[0, m] >= 1.0:
                    dropped.append((j, m))
                    continue
                rows_j.append(j)
                rows_m.append(m)
                cols.append(dl[:, m])
        jj = np.array(rows_j, dtype=np.int64)
        mm = np.array(rows_m, dtype=np.int64)
        deltas = np.stack(cols, axis=1) if cols else np.zeros((N, 0))
        return MixtureConstraints(
            mixture.means[jj, mm],
            mixture.covariances[jj, mm],
            mixture.radii[jj],
            deltas=deltas,
            delta_upper=np.full(deltas.shape, 0.5),
            risk_weights=mixture.weights[jj, mm],
            source_obstacle=jj,
            source_mode=mm,
            dropped_risk=D,
            dropped=dropped,
            mode_weights=mixture.weights,
            strategy=strategy,
        )


class ModesStrategy(_ModeRows):
    """Every mode with ``π > 0`` is its own row with risk ``δ_kj`` (``"modes"``)."""

    name = "modes"


class BudgetStrategy(_ModeRows):
    """Per-mode risks with ``Σ π_m δ_m ≤ δ``; the lightest modes dropped (``"budget"``)."""

    name = "budget"

    def fraction(self, drop_fraction: float) -> float:
        """``η = drop_fraction`` (validated)."""
        return _drop_fraction(drop_fraction)


for _strategy in (EnvelopeStrategy(), ModesStrategy(), BudgetStrategy()):
    register_strategy(_strategy)


def _check_mode_psd(cov: FloatArray) -> None:
    """Raise :class:`InputError` naming obstacle, mode and stage of a non-PSD block."""
    asym = np.abs(cov[..., 0, 1] - cov[..., 1, 0])
    scale = np.maximum(1.0, np.abs(cov).max(axis=(-1, -2)))
    a, b, d = cov[..., 0, 0], 0.5 * (cov[..., 0, 1] + cov[..., 1, 0]), cov[..., 1, 1]
    det = a * d - b * b
    for bad, what in (
        (asym > _PSD_TOL * scale, "symmetric"),
        (
            (a < -_PSD_TOL * scale) | (d < -_PSD_TOL * scale) | (det < -_PSD_TOL * scale**2),
            "positive semidefinite",
        ),
    ):
        if np.any(bad):
            j, m, k = (int(i) for i in np.argwhere(bad)[0])
            raise InputError(
                f"covariances[{j}, {m}, {k}] (obstacle {j}, mode {m}, stage {k}) must be "
                f"{what}, got {cov[j, m, k].tolist()}"
            )
