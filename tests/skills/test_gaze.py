"""Gaze: the solver against placo's model, clamping at the limits, and looking / following in the simulator."""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import GAZE_FRAMES
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import PersonConfig
from nicol.skills.action import SkillStatus
from nicol.skills.gaze import (
    FollowAction,
    GazeConfig,
    GazeError,
    GazeSolution,
    GazeSolver,
    LookAtAction,
    PersonFaceTarget,
    PointTarget,
    follow,
    look_at,
)

TICK_S = 0.05
SOLVER = GazeSolver()
LOWER, UPPER = SOLVER.lower_rad, SOLVER.upper_rad


@functools.cache
def _placo() -> Kinematics:
    return Kinematics()


def placo_miss_m(yaw_rad: float, pitch_rad: float, point: FloatArray) -> float:
    """The point's distance from the gaze ray, measured on placo's model (independent of the solver's chain)."""
    model = _placo()
    model.set_joints({"joint_head_z": yaw_rad, "joint_head_y": pitch_rad})
    origin = model.frame_pose(GAZE_FRAMES[0])[:3, 3]
    through = model.frame_pose(GAZE_FRAMES[1])[:3, 3]
    direction = (through - origin) / np.linalg.norm(through - origin)
    offset = point - origin
    assert offset @ direction > 0, "the point must be ahead of the eyes, not behind"
    return float(np.linalg.norm(offset - (offset @ direction) * direction))


angles = st.tuples(
    st.floats(float(LOWER[0]), float(UPPER[0])),
    st.floats(float(LOWER[1]), float(UPPER[1])),
)


@settings(max_examples=60, deadline=None)
@given(angles, st.floats(0.15, 3.0))
def test_gaze_hits_reachable_points_within_a_millimetre(head: tuple[float, float], distance_m: float) -> None:
    origin, direction, _ = SOLVER.ray(*head)
    point = origin + distance_m * direction  # reachable by construction: some head pose looks straight at it
    solution = SOLVER.solve(point)
    assert solution.reachable and solution.clamped == ()
    assert placo_miss_m(solution.yaw_rad, solution.pitch_rad, point) < 1e-3
    assert solution.error_deg < 0.05


@settings(max_examples=15, deadline=None)
@given(st.tuples(st.floats(-1.5, 2.5), st.floats(-2.0, 2.0), st.floats(0.0, 3.5)))
def test_any_point_gets_angles_within_the_limits_and_unreachable_ones_clamp(xyz: tuple[float, float, float]) -> None:
    point = np.array(xyz)
    solution = SOLVER.solve(point)
    assert LOWER[0] <= solution.yaw_rad <= UPPER[0] and LOWER[1] <= solution.pitch_rad <= UPPER[1]
    if solution.reachable:
        assert placo_miss_m(solution.yaw_rad, solution.pitch_rad, point) < 1e-3
        return
    at_limit = {
        "joint_head_z": min(abs(solution.yaw_rad - LOWER[0]), abs(solution.yaw_rad - UPPER[0])) < 1e-6,
        "joint_head_y": min(abs(solution.pitch_rad - LOWER[1]), abs(solution.pitch_rad - UPPER[1])) < 1e-6,
    }
    assert solution.clamped and all(at_limit[name] for name in solution.clamped)
    # No head pose within the limits does better than the clamped aim (checked on a grid).
    grid = [
        SOLVER.miss(yaw, pitch, point)[0]
        for yaw in np.linspace(LOWER[0], UPPER[0], 25)
        for pitch in np.linspace(LOWER[1], UPPER[1], 25)
    ]
    assert solution.error_deg <= min(grid) + 1e-6
    assert solution.error_deg > 0.01


def test_a_point_behind_and_beside_the_head_turns_to_the_yaw_limit_and_says_how_far_off() -> None:
    solution = SOLVER.solve([-0.5, 1.0, 1.45])  # behind the robot, on its left
    assert solution.clamped == ("joint_head_z",) or "joint_head_z" in solution.clamped
    assert solution.yaw_rad == pytest.approx(UPPER[0])
    assert 10.0 < solution.error_deg < 90.0 and solution.miss_m > 0.1


def test_a_point_far_below_clamps_the_pitch_only() -> None:
    solution = SOLVER.solve([0.3, 0.0, 0.2])  # under the table in front of the robot
    assert solution.clamped == ("joint_head_y",) and solution.pitch_rad == pytest.approx(UPPER[1])


@pytest.mark.parametrize("bad", [[1.0, 0.0], [np.nan, 0.0, 1.0], "face"])
def test_a_target_that_is_not_a_point_is_refused(bad: object) -> None:
    with pytest.raises(GazeError, match="finite x, y, z"):
        SOLVER.solve(bad)  # type: ignore[arg-type]


# --- in the simulator -------------------------------------------------------------------------------------------
def _config(**changes: object) -> SimConfig:
    small = CameraConfig(width_px=64, height_px=48, horizontal_fov_rad=2.5, near_m=0.03)
    return SimConfig(cameras=CamerasConfig(left_eye=small, right_eye=small)).model_copy(update=changes)


