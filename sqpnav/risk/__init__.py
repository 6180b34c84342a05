"""Chance-constraint mathematics below the planner: z-values, half-spaces, margins, allocation.

Iterative risk allocation, which runs the planner, lives above it in
:mod:`sqpnav.iterative_risk`.
"""

from sqpnav.risk.allocation import ALLOCATIONS, RiskConfig, allocate_risk
from sqpnav.risk.chance import Halfspaces, linearize_chance_constraints, z_value
from sqpnav.risk.constraints import ConstraintData, nonlinear_margins

__all__ = [
    "ALLOCATIONS",
    "ConstraintData",
    "Halfspaces",
    "RiskConfig",
    "allocate_risk",
    "linearize_chance_constraints",
    "nonlinear_margins",
    "z_value",
]
