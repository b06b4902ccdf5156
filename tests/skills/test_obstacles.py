"""The other objects on the table are obstacles: paths keep clear of them, or the motion is refused naming one."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from nicol.hardware.interfaces import ObjectState
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION
from nicol.hardware.model.parts import arm_joint_names
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig, grasp_object
from nicol.skills.action import SkillStatus
from nicol.skills.grasp import GraspSkills
from nicol.skills.motion import (
    PRE_GRASP_TOLERANCE,
    GraspObject,
    MotionConfig,
    MotionError,
    MotionSkills,
    Obstacle,
    pose_matrix,
)

from .conftest import CAMERAS, TICK_S, run

INCIDENTS = ("knocked_over", "off_table", "disturbed", "tipped")


def _robot(*objects: ObjectConfig) -> SimRobot:
    return SimRobot(SimConfig(objects=list(objects), cameras=CAMERAS))


@pytest.fixture
def crowded() -> Iterator[SimRobot]:
    """The grasp object at (0.55, -0.15) and a tall box standing between the right hand and it."""
    box = ObjectConfig(name="box", shape="box", position_xy_m=(0.5, -0.45), size_m=(0.06, 0.06, 0.2))
    with _robot(grasp_object((0.55, -0.15)), box) as robot:
        yield robot


def settle(robot: SimRobot, ticks: int = 60) -> None:
    for _ in range(ticks):
        robot.clock.advance(TICK_S)


def _undisturbed(robot: SimRobot, name: str, before: ObjectState) -> None:
    after = robot.object_states()[name]
    assert after.upright and after.on_table
    np.testing.assert_allclose(after.position_m, before.position_m, atol=0.005)
    incidents = [event for event in robot.world.events if event.subject == name and event.kind in INCIDENTS]
    assert not incidents


def _item(robot: SimRobot, name: str = "grasp_object") -> GraspObject:
    state = robot.object_states()[name]
    assert state.size_m is not None
    x, y, _ = state.position_m
    return GraspObject(name, (x, y, 0.80), state.size_m[2], state.size_m[0] / 2.0)


def _straight_in_at_the_object_clearance(robot: SimRobot) -> MotionSkills:
    """The planner as it was: 15 mm from the neighbours all the way in, straight-in approaches only."""
    motion = MotionSkills(
        robot, np.random.default_rng(0), config=MotionConfig(approach_clearance_m=0.015, pre_grasp_fallback_m=0.0)
    )
    full = motion.config.pre_grasp_m
    motion._approaches = lambda headings, placing: [(heading, False, full, 0) for heading in headings]  # type: ignore[method-assign]
    return motion


def test_object_states_carry_the_shape() -> None:
    with _robot(
        grasp_object(),
        ObjectConfig(name="box", shape="box", position_xy_m=(0.4, 0.2), yaw_rad=0.5, size_m=(0.1, 0.05, 0.2)),
    ) as robot:
        states = robot.object_states()
    assert states["grasp_object"].shape == "cylinder" and states["grasp_object"].size_m == (0.06, 0.06, 0.14)
    assert states["box"].shape == "box" and states["box"].size_m == (0.1, 0.05, 0.2)
    assert states["box"].yaw_rad == pytest.approx(0.5, abs=1e-3)


def test_obstacle_distances_follow_the_shape() -> None:
    cylinder = Obstacle("cup", "cylinder", (0.5, 0.0, 0.87), (0.06, 0.06, 0.14))
    points = np.array([[0.5, 0.1, 0.87], [0.5, 0.0, 1.04], [0.5, 0.0, 0.87]])
    np.testing.assert_allclose(cylinder.distances_m(points), [0.07, 0.10, -0.03], atol=1e-9)
    turned = Obstacle("book", "box", (0.5, 0.0, 0.9), (0.2, 0.04, 0.2), yaw_rad=np.pi / 2)
    np.testing.assert_allclose(turned.distances_m(np.array([[0.5, 0.15, 0.9], [0.6, 0.0, 0.9]])), [0.05, 0.08])
    assert turned.footprint_distance_m((0.5, 0.2)) == pytest.approx(0.1)


def test_a_reach_whose_direct_path_sweeps_through_another_object_goes_around(crowded: SimRobot) -> None:
    box = crowded.object_states()["box"]
    motion = MotionSkills(crowded, np.random.default_rng(0))
    item = _item(crowded)
    start = crowded.arms["right"].read_positions()
    pre_grasp = motion.grasp_pose("right", item, back_off_m=motion.config.pre_grasp_m)
    at_pre = motion.planner.solve("right", pre_grasp, start, "the pre-grasp pose", PRE_GRASP_TOLERANCE)
    line = motion.planner.straight("right", at_pre, pre_grasp, motion.grasp_pose("right", item))
    with pytest.raises(MotionError, match="of box"):  # the direct joint path from where the arm is hits the box
        motion.planner.trajectory("right", [start, at_pre, *line], motion.planner.scene("right", {"grasp_object"}))
    grasp = GraspSkills(crowded, motion).grasp("right", item)
    run(crowded, grasp)
    assert grasp.status is SkillStatus.SUCCEEDED, grasp.reason
    _undisturbed(crowded, "box", box)


def test_a_reach_that_cannot_keep_clear_is_refused_naming_the_object() -> None:
    # 20 mm behind the target: no heading, straight in or from above, keeps the arm clear of it.
    box = ObjectConfig(name="tall_box", shape="box", position_xy_m=(0.55, -0.23), size_m=(0.06, 0.06, 0.2))
    with _robot(grasp_object((0.55, -0.15)), box) as robot:
        before = robot.object_states()["tall_box"]
        start = robot.arms["right"].read_positions()
        reach = MotionSkills(robot, np.random.default_rng(0)).reach("right", _item(robot))
        assert reach.status is SkillStatus.FAILED
        assert "tall_box" in reach.reason and "clearance" in reach.reason
        settle(robot, 30)
        np.testing.assert_allclose(robot.arms["right"].read_positions(), start, atol=1e-3)
        _undisturbed(robot, "tall_box", before)


@pytest.mark.parametrize("other_xy_m", [(0.50, -0.30), (0.45, -0.12)])
def test_placing_next_to_another_object_leaves_it_standing_or_is_refused(other_xy_m: tuple[float, float]) -> None:
    other = ObjectConfig(name="other", shape="cylinder", position_xy_m=other_xy_m, radius_m=0.03, height_m=0.14)
    with _robot(grasp_object(), other) as robot:
        before = robot.object_states()["other"]
        skills = GraspSkills(robot, MotionSkills(robot, np.random.default_rng(0)))
        item = _item(robot)
        pick_up = skills.pick_up("right", item)
        run(robot, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        place = skills.place("right", item, (0.45, -0.25, 0.80))
        run(robot, place)
        settle(robot)
        if place.status is SkillStatus.SUCCEEDED:
            placed = robot.object_states()["grasp_object"]
            assert placed.upright and placed.on_table
        else:
            assert "other" in place.reason, place.reason
        _undisturbed(robot, "other", before)


def test_a_spot_too_near_another_object_is_refused_before_anything_moves() -> None:
    other = ObjectConfig(name="other", shape="cylinder", position_xy_m=(0.45, -0.19), radius_m=0.03, height_m=0.14)
    with _robot(grasp_object(), other) as robot:
        skills = GraspSkills(robot, MotionSkills(robot, np.random.default_rng(0)))
        item = _item(robot)
        pick_up = skills.pick_up("right", item)
        run(robot, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        held_at = robot.arms["right"].read_positions()
        place = skills.place("right", item, (0.45, -0.25, 0.80))
        run(robot, place)
        assert place.status is SkillStatus.FAILED
        assert "other" in place.reason and "mm from" in place.reason, place.reason
        np.testing.assert_allclose(robot.arms["right"].read_positions(), held_at, atol=1e-3)
        assert robot.hands["right"].holding() == "grasp_object"


def test_a_neighbour_on_the_natural_approach_line_is_passed_by_another_heading(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    neighbour = ObjectConfig(name="cup", shape="cylinder", position_xy_m=(0.62, -0.28), radius_m=0.03, height_m=0.14)
    with _robot(grasp_object((0.55, -0.15)), neighbour) as robot:
        before = robot.object_states()["cup"]
        motion = MotionSkills(robot, np.random.default_rng(0))
        skills = GraspSkills(robot, motion)
        natural_only = _straight_in_at_the_object_clearance(robot)
        monkeypatch.setattr("nicol.skills.motion.approach_headings", lambda side, item: [np.pi / 2])
        refused = natural_only.check_reach("right", _item(robot))
        assert refused.status is SkillStatus.FAILED and "cup" in refused.reason, refused.reason
        monkeypatch.undo()
        pick_up = skills.pick_up("right", _item(robot))
        run(robot, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        assert robot.hands["right"].holding() == "grasp_object"
        heading = motion._grasp_heading["right"][1]
        assert abs(heading - np.pi / 2) > 0.1  # not along y
        _undisturbed(robot, "cup", before)


def _counting_solves(monkeypatch: pytest.MonkeyPatch, motion: MotionSkills) -> list[str]:
    """What each IK solve of the planner is for, in order, from now on."""
    solves: list[str] = []
    solve = motion.planner.solve
    monkeypatch.setattr(motion.planner, "solve", lambda *args, **kw: solves.append(args[3]) or solve(*args, **kw))
    return solves


def test_arm_for_and_the_reach_after_it_plan_once(monkeypatch: pytest.MonkeyPatch) -> None:
    with _robot(grasp_object((0.55, -0.15))) as robot:
        motion = MotionSkills(robot, np.random.default_rng(0))
        solves = _counting_solves(monkeypatch, motion)
        item = _item(robot)
        side = motion.arm_for(item)
        planned = len(solves)
        assert side == "right" and planned >= 1
        reach = motion.reach(side, item)
        assert reach.status is SkillStatus.RUNNING and len(solves) == planned  # the kept plan: no new IK
        robot.clock.advance(0.5)
        reach.poll()
        moved = motion.check_reach(side, item)  # the arm has moved since: planned afresh
        assert moved.status is not SkillStatus.FAILED or "IK" not in moved.reason
        assert len(solves) > planned


def test_the_pick_up_after_arm_for_moves_on_its_plan_though_opening_the_hand_stirred_the_arm(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    with _robot(grasp_object((0.55, -0.15))) as robot:
        motion = MotionSkills(robot, np.random.default_rng(0))
        solves = _counting_solves(monkeypatch, motion)
        item = _item(robot)
        side = motion.arm_for(item)
        planned = solves.count("the pre-grasp pose")
        pick_up = GraspSkills(robot, motion).pick_up(side, item)
        run(robot, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        assert solves.count("the pre-grasp pose") == planned  # the reach took arm_for's plan


def test_a_neighbour_65_mm_behind_the_target_no_longer_blocks_the_pick_up() -> None:
    # 65 mm footprint gap, right on the right hand's natural line in: every heading used to bring the arm within 15 mm.
    neighbour = ObjectConfig(name="cup", shape="cylinder", position_xy_m=(0.55, -0.275), radius_m=0.03, height_m=0.14)
    with _robot(grasp_object((0.55, -0.15)), neighbour) as robot:
        before = robot.object_states()["cup"]
        refused = _straight_in_at_the_object_clearance(robot).check_reach("right", _item(robot))
        assert refused.status is SkillStatus.FAILED and "of cup" in refused.reason, refused.reason
        assert "clearance allowed 15 mm" in refused.reason
        motion = MotionSkills(robot, np.random.default_rng(0))
        pick_up = GraspSkills(robot, motion).pick_up(motion.arm_for(_item(robot)), _item(robot))
        run(robot, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        assert robot.hands["right"].holding() == "grasp_object"
        _undisturbed(robot, "cup", before)


def test_the_reach_after_a_refused_arm_for_gives_the_reason_without_planning_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 20 mm behind the target for either hand's natural approach: neither arm can.
    boxes = [
        ObjectConfig(name=name, shape="box", position_xy_m=(0.55, y), size_m=(0.06, 0.06, 0.2))
        for name, y in (("tall_box", -0.23), ("other_box", -0.07))
    ]
    with _robot(grasp_object((0.55, -0.15)), *boxes) as robot:
        quick = MotionConfig(pre_grasp_fallback_m=0.0, ik_branches=0, heading_ik_budget_s=0.1)  # a quick test
        motion = MotionSkills(robot, np.random.default_rng(0), config=quick)
        solves = _counting_solves(monkeypatch, motion)
        item = _item(robot)
        assert motion.arm_for(item) == "right"  # neither arm can: the nearer one
        planned = len(solves)
        reach = motion.reach("right", item)
        assert reach.status is SkillStatus.FAILED and "_box" in reach.reason, reach.reason
        assert "approaches tried, none clear" in reach.reason
        assert len(solves) == planned  # the kept refusal: no new IK


def test_a_retract_blocked_behind_the_hand_goes_straight_up_instead() -> None:
    cup = ObjectConfig(name="cup", shape="cylinder", position_xy_m=(0.55, -0.29), radius_m=0.03, height_m=0.14)
    with _robot(cup) as robot:
        before = robot.object_states()["cup"]
        motion = MotionSkills(robot, np.random.default_rng(0))
        pose = pose_matrix((0.55, -0.15, 0.90), GRASP_ROTATION["right"])  # the palm's normal along +y: back is -y
        reach = motion.reach("right", pose, approach=(0.0, 0.0, -1.0))  # down from above, as a place comes
        run(robot, reach)
        assert reach.status is SkillStatus.SUCCEEDED, reach.reason
        chain = motion.chains["right"]
        here = chain.pose(robot.arms["right"].read_positions())[0]
        retract = motion.retract("right")
        run(robot, retract)
        assert retract.status is SkillStatus.SUCCEEDED, retract.reason
        moved = chain.pose(robot.arms["right"].read_positions())[0] - here
        np.testing.assert_allclose(moved, [0.0, 0.0, motion.config.retract_m], atol=0.01)  # up, not back
        _undisturbed(robot, "cup", before)


def test_a_box_held_across_its_edge_is_covered_to_its_corners_on_the_way_to_a_place(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The held object's spheres sit where the object is in the hand: an oblique grasp puts it further out."""
    box = ObjectConfig(name="box", shape="box", position_xy_m=(0.55, -0.2), size_m=(0.065, 0.05, 0.14))
    monkeypatch.setattr("nicol.skills.motion.approach_headings", lambda side, item: [np.pi / 2 - np.pi / 6])
    with _robot(box) as robot:
        motion = MotionSkills(robot, np.random.default_rng(0))
        pick_up = GraspSkills(robot, motion).pick_up("right", _item(robot, "box"))
        run(robot, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        state = robot.object_states()["box"]
        planner = motion.planner
        held = [probe for probe in planner.scene("right").probes if probe.label == "held box"]
        assert len(held) == 1
        planner.kinematics.set_arm("right", robot.arms["right"].read_positions())
        centres = (planner.kinematics.frame_pose(held[0].frame) @ held[0].points.T).T[:, :3]
        cos, sin = np.cos(state.yaw_rad), np.sin(state.yaw_rad)
        for dx in (-0.0325, 0.0325):
            for dy in (-0.025, 0.025):
                for dz in (-0.07, 0.07):
                    corner = np.add(state.position_m, (cos * dx - sin * dy, sin * dx + cos * dy, dz))
                    gaps = np.linalg.norm(centres - corner, axis=1) - held[0].radii_m
                    assert gaps.min() <= 0.002, f"corner {corner} is {gaps.min() * 1000:.1f} mm outside the spheres"
        half_diagonal = float(np.hypot(0.065, 0.05) / 2)
        assert np.all(held[0].radii_m <= half_diagonal * 1.05)  # no more than a box's corners need


# Where a place left the right forearm, 9 mm from a tall box standing near the body (a pick-up bench scene).
BESIDE_THE_BOX_RAD = (0.7165, 0.8738, 0.6284, -0.5989, -1.5708, -0.0685, -0.2873, -0.7086)


@contextmanager
def _beside_a_tall_box() -> Iterator[SimRobot]:
    near = ObjectConfig(
        name="near_box", shape="box", position_xy_m=(0.2766, -0.1949), size_m=(0.059, 0.059, 0.152), yaw_rad=0.0072
    )
    far = ObjectConfig(name="far_box", shape="box", position_xy_m=(0.487, -0.288), size_m=(0.061, 0.061, 0.126))
    with _robot(near, far) as robot:
        robot.world.reset_joints(dict(zip(arm_joint_names("right"), BESIDE_THE_BOX_RAD, strict=True)))
        yield robot


@pytest.mark.parametrize("search_nodes", [0, 600])
def test_an_arm_beside_a_tall_box_goes_round_it_to_park_and_to_the_box_behind(search_nodes: int) -> None:
    """Both joint paths from there to the park pose, direct and up and over, sweep the forearm into the near box; a
    search round it in joint space finds a way (0 nodes: no search), and the box behind is reached from there."""
    with _beside_a_tall_box() as robot:
        motion = MotionSkills(robot, np.random.default_rng(0), config=MotionConfig(transit_search_nodes=search_nodes))
        planner = motion.planner
        start = robot.arms["right"].read_positions()
        park = np.asarray(motion.config.park_rad["right"], dtype=float)
        far = GraspObject.box("far_box", (0.487, -0.288, 0.80), (0.061, 0.061, 0.126), 0.0)
        reach = motion.check_reach("right", far)
        if search_nodes == 0:
            with pytest.raises(MotionError, match=r"r_forearm would come within \d+ mm of near_box"):
                planner.direct_or_detour(
                    "right",
                    [start, park],
                    lambda: [start, planner.raised("right", start), park],
                    planner.scene("right"),
                )
            return
        way = planner.direct_or_detour(
            "right", [start, park], lambda: [start, planner.raised("right", start), park], planner.scene("right")
        )
        np.testing.assert_allclose(way.positions_rad[-1], park)
        assert reach.status is SkillStatus.SUCCEEDED, reach.reason


def test_the_search_round_the_objects_finds_the_same_way_for_the_same_seed() -> None:
    near = ObjectConfig(name="near_box", shape="box", position_xy_m=(0.277, -0.195), size_m=(0.059, 0.059, 0.152))
    with _robot(near) as robot:
        ways = []
        for _ in range(2):
            motion = MotionSkills(robot, np.random.default_rng(7))
            planner = motion.planner
            start = np.asarray(motion.config.park_rad["right"], dtype=float)
            goal = planner.solve("right", pose_matrix((0.49, -0.40, 0.93), GRASP_ROTATION["right"]), start, "goal")
            ways.append(planner.search_transit("right", start, goal, planner.scene("right")))
        assert len(ways[0]) >= 2 and len(ways[0]) == len(ways[1])
        for first, second in zip(*ways, strict=True):
            np.testing.assert_array_equal(first, second)
        np.testing.assert_array_equal(ways[0][0], start)
        np.testing.assert_allclose(ways[0][-1], goal)
        motion.planner.trajectory("right", ways[0], motion.planner.scene("right"))  # every segment passes the checks


def test_a_search_that_cannot_get_through_says_so() -> None:
    with _robot() as robot:
        motion = MotionSkills(robot, np.random.default_rng(0), config=MotionConfig(transit_search_nodes=2))
        planner = motion.planner
        start = np.asarray(motion.config.park_rad["right"], dtype=float)
        goal = planner.solve("right", pose_matrix((0.55, -0.2, 0.95), GRASP_ROTATION["right"]), start, "goal")
        with pytest.raises(MotionError, match="no way round the objects for the right arm within 2 searched"):
            planner.search_transit("right", start, goal, planner.scene("right"))
