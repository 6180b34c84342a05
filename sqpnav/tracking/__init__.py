"""Multi-target tracking of moving obstacles.

- :class:`ConstantVelocityKF` and the vectorized functions :func:`kf_predict`,
  :func:`kf_update` (Joseph form), :func:`innovation`, :func:`nis`,
  :func:`nees` for the constant-velocity state ``[x, y, vx, vy]``
  [m, m, m/s, m/s] with position measurements;
- :class:`ProcessNoise`: discretized continuous white acceleration
  (spectral density ``q`` [m²/s³], the default) or the diagonal per-step
  per-step ``Q``;
- :func:`gate_threshold`, :func:`mahalanobis_sq`, :func:`gnn_associate`:
  chi-square gating and global-nearest-neighbour association;
- :class:`ConstantTurnKF` and :func:`ct_step`: a constant-turn-rate EKF on
  ``[x, y, vx, vy, ω]`` with its own horizon prediction (standalone; the
  tracker uses the CV model);
- :class:`Tracker`: track birth, confirmation, coasting and deletion, and
  :meth:`Tracker.predict` to a :class:`~sqpnav.prediction.GaussianPrediction`.
"""

from sqpnav.tracking.association import Association, gate_threshold, gnn_associate, mahalanobis_sq
from sqpnav.tracking.kalman import (
    POSITION_H,
    ConstantVelocityKF,
    KalmanUpdate,
    ProcessNoise,
    chi2_interval,
    innovation,
    kf_predict,
    kf_update,
    nees,
    nis,
    white_acceleration_noise,
)
from sqpnav.tracking.tracker import Track, Tracker, TrackerConfig
from sqpnav.tracking.turn import ConstantTurnKF, ct_step

__all__ = [
    "POSITION_H",
    "Association",
    "ConstantTurnKF",
    "ConstantVelocityKF",
    "KalmanUpdate",
    "ProcessNoise",
    "Track",
    "Tracker",
    "TrackerConfig",
    "chi2_interval",
    "ct_step",
    "gate_threshold",
    "gnn_associate",
    "innovation",
    "kf_predict",
    "kf_update",
    "mahalanobis_sq",
    "nees",
    "nis",
    "white_acceleration_noise",
]
