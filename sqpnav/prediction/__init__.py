"""Obstacle predictions over the horizon: Gaussian and Gaussian-mixture."""

from sqpnav.prediction.gaussian import GaussianPrediction, cv_process_noise_diag, cv_transition
from sqpnav.prediction.mixture import (
    MixtureConstraints,
    MixturePrediction,
    budget_deltas,
    envelope_gaussian,
)
from sqpnav.prediction.modes import goal_modes, heading_weights, maneuver_modes
from sqpnav.prediction.source import ConstraintRows, ConstraintSource

__all__ = [
    "ConstraintRows",
    "ConstraintSource",
    "GaussianPrediction",
    "MixtureConstraints",
    "MixturePrediction",
    "budget_deltas",
    "cv_process_noise_diag",
    "cv_transition",
    "envelope_gaussian",
    "goal_modes",
    "heading_weights",
    "maneuver_modes",
]
