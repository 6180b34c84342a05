"""Receding-horizon chance-constrained planner.

:class:`Planner` turns a robot state, a goal and an obstacle prediction into
the next control. The modules of this package are the parts of one planning
step, in the order they run:

``request``     validation of the arguments (:class:`~sqpnav.planner.request.PlanRequest`)
``obstacles``   which obstacles the QP constrains, with which risk levels
``starts``      initial nominal controls (warm, goal rollout, stop / left / right)
``multistart``  when to try the alternatives, and the backoff after fruitless tries
``solve``       the SQP solve, shielded from solver failures, every solution verified
``fallback``    the plan returned when no QP gave a usable one
``result``      :class:`PlanResult`, :class:`PlanStatus` and their assembly
``memory``      :class:`PlannerMemory`, what the planner carries between calls
``limits``      control bounds and rate limits as enforced outside the QP
``commands``    every returned plan exactly within those limits
``planner``     :class:`Planner`, which runs them
"""

from sqpnav.planner.memory import PlannerMemory
from sqpnav.planner.planner import Planner
from sqpnav.planner.request import MAX_HEADING
from sqpnav.planner.result import PlanResult, PlanStatus

__all__ = ["MAX_HEADING", "PlanResult", "PlanStatus", "Planner", "PlannerMemory"]
