"""The path planner: refusals say how near and what clearance was allowed; the closing fingers are checked too."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nicol.hardware.model.geometry import link_shapes
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import grasp_object
from nicol.skills.grasp_poses import GraspObject
from nicol.skills.ik.base import IKTarget, IKTolerance
from nicol.skills.motion import MotionSkills
from nicol.skills.paths import (
    PRE_GRASP_TOLERANCE,
    PROBE_EXCESS_M,
    MotionConfig,
    MotionError,
    Obstacle,
    PathPlanner,
    UnreachableError,
    _Scene,
    _shape_probes,
    clearance_refusal,
)

from .conftest import CAMERAS

ITEM = GraspObject("grasp_object", (0.55, -0.15, 0.80), 0.14, 0.03)


@pytest.fixture
def motion() -> Iterator[MotionSkills]:
    with SimRobot(SimConfig(objects=[grasp_object((0.55, -0.15))], cameras=CAMERAS)) as robot:
        yield MotionSkills(robot, np.random.default_rng(0))


def test_a_clearance_refusal_quotes_the_clearance_allowed_there() -> None:
    message = str(clearance_refusal("right", "r_forearm", "cup", 0.004, 0.009))
    assert message == "the right arm's r_forearm would come within 4 mm of cup (clearance allowed 9 mm)"


def _grasp_joints(motion: MotionSkills) -> np.ndarray:
    planner = motion.planner
    start = motion.robot.arms["right"].read_positions()
    pre = motion.grasp_pose("right", ITEM, back_off_m=motion.config.pre_grasp_m)
    at_pre = planner.solve("right", pre, start, "the pre-grasp pose", PRE_GRASP_TOLERANCE)
    return planner.straight("right", at_pre, pre, motion.grasp_pose("right", ITEM))[-1]


def test_a_neighbour_clear_of_the_open_hand_but_in_the_closing_fingers_way_is_refused(motion: MotionSkills) -> None:
    planner = motion.planner
    joints = _grasp_joints(motion)
    probes = planner.scene("right", {"grasp_object"}).probes
    swept_only = []
    for x in np.arange(0.50, 0.72, 0.02):
        for y in np.arange(-0.26, -0.02, 0.02):
            neighbour = Obstacle("cup", "cylinder", (float(x), float(y), 0.87), (0.04, 0.04, 0.14))
            if neighbour.footprint_distance_m((0.55, -0.15)) < 0.035:
                continue  # it would stand in the target
            scene = _Scene([neighbour], probes)
            planner.kinematics.set_arm("right", joints.tolist())
            if planner.clearances_m(scene)[0][0] < motion.config.object_clearance_m:
                continue  # the open hand is already too near: the path check refuses it
            try:
                planner.check_closing("right", joints, scene)
            except MotionError as refused:
                assert "closed)" in str(refused) and "of cup" in str(refused) and "allowed 15 mm" in str(refused)
                swept_only.append((x, y))
    assert swept_only  # some neighbours only the closing fingers would touch
    far = _Scene([Obstacle("cup", "cylinder", (0.55, 0.2, 0.87), (0.04, 0.04, 0.14))], probes)
    planner.check_closing("right", joints, far)  # one well away: no refusal
    planner.kinematics.set_arm("right", joints.tolist())
    np.testing.assert_allclose(planner.kinematics.joint("r_jointI1"), 0.0)  # the model's hand is left open


def _surface_points(shape: Any, offset_m: float) -> np.ndarray:
    """Points on a link cylinder's side (and, at offset 0, its end faces), pushed `offset_m` outward, link frame."""
    radius, length = shape.size
    angles = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
    heights = np.linspace(-length / 2.0, length / 2.0, 41)
    ring = np.stack([np.cos(angles), np.sin(angles)], -1) * (radius + offset_m)
    side = np.array([[x, y, z] for z in heights for x, y in ring])
    if offset_m == 0.0:
        discs = np.array(
            [
                [r * np.cos(a), r * np.sin(a), z]
                for z in (-length / 2, length / 2)
                for r in np.linspace(0.0, radius, 5)
                for a in angles
            ]
        )
        side = np.concatenate([side, discs])
    rotation = Rotation.from_euler("xyz", shape.rpy_rad).as_matrix()
    return side @ rotation.T + np.asarray(shape.xyz_m)


def _inside(probe: Any, points: np.ndarray) -> np.ndarray:
    """Which points lie in one of the probe's spheres."""
    gaps = np.linalg.norm(points[:, None, :] - probe.points[None, :, :3], axis=-1) - probe.radii_m[None]
    return np.asarray(np.min(gaps, axis=1) <= 1e-9)


@pytest.mark.parametrize("link", ["r_link3", "r_forearm", "r_Iproximal", "l_link6"])
def test_the_probe_spheres_cover_the_collision_cylinders_and_little_more(link: str) -> None:
    kinematics = Kinematics()
    for shape in link_shapes(kinematics.table, link):
        if shape.kind != "cylinder":
            continue
        probe = _shape_probes(link, shape)
        assert probe is not None
        assert _inside(probe, _surface_points(shape, 0.0)).all()  # no waist between two spheres, the rims covered
        assert not _inside(probe, _surface_points(shape, PROBE_EXCESS_M + 0.0005)).any()  # the sides barely overstated


def _generations_searched(planner: PathPlanner) -> int:
    """How long the planner's IK searches a pose out of reach (GAIKPy searches until its budget ends): behind the
    robot, where the joint limits keep the hand, inside the reach sphere that answers farther poses at once."""
    far = IKTarget("right", (-0.5, -0.3, 1.0), (0.0, 0.0, 0.0, 1.0))
    result = planner.solvers["right"].solve(far, np.zeros(8), 0.05, IKTolerance(0.001, 1.0))
    assert not result.reached
    return result.iterations


def test_the_same_seed_plans_the_same_on_a_machine_ten_times_slower(
    motion: MotionSkills, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The IK budget counts search steps (`ik_step_s`): a slow or loaded machine gets as many as a quick one."""
    quick = _generations_searched(PathPlanner(motion.robot, np.random.default_rng(5), MotionConfig()))
    wall = [0.0]

    def slow_clock() -> float:  # every reading a hundredth of a second later: the machine is busy elsewhere
        wall[0] += 0.01
        return wall[0]

    monkeypatch.setattr(time, "perf_counter", slow_clock)
    assert _generations_searched(PathPlanner(motion.robot, np.random.default_rng(5), MotionConfig())) == quick
    on_the_wall_clock = MotionConfig(ik_step_s=None)
    assert _generations_searched(PathPlanner(motion.robot, np.random.default_rng(5), on_the_wall_clock)) < quick / 5


def test_a_pose_beyond_the_arms_reach_is_refused_at_once_saying_why(motion: MotionSkills) -> None:
    pose = np.eye(4)
    pose[:3, 3] = (1.8, -1.5, 1.0)
    expected = r"no IK solution for the goal of the right hand: the target is 1\.\d{3} m beyond the right arm's reach"
    with pytest.raises(UnreachableError, match=expected):
        motion.planner.solve("right", pose, np.zeros(8), "the goal")
