"""The table plate NICOL stands at, read off the kinematics table: the one home of the table's extent and height.

`plate_link` carries the plate's collision box in `links.csv`; its world place follows from the fixed joints down
from the root (`joints.csv`: base_link at z 0.80 m, the plate's top flush with it). Everything that needs the table
top (the IK's floor, the workspace fence, where the simulator stands an object, the scenario nodes) takes it here.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from nicol.hardware.errors import ModelError
from nicol.hardware.model.batch_fk import origin_transform
from nicol.hardware.model.table import KinematicsTable, load_table

PLATE_LINK = "plate_link"


@dataclass(frozen=True)
class TablePlate:
    """The plate's axis-aligned extent in the world [m]."""

    x_range_m: tuple[float, float]
    y_range_m: tuple[float, float]
    top_z_m: float


def table_plate(table: KinematicsTable | None = None) -> TablePlate:
    """The plate's world extent: the corners of `plate_link`'s collision box through the fixed joints above it."""
    table = table or load_table()
    link = table.links.get(PLATE_LINK)
    if link is None or link.collision is None or link.collision.shape != "box":
        raise ModelError(f"links.csv: {PLATE_LINK} needs a collision box (the table plate)")
    box = link.collision
    world_from_link = np.eye(4)
    for joint in table.chain(table.root_link, PLATE_LINK):
        if joint.is_revolute:
            raise ModelError(f"joints.csv: joint {joint.name!r} above the table plate must be fixed")
        world_from_link = world_from_link @ origin_transform(joint.xyz_m, joint.rpy_rad)
    world_from_box = world_from_link @ origin_transform(box.xyz_m, box.rpy_rad)
    half = np.asarray(box.size, dtype=np.float64) / 2.0
    corners = np.array([[*signs * half, 1.0] for signs in map(np.array, itertools.product((-1.0, 1.0), repeat=3))])
    world = (world_from_box @ corners.T).T[:, :3]
    low, high = world.min(axis=0), world.max(axis=0)
    return TablePlate(
        x_range_m=(_tidy(low[0]), _tidy(high[0])), y_range_m=(_tidy(low[1]), _tidy(high[1])), top_z_m=_tidy(high[2])
    )


def _tidy(value_m: float) -> float:
    """Rounded to a micrometre: the table's numbers are given in millimetres, sums of them carry float dust."""
    return round(float(value_m), 6)


TABLE_PLATE = table_plate()
TABLE_X_RANGE_M = TABLE_PLATE.x_range_m
TABLE_Y_RANGE_M = TABLE_PLATE.y_range_m
TABLE_TOP_Z_M = TABLE_PLATE.top_z_m
