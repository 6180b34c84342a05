"""Write the office map shipped in ``sqpnav/data/maps`` (map_server YAML + PGM).

The map was drawn for sqpnav: :func:`sqpnav.sim.wall_scenarios.office_polygons`
rasterized at 0.05 m over ``OFFICE_BOUNDS`` with
:meth:`sqpnav.maps.OccupancyGrid.from_polygons` and written with
:func:`sqpnav.maps.save_map_server`. ``tests/test_wall_scenarios.py`` checks that
the shipped files load to exactly this grid.

Usage::

    python benchmarks/make_office_map.py [OUT_DIR]   # default: sqpnav/data/maps
"""

from __future__ import annotations

import sys
from pathlib import Path

from sqpnav.maps import OccupancyGrid, save_map_server
from sqpnav.sim.wall_scenarios import OFFICE_BOUNDS, WALL_RESOLUTION, office_polygons


def office_grid() -> OccupancyGrid:
    """The office polygons as a grid (0.05 m cells)."""
    return OccupancyGrid.from_polygons(office_polygons(), WALL_RESOLUTION, OFFICE_BOUNDS)


def main(argv: list[str]) -> int:
    """Write ``office.yaml`` and ``office.pgm`` into the given directory."""
    out = Path(argv[0]) if argv else Path(__file__).resolve().parents[1] / "sqpnav/data/maps"
    out.mkdir(parents=True, exist_ok=True)
    path = save_map_server(office_grid(), out / "office.yaml")
    print(f"wrote {path} and {path.with_suffix('.pgm')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
