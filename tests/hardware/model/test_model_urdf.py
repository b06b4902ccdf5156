"""The generated URDF is complete and loads in pybullet exactly as the table describes it."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from nicol.hardware.model.parts import FACE_DISPLAY_LINK
from nicol.hardware.model.table import load_table
from nicol.hardware.model.urdf import ROBOT_NAME, build_urdf, cached_urdf_path, write_urdf

# pybullet's getJointInfo tuple
INFO_NAME, INFO_TYPE, INFO_LOWER, INFO_UPPER, INFO_LINK_NAME, INFO_PARENT_INDEX = 1, 2, 8, 9, 12, 16


@dataclass
class LoadedRobot:
    client: BulletClient
    body: int
    infos: list[tuple[Any, ...]]


@pytest.fixture(scope="module")
def urdf_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_urdf(tmp_path_factory.mktemp("urdf") / "nicol.urdf")


@pytest.fixture(scope="module")
def root(urdf_path: Path) -> ET.Element:
    return ET.parse(urdf_path).getroot()


@pytest.fixture(scope="module")
def loaded(urdf_path: Path) -> Iterator[LoadedRobot]:
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        body = client.loadURDF(str(urdf_path), useFixedBase=True)
        infos = [client.getJointInfo(body, index) for index in range(client.getNumJoints(body))]
        yield LoadedRobot(client, body, infos)
    finally:
        client.disconnect()


def test_the_urdf_is_xml_for_the_robot(root: ET.Element) -> None:
    assert root.tag == "robot"
    assert root.get("name") == ROBOT_NAME


def test_every_table_joint_and_link_is_in_the_urdf_plus_the_face_display(root: ET.Element) -> None:
    table = load_table()
    joints = {element.get("name"): element for element in root.findall("joint")}
    links = {element.get("name") for element in root.findall("link")}
    assert set(joints) == {joint.name for joint in table.joints} | {"joint_face_display"}
    assert links == set(table.links) | {FACE_DISPLAY_LINK}
    for joint in table.joints:
        element = joints[joint.name]
        assert element.get("type") == joint.kind
        assert [child.get("link") for child in element.iter("parent")] == [joint.parent]
        assert [child.get("link") for child in element.iter("child")] == [joint.child]


def test_no_meshes_anywhere(root: ET.Element) -> None:
    assert root.findall(".//mesh") == []
    assert "package://" not in build_urdf()


def test_every_link_with_mass_has_an_inertial(root: ET.Element) -> None:
    table = load_table()
    links = {element.get("name"): element for element in root.findall("link")}
    with_mass = [name for name, spec in table.links.items() if spec.mass_kg is not None]
    assert len(with_mass) > 50
    for name in with_mass:
        inertial = links[name].find("inertial")
        assert inertial is not None, name
        mass = inertial.find("mass")
        assert mass is not None and float(mass.get("value", "nan")) == table.links[name].mass_kg, name
        assert inertial.find("inertia") is not None, name


def test_pybullet_loads_every_joint(loaded: LoadedRobot) -> None:
    table = load_table()
    assert len(loaded.infos) == len(table.joints) + 1  # + the face display's fixed joint
    names = {info[INFO_NAME].decode() for info in loaded.infos}
    assert names == {joint.name for joint in table.joints} | {"joint_face_display"}
    links = {info[INFO_LINK_NAME].decode() for info in loaded.infos}
    assert links == (set(table.links) - {table.root_link}) | {FACE_DISPLAY_LINK}
    assert loaded.client.getBodyInfo(loaded.body)[0].decode() == table.root_link


def test_pybullet_joint_types_and_limits_equal_the_table(loaded: LoadedRobot) -> None:
    table = load_table()
    revolute = 0
    for info in loaded.infos:
        name = info[INFO_NAME].decode()
        if name == "joint_face_display":
            assert info[INFO_TYPE] == pybullet.JOINT_FIXED
            continue
        spec = table.joint_by_name[name]
        if spec.is_revolute:
            revolute += 1
            assert info[INFO_TYPE] == pybullet.JOINT_REVOLUTE, name
            assert (info[INFO_LOWER], info[INFO_UPPER]) == (spec.lower_rad, spec.upper_rad), name
        else:
            assert info[INFO_TYPE] == pybullet.JOINT_FIXED, name
    assert revolute == len(table.revolute_joints()) == 50


def test_the_cached_urdf_is_the_built_one() -> None:
    assert cached_urdf_path().read_text(encoding="utf-8") == build_urdf()
