"""Robot dynamics models behind the :class:`DynamicsModel` protocol.

=====================  ===============================  ==================================
name                   model                            state / control
=====================  ===============================  ==================================
``unicycle``           :class:`Unicycle`                ``[px, py, θ]`` / ``[v, ω]``
``crowdnav_unicycle``  :class:`RotateThenMoveUnicycle`  ``[px, py, θ]`` / ``[v, ω]``
``arc_unicycle``       :class:`ArcUnicycle`             ``[px, py, θ]`` / ``[v, ω]``
``holonomic``          :class:`Holonomic`               ``[px, py]`` / ``[vx, vy]``
``unicycle_accel``     :class:`AccelerationUnicycle`    ``[px, py, θ, v, ω]`` / ``[a, α]``
=====================  ===============================  ==================================

``unicycle`` moves along its heading, then turns (sqpnav's Euler step);
``crowdnav_unicycle`` turns, then moves (CrowdNav's ``ActionRot`` robot);
``arc_unicycle`` integrates the arc of constant ``v``, ``ω`` exactly.

See ``docs/models.md``.
"""

from __future__ import annotations

from collections.abc import Callable

from sqpnav.errors import ConfigError
from sqpnav.models._velocity import VelocityUnicycle
from sqpnav.models.acceleration import AccelerationUnicycle
from sqpnav.models.arc import ArcUnicycle
from sqpnav.models.base import DynamicsModel, ModelLimits, check_model, planned_speeds
from sqpnav.models.holonomic import Holonomic, speed_polygon
from sqpnav.models.rotate_then_move import RotateThenMoveUnicycle
from sqpnav.models.unicycle import Unicycle, wrap_angle

__all__ = [
    "MODELS",
    "AccelerationUnicycle",
    "ArcUnicycle",
    "DynamicsModel",
    "Holonomic",
    "ModelLimits",
    "RotateThenMoveUnicycle",
    "Unicycle",
    "VelocityUnicycle",
    "check_model",
    "make_model",
    "model_names",
    "planned_speeds",
    "speed_polygon",
    "wrap_angle",
]

#: registry name -> model factory (no arguments)
MODELS: dict[str, Callable[[], DynamicsModel]] = {
    "unicycle": Unicycle,
    "crowdnav_unicycle": RotateThenMoveUnicycle,
    "arc_unicycle": ArcUnicycle,
    "holonomic": Holonomic,
    "unicycle_accel": AccelerationUnicycle,
}


def model_names() -> tuple[str, ...]:
    """The registry names, in the order of :data:`MODELS`."""
    return tuple(MODELS)


def make_model(name: str) -> DynamicsModel:
    """A new model by registry name; :class:`~sqpnav.errors.ConfigError` for an unknown one."""
    factory = MODELS.get(name) if isinstance(name, str) else None
    if factory is None:
        raise ConfigError(f"unknown robot model {name!r}; available: {', '.join(MODELS)}")
    return factory()
