"""The grid of a sweep: every combination of the axis values, in grid order (last axis fastest),
and each point's cell data (the base cell with the axis values put in)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from coordmotion.planner.cell import Cell, parse_cell
from coordmotion.planner.sweep.spec import Sweep, put


@dataclass(frozen=True)
class Point:
    """One point of the grid: its index in grid order and the cell file's data there."""

    index: int
    values: tuple[float, ...]  # one per axis, in the sweep file's axis order
    cell_data: dict  # TOML data of the point's cell
    cell_path: str  # where messages say the cell came from
    default_name: str


def points(sweep: Sweep) -> list[Point]:
    """All points in grid order: ``itertools.product`` varies the last axis fastest."""
    base = parse_cell(sweep.cell_data, sweep.cell_path, sweep.cell_name)
    return [Point(index, tuple(values), point_data(sweep, values, base),
                  f"{sweep.cell_path} (point {index})", sweep.cell_name)
            for index, values in enumerate(itertools.product(*(a.values for a in sweep.axes)))]


def point_data(sweep: Sweep, values, base: Cell) -> dict:
    """The base cell's TOML data with one value per axis put in (``base``: the parsed base cell,
    for the keys the file leaves to a default)."""
    data = sweep.cell_data
    for axis, value in zip(sweep.axes, values):
        data = put(data, axis.path, value, base)
    return data