@pytest.fixture
def robot() -> Iterator[SimRobot]:
    with SimRobot(_config()) as sim_robot:
        yield sim_robot


def sim_gaze_error_deg(robot: SimRobot, point: FloatArray) -> float:
    """The angle between the simulated head's gaze ray (pybullet's link frames) and the direction to the point."""
    origin = robot.world.frame_pose(GAZE_FRAMES[0]).position_m
    through = robot.world.frame_pose(GAZE_FRAMES[1]).position_m
    direction = (through - origin) / np.linalg.norm(through - origin)
    offset = point - origin
    return math.degrees(math.acos(float(np.clip(offset @ direction / np.linalg.norm(offset), -1.0, 1.0))))


def _run(robot: SimRobot, action: object, limit_s: float) -> None:
    from nicol.skills.action import SkillAction

    assert isinstance(action, SkillAction)
    while action.poll() is SkillStatus.RUNNING and robot.clock.now_s() < limit_s:
        robot.clock.advance(TICK_S)


def test_look_at_the_person_turns_the_head_smoothly_under_the_cap_until_the_gaze_meets_the_face(
    robot: SimRobot,
) -> None:
    face = robot.human_sensor.sense().face_position_m
    assert face is not None
    action = look_at(robot.head, PersonFaceTarget(robot.human_sensor), SOLVER)
    positions = [robot.head.read()]
    while action.poll() is SkillStatus.RUNNING and robot.clock.now_s() < 5.0:
        robot.world.step()
        positions.append(robot.head.read())
    assert action.status is SkillStatus.SUCCEEDED
    solution = action.value
    assert isinstance(solution, GazeSolution) and solution.reachable
    assert isinstance(action, LookAtAction) and action.achieved_error_deg < 1.0
    assert sim_gaze_error_deg(robot, face) == pytest.approx(action.achieved_error_deg, abs=0.05)
    speeds = np.abs(np.diff(np.array(positions), axis=0)) / robot.config.timestep_s
    cap = robot.config.speed_caps.head_speed_rad_s
    assert float(np.max(speeds)) <= cap * 1.05 and float(np.max(speeds)) > 0.5 * cap


def test_look_at_an_unreachable_point_turns_to_the_limit_and_reports_it(robot: SimRobot) -> None:
    action = look_at(robot.head, [-0.6, 1.2, 1.5], SOLVER)
    _run(robot, action, 6.0)
    assert action.status is SkillStatus.SUCCEEDED
    solution = action.value
    assert solution is not None and "joint_head_z" in solution.clamped and solution.error_deg > 10.0
    assert robot.head.read()[0] == pytest.approx(UPPER[0], abs=0.02)


def test_look_at_a_person_who_is_not_there_fails_with_a_reason() -> None:
    with SimRobot(_config(person=PersonConfig(enabled=False))) as robot:
        action = look_at(robot.head, PersonFaceTarget(robot.human_sensor), SOLVER)
        assert action.status is SkillStatus.FAILED and "cannot see the person's face" in action.reason
        lost = follow(
            robot.head, PersonFaceTarget(robot.human_sensor), robot.clock, SOLVER, GazeConfig(lost_timeout_s=0.3)
        )
        _run(robot, lost, 2.0)
        assert lost.status is SkillStatus.FAILED and "lost sight" in lost.reason


def test_following_a_moving_face_keeps_the_gaze_on_it_tick_by_tick(robot: SimRobot) -> None:
    sensor = robot.human_sensor
    action = follow(robot.head, PersonFaceTarget(sensor), robot.clock, SOLVER)
    assert isinstance(action, FollowAction)
    _run(robot, action, 2.0)  # first turn from the table up to the face
    assert action.status is SkillStatus.RUNNING
    person = robot.person
    assert person is not None
    errors = []
    for goal in ([1.3, 0.5, 1.5], [1.4, -0.6, 1.35]):  # the person steps left, then right and a little down
        person.move_head(goal)
        for _ in range(int(3.0 / TICK_S)):
            action.poll()
            robot.clock.advance(TICK_S)
            face = sensor.sense().face_position_m
            assert face is not None
            errors.append(sim_gaze_error_deg(robot, face))
    print(f"following: worst {max(errors):.2f} deg, mean {np.mean(errors):.2f} deg")
    assert max(errors) < 3.0, f"worst gaze error while following: {max(errors):.2f} deg"
    assert errors[-1] < 0.5  # settled on the face once it stopped
    action.cancel("person left")
    assert action.status is SkillStatus.CANCELLED
    held = robot.head.read()
    robot.clock.advance(0.5)
    assert np.allclose(robot.head.read(), held, atol=0.01)  # cancelling stops the head


def test_a_still_target_is_not_re_aimed_every_tick(robot: SimRobot) -> None:
    target = PointTarget([0.6, -0.3, 0.85], "cup")
    action = follow(robot.head, target, robot.clock, SOLVER)
    assert isinstance(action, FollowAction)
    _run(robot, action, 3.0)
    assert action.re_aims == 1 and action.error_deg < 0.5
