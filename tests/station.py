"""A station for tests: the paper's Table 2 cell with the part and two obstacles near its path.

The TCPs run level at z = 100 mm in ZA, so the part (300 x 200 mm) has its underside at z = 0 and
each flange (radius 100 mm, nominal) its lowest point at z = 0 too. The pallet under the place
where the part is set down has its top at z = -30: 30 mm under the part and both flanges where
they pass over it, under the clearance of 50 mm. The conveyor beside the start comes within the
exact band (part 60 mm, arm B 80 mm) but keeps the clearance.
"""

from __future__ import annotations

import tomllib

from coordmotion.planner.cell import Cell, parse_cell
from tests.helpers import PAPER_CELL

PALLET_TOP_MM = -30.0
CLEARANCE_MM = 50.0
STATION_TOML = f"""
[part]
width = 300.0
height = 200.0

[[obstacles]]
name = "pallet"
min = [200.0, 300.0, -1100.0]
max = [1300.0, 1300.0, {PALLET_TOP_MM}]

[[obstacles]]
name = "conveyor"
min = [-600.0, -1100.0, -1100.0]
max = [1600.0, -780.0, 100.0]
"""


def paper_station_text() -> str:
    """The cell file's text: cells/paper_table2.toml with the station keys above (the clearance
    first: a top-level key after the robots' tables would land in robot B's)."""
    return f"clearance = {CLEARANCE_MM}\n" + PAPER_CELL.read_text(encoding="utf-8") + STATION_TOML


def paper_station_cell() -> Cell:
    data = tomllib.loads(paper_station_text())
    return parse_cell(data, "<paper cell with two obstacles>", data["name"])
