"""The table plate's extent and height come from the kinematics table: change the table, and they follow."""

from __future__ import annotations

import dataclasses

import pytest

from nicol.hardware.errors import ModelError
from nicol.hardware.model.table import load_table
from nicol.hardware.model.table_plate import TABLE_PLATE, TABLE_TOP_Z_M, TablePlate, table_plate


def test_the_shipped_plate_is_one_by_two_metres_with_its_top_flush_with_base_link() -> None:
    assert TablePlate(x_range_m=(0.0, 1.0), y_range_m=(-1.0, 1.0), top_z_m=0.8) == TABLE_PLATE
    assert TABLE_PLATE.top_z_m == TABLE_TOP_Z_M


def test_raising_the_robot_raises_the_table_top() -> None:
    table = load_table()
    base = table.joint_by_name["joint_base"]
    raised = dataclasses.replace(base, xyz_m=(base.xyz_m[0], base.xyz_m[1], base.xyz_m[2] + 0.1))
    joints = tuple(raised if joint.name == "joint_base" else joint for joint in table.joints)
    plate = table_plate(dataclasses.replace(table, joints=joints))
    assert plate.top_z_m == pytest.approx(0.9)
    assert plate.x_range_m == TABLE_PLATE.x_range_m


def test_a_plate_without_its_box_is_a_model_error() -> None:
    table = load_table()
    links = dict(table.links)
    links["plate_link"] = dataclasses.replace(links["plate_link"], collision=None)
    with pytest.raises(ModelError, match="plate_link needs a collision box"):
        table_plate(dataclasses.replace(table, links=links))
