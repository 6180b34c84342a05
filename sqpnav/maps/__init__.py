"""Maps: occupancy grids, the ROS map_server format, signed distance fields and routes.

* :class:`OccupancyGrid` — cells (0 free, 100 occupied, −1 unknown), resolution
  [m/cell], origin ``(x, y, yaw)``, frame; built from a mask, from polygons, or
  loaded with :func:`load_map_server` (YAML + PGM/PNG, ``negate``, thresholds,
  ``mode``) and written with :func:`save_map_server`.
* :class:`SignedDistanceField` — Euclidean signed distance to the obstacles
  [m] with bilinear values and gradients, computed once per map, cropped per
  step (:meth:`SignedDistanceField.crop`).
* :class:`ObstacleCells` — the boundary obstacle cells in a k-d tree: exact
  clearance to the occupied cell squares, nearest cells (the planner's
  static-obstacle term).
* :func:`plan_route` — shortest route on the map inflated by a clearance
  (Dijkstra on the 8-connected grid graph, then line-of-sight shortcuts);
  :class:`PathReference` — progress along it and a per-stage reference with a
  carrot for the local planner; :class:`RouteFollower` — both together, the
  planner's per-stage reference each step, replanned when the robot is blocked;
  :class:`GiveWay` — waiting beside a narrow section of the route (a door) while
  people come through it (:func:`narrow_sections`, :func:`free_widths`).

See ``docs/maps.md``.
"""

from sqpnav.maps.cells import ObstacleCells
from sqpnav.maps.follow import RouteFollower
from sqpnav.maps.give_way import GiveWay, NarrowSection, free_widths, narrow_sections
from sqpnav.maps.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from sqpnav.maps.map_server import MAP_MODES, load_map_server, save_map_server
from sqpnav.maps.route import NoRouteError, PathReference, plan_route, shortcut
from sqpnav.maps.sdf import SignedDistanceField

__all__ = [
    "FREE",
    "MAP_MODES",
    "OCCUPIED",
    "UNKNOWN",
    "GiveWay",
    "NarrowSection",
    "NoRouteError",
    "ObstacleCells",
    "OccupancyGrid",
    "PathReference",
    "RouteFollower",
    "SignedDistanceField",
    "free_widths",
    "load_map_server",
    "narrow_sections",
    "plan_route",
    "save_map_server",
    "shortcut",
]
