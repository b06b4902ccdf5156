"""Arm motion skills: reach a pose or an object, retract, lift, go to a handover pose, point at something.

Each skill plans first and then moves. Planning (slow: IK and path checks) runs in the injected executor, so a
real robot's tick stays short and a simulated run stays deterministic (the inline executor). A plan is a joint
trajectory through checked waypoints:
- IK for the goal (GAIKPy by default, any registered solver), seeded with where the arm is;
- for an approach (reach): first a pre-grasp pose drawn back along the approach direction (the palm's normal),
  then the final straight line in task space, solved waypoint by waypoint warm-started from the previous one
  (GAIKPy's compiled damped least squares on the arm chain, so the hand really moves on the line and the joints
  move continuously; a few microseconds a waypoint);
- every waypoint and the joint-space interpolation between them, at `check_step_rad`, checked against the model:
  no self-collision (the table and scaffold are links of the model, so an arm through the table counts) and the
  hand's frames above the table top by `table_clearance_m`; the forearm, hand and any held object (spheres along
  their links, from FK) kept `object_clearance_m` clear of every other object the robot knows of
  (`Robot.object_states()`, read when the plan starts; a backend that knows none leaves only the target known);
- times from the speed: each segment takes as long as its largest joint change needs at `speed_rad_s` (the arm's
  own cap still applies in the hardware layer).
A plan that fails any check fails the skill with the reason; nothing moves.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Collection, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field
from scipy.spatial.transform import Rotation, Slerp

from nicol.hardware.errors import NicolError
from nicol.hardware.interfaces import ObjectState, Robot
from nicol.hardware.model.geometry import link_shapes
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import SIDES, Side, arm_joint_names, arm_tool_frame, side_prefix
from nicol.hardware.safety import JointTrajectory
from nicol.skills.action import CommandAction, InlineExecutor, SkillAction, SkillStatus, WorkerAction
from nicol.skills.ik.base import STRICT, IKSolver, IKTarget, IKTolerance, make_solver
from nicol.skills.ik.chain import TABLE_TOP_Z_M, ArmChain, Goal
from nicol.skills.ik.dls import refine_dls

FloatArray = npt.NDArray[np.float64]

# The grasp that closes on an upright object: fingers forward (+x), palm sideways against the object, thumb up.
# Tool-frame axes in the world: x is the palm's normal (into the object), -y the fingers, z the thumb side.
GRASP_ROTATION: dict[Side, FloatArray] = {
    "right": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    "left": np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
}
PRE_GRASP_TOLERANCE = IKTolerance(0.010, 5.0)  # [m], [deg]
HAND_CHECK_FRAMES = ("palm", "tool0", "Itip", "Mtip", "Rtip", "Ltip", "Ttip")
# A handover toward a seen hand stops this far short of it along x, inside this box (robot's side of the table),
# on the half of the arm in use: an arm does not offer across the body.
HANDOVER_GAP_M = 0.15
HANDOVER_BOX_M: dict[Side, tuple[FloatArray, FloatArray]] = {
    "right": (np.array([0.45, -0.6, 0.95]), np.array([0.75, -0.2, 1.25])),
    "left": (np.array([0.45, 0.2, 0.95]), np.array([0.75, 0.6, 1.25])),
}
POINTING_MIN_HEIGHT_M = 0.15  # a pointing hand stays this far above the table top
POINTING_TOLERANCE = IKTolerance(0.02, 8.0)  # pointing needs the direction, not millimetres
STRAIGHT_ITERATIONS = 200  # damped least-squares steps for one waypoint of a straight line (a few are used)
# The links whose swept volume is checked against the objects on the table (suffixes after the side's prefix).
SWEPT_LINKS = ("link6", "forearm", "palm", *(f"{finger}{part}" for finger in "IMRLT" for part in
               ("proximal", "middle", "tip")))  # fmt: skip
BOX_PROBE_CELLS = 5  # a box link (the palm) is covered by spheres over a grid of this many cells a side
# An object whose shape the backend does not tell is taken as the paper's grasp object (diameter, diameter, height).
UNKNOWN_OBJECT_SIZE_M = (0.06, 0.06, 0.14)
# A probe point that starts nearer an object than the clearance (the hand that just let go) may not get nearer.
CLOSER_TOLERANCE_M = 0.002


# Where the arms start: raised forward, the hand above the table's far half, clear of the eyes' view of the table.
PARK_RAD: dict[Side, tuple[float, ...]] = {
    "right": (1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "left": (-1.57, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
}

DEFAULT_HANDOVER_XYZ_M: dict[Side, tuple[float, float, float]] = {
    "right": (0.62, -0.25, 1.05),
    "left": (0.62, 0.25, 1.05),
}


class MotionError(NicolError):
    """A motion that cannot be planned: no IK solution, a collision or the table on the way; says which."""


class MotionConfig(BaseModel):
    """How the arms move; units in the names."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    speed_rad_s: float = Field(0.5, gt=0, description="largest joint speed of a planned motion [rad/s]")
    pre_grasp_m: float = Field(0.10, ge=0, le=0.3, description="pre-grasp distance along the approach [m]")
    approach_waypoints: int = Field(8, ge=1, le=100, description="IK waypoints on a straight segment")
    check_step_rad: float = Field(0.05, gt=0, le=0.5, description="path check resolution (largest joint step)")
    table_clearance_m: float = Field(0.015, ge=0, description="hand frames stay this far above the table top [m]")
    grasp_clearance_m: float = Field(0.003, ge=0, description="gap between palm and object when reached [m]")
    lift_m: float = Field(0.10, gt=0, le=0.4, description="how far lift raises the hand [m]")
    retract_m: float = Field(0.12, gt=0, le=0.4, description="how far retract draws the hand back [m]")
    via_lift_m: float = Field(0.20, gt=0, le=0.4, description="how high a reach goes when the direct path is blocked")
    object_clearance_m: float = Field(
        0.015, ge=0, le=0.2, description="arm, hand and held object stay this far from other objects [m]"
    )
    place_gap_m: float = Field(0.01, ge=0, le=0.2, description="least gap between a placed object and another [m]")
    pointing_reach_m: float = Field(0.45, gt=0.1, le=0.8, description="hand distance from the shoulder when pointing")
    ik_solver: str = Field("gaikpy", description="IK solver for goals")
    ik_budget_s: float = Field(1.0, gt=0, description="time per IK solve [s]")
    ik_position_m: float = Field(STRICT.position_m, gt=0, description="IK position tolerance for motion goals [m]")
    ik_orientation_deg: float = Field(
        STRICT.orientation_deg, gt=0, description="IK orientation tolerance for motion goals [deg]"
    )
    park_rad: dict[Side, tuple[float, ...]] = Field(
        default_factory=lambda: dict(PARK_RAD), description="joint values `park` returns an arm to [rad]"
    )
    handover_xyz_m: dict[Side, tuple[float, float, float]] = Field(
        default_factory=lambda: dict(DEFAULT_HANDOVER_XYZ_M),
        description="where a hand offers an object when no person is seen [m, world]",
    )


@dataclass(frozen=True)
class GraspObject:
    """An upright object as a skill sees it: the centre of its base on the table, its height and half width [m]."""

    name: str
    base_m: tuple[float, float, float]
    height_m: float
    half_width_m: float

    @property
    def centre_m(self) -> FloatArray:
        x, y, z = self.base_m
        return np.array([x, y, z + self.height_m / 2.0])


@dataclass(frozen=True)
class Obstacle:
    """An object on the table the arm must keep clear of: an upright cylinder or a box turned by `yaw_rad`."""

    name: str
    shape: Literal["cylinder", "box"]
    centre_m: tuple[float, float, float]
    size_m: tuple[float, float, float]  # cylinder: diameter, diameter, height; box: edges x y z
    yaw_rad: float = 0.0

    @classmethod
    def from_state(cls, state: ObjectState) -> Obstacle:
        """As the backend sees it; one lying over (or of unknown shape) as an upright cylinder around all of it."""
        size = state.size_m or UNKNOWN_OBJECT_SIZE_M
        if state.shape is None or not state.upright:
            across = float(np.linalg.norm(size)) if not state.upright else max(size[0], size[1])
            height = across if not state.upright else size[2]
            return cls(state.name, "cylinder", state.position_m, (across, across, height))
        return cls(state.name, state.shape, state.position_m, size, state.yaw_rad)

    def _local(self, points_m: FloatArray) -> FloatArray:
        offset = np.asarray(points_m, dtype=float) - np.asarray(self.centre_m)
        cos, sin = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        x = cos * offset[..., 0] + sin * offset[..., 1]
        y = -sin * offset[..., 0] + cos * offset[..., 1]
        return np.stack([x, y, offset[..., 2]], axis=-1)

    def distances_m(self, points_m: FloatArray) -> FloatArray:
        """Signed distance of each point (N x 3, world) to the object's surface: negative inside [m]."""
        local = self._local(points_m)
        half = np.asarray(self.size_m) / 2.0
        if self.shape == "cylinder":
            gaps = np.stack([np.hypot(local[..., 0], local[..., 1]) - half[0], np.abs(local[..., 2]) - half[2]], -1)
        else:
            gaps = np.abs(local) - half
        outside = np.linalg.norm(np.maximum(gaps, 0.0), axis=-1)
        return np.asarray(outside + np.minimum(np.max(gaps, axis=-1), 0.0), dtype=float)

    def footprint_distance_m(self, xy_m: tuple[float, float]) -> float:
        """Distance from a table point to the object's footprint (negative inside) [m]."""
        point = np.array([[xy_m[0], xy_m[1], self.centre_m[2]]])
        return (
            float(self.distances_m(point)[0])
            if self.shape == "box"
            else float(np.hypot(point[0, 0] - self.centre_m[0], point[0, 1] - self.centre_m[1]) - self.size_m[0] / 2.0)
        )


@dataclass(frozen=True)
class _Probe:
    """Spheres fixed in one frame of the arm: centres (N x 3, homogeneous, frame coordinates) and radii [m]."""

    frame: str
    points: FloatArray
    radii_m: FloatArray
    label: str  # how a message names it: the link, or the held object


def _shape_probes(frame: str, shape: Any) -> _Probe | None:
    """Spheres covering one link primitive: along a cylinder's axis, over a box's two larger faces' middle."""
    rotation = Rotation.from_euler("xyz", shape.rpy_rad).as_matrix()
    if shape.kind == "cylinder":
        radius, length = shape.size
        count = max(2, math.ceil(length / radius) + 1)
        local = np.stack([np.zeros(count), np.zeros(count), np.linspace(-length / 2, length / 2, count)], -1)
        radii = np.full(count, radius)
    elif shape.kind == "box":
        half = np.asarray(shape.size) / 2.0
        thin = int(np.argmin(half))
        wide = [axis for axis in range(3) if axis != thin]
        cells = BOX_PROBE_CELLS
        grid = [np.linspace(-half[axis] * (1 - 1 / cells), half[axis] * (1 - 1 / cells), cells) for axis in wide]
        local = np.zeros((cells * cells, 3))
        local[:, wide[0]], local[:, wide[1]] = (values.reshape(-1) for values in np.meshgrid(*grid))
        cell_half_diagonal = float(np.hypot(half[wide[0]], half[wide[1]])) / cells
        radii = np.full(cells * cells, float(np.hypot(cell_half_diagonal, half[thin])))
    else:
        return None
    points = local @ rotation.T + np.asarray(shape.xyz_m)
    return _Probe(frame, np.column_stack([points, np.ones(len(points))]), radii, frame)


def arm_probes(kinematics: Kinematics, side: Side) -> list[_Probe]:
    """The spheres that stand for the side's forearm and hand in the object checks."""
    prefix = side_prefix(side)
    probes = []
    for link in SWEPT_LINKS:
        for shape in link_shapes(kinematics.table, prefix + link):
            probe = _shape_probes(prefix + link, shape) if shape.collides else None
            if probe is not None:
                probes.append(probe)
    return probes


@dataclass(frozen=True)
class _Scene:
    """What one plan keeps clear of: the other objects, and the spheres of the arm (and what it holds)."""

    obstacles: list[Obstacle]
    probes: list[_Probe]


def pose_matrix(position_m: npt.ArrayLike, rotation: npt.ArrayLike) -> FloatArray:
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(rotation, dtype=float)
    pose[:3, 3] = np.asarray(position_m, dtype=float)
    return pose


def pose_target(side: Side, position_m: FloatArray, rotation: FloatArray) -> IKTarget:
    x, y, z = (float(value) for value in position_m)
    qx, qy, qz, qw = (float(value) for value in Rotation.from_matrix(rotation).as_quat())
    return IKTarget(side, (x, y, z), (qx, qy, qz, qw))


def palm_face_offset_m(kinematics: Kinematics, side: Side) -> float:
    """Distance from the tool frame to the palm's face along the tool's x axis (the palm's normal)."""
    prefix = side_prefix(side)
    boxes = [shape for shape in link_shapes(kinematics.table, f"{prefix}palm") if shape.kind == "box"]
    if not boxes:
        raise MotionError(f"the model's {prefix}palm has no box to find its face on")
    palm = boxes[0]
    face = np.array([palm.xyz_m[0] - palm.size[0] / 2.0, palm.xyz_m[1], palm.xyz_m[2], 1.0])
    return float((kinematics.relative_pose(arm_tool_frame(side), f"{prefix}palm") @ face)[0])


class _PlanThenMove(SkillAction[FloatArray]):
    """Plan in the executor, then follow the planned trajectory; the value is the arm's final joint goal."""

    def __init__(self, description: str, robot: Robot, side: Side, executor: Executor, plan: Callable[[], Any]):
        super().__init__(description)
        self._robot = robot
        self._side = side
        self._planning = WorkerAction(f"plan {description}", executor, plan)
        self._moving: CommandAction[Any] | None = None
        self._goal: FloatArray | None = None
        self._step()

    def _step(self) -> None:
        if self._moving is None:
            status = self._planning.poll()
            if status is SkillStatus.FAILED:
                self._fail(self._planning.reason)
                return
            if status is not SkillStatus.SUCCEEDED:
                return
            trajectory = self._planning.value
            assert isinstance(trajectory, JointTrajectory)
            self._goal = trajectory.positions_rad[-1].copy()
            self._moving = CommandAction(self.description, self._robot.arms[self._side].follow(trajectory))
        status = self._moving.poll()
        self._set_progress(self._moving.progress)
        if status is SkillStatus.SUCCEEDED:
            self._succeed(self._goal)
        elif status is SkillStatus.FAILED:
            self._fail(self._moving.reason)
        elif status is SkillStatus.CANCELLED:
            self.cancel(self._moving.reason)

    def _on_cancel(self) -> None:
        self._planning.cancel(self.reason)
        if self._moving is not None:
            self._moving.cancel(self.reason)


class SequenceAction(SkillAction[Any]):
    """Steps started one after another, each when the previous succeeded; the first failure fails the whole."""

    def __init__(self, description: str, steps: Sequence[Callable[[], SkillAction[Any]]]) -> None:
        super().__init__(description)
        self._steps = list(steps)
        self._index = 0
        self._current: SkillAction[Any] | None = None
        self._step()

    def _step(self) -> None:
        while self._index < len(self._steps):
            if self._current is None:
                self._current = self._steps[self._index]()
            status = self._current.poll()
            self._set_progress((self._index + self._current.progress) / len(self._steps))
            if status is SkillStatus.RUNNING:
                return
            if status is not SkillStatus.SUCCEEDED:
                self._fail(f"{self._current.description}: {self._current.reason or status.value}")
                return
            self._value = self._current.value
            self._index += 1
            self._current = None
        self._succeed(self._value)

    def _on_cancel(self) -> None:
        if self._current is not None:
            self._current.cancel(self.reason)


class MotionSkills:
    """Reach, retract, lift, handover and pointing for both arms of one robot."""

    def __init__(
        self,
        robot: Robot,
        rng: np.random.Generator,
        executor: Executor | None = None,
        config: MotionConfig | None = None,
    ) -> None:
        self.robot = robot
        self.config = config or MotionConfig()
        self.executor = executor or InlineExecutor()
        self.kinematics = Kinematics()
        self.chains: dict[Side, ArmChain] = {side: ArmChain(side) for side in ("right", "left")}
        self.solvers: dict[Side, IKSolver] = {
            side: make_solver(self.config.ik_solver, side, rng) for side in ("right", "left")
        }
        self.tolerance = IKTolerance(self.config.ik_position_m, self.config.ik_orientation_deg)
        self._arm_probes: dict[Side, list[_Probe]] = {side: arm_probes(self.kinematics, side) for side in SIDES}

    # --- the other objects -----------------------------------------------------------------------------------------

    def obstacles(self, exclude: Collection[str] = ()) -> list[Obstacle]:
        """The objects on the table the robot knows of, but those held or named in `exclude` (the target)."""
        return [
            Obstacle.from_state(state)
            for state in self.robot.object_states().values()
            if state.name not in exclude and state.held_by is None and state.on_table
        ]

    def _held_probe(self, side: Side) -> _Probe | None:
        """Spheres along the object the hand holds, as grasped (its axis along the tool's z, palm against it)."""
        try:
            held = self.robot.hands[side].holding()
        except (NicolError, KeyError):
            return None
        state = self.robot.object_states().get(held or "")
        if state is None:
            return None
        size = state.size_m or UNKNOWN_OBJECT_SIZE_M
        half_width = max(size[0], size[1]) / 2.0
        depth = palm_face_offset_m(self.kinematics, side) + half_width + self.config.grasp_clearance_m
        count = max(2, math.ceil(size[2] / half_width) + 1)
        heights = np.linspace(-size[2] / 2.0, size[2] / 2.0, count)
        points = np.column_stack([np.full(count, depth), np.zeros(count), heights, np.ones(count)])
        return _Probe(arm_tool_frame(side), points, np.full(count, half_width), f"held {state.name}")

    def _scene(self, side: Side, exclude: Collection[str] = ()) -> _Scene:
        """What a plan for `side` keeps clear of, read once when it starts."""
        held = self._held_probe(side)
        probes = [*self._arm_probes[side], *([] if held is None else [held])]
        return _Scene(self.obstacles(exclude), probes)

    def check_place(self, item: GraspObject) -> None:
        """Refuse a place whose spot is nearer another object than `place_gap_m`, naming it."""
        xy = (item.base_m[0], item.base_m[1])
        for obstacle in self.obstacles(exclude={item.name}):
            gap = obstacle.footprint_distance_m(xy) - item.half_width_m
            if gap < self.config.place_gap_m:
                raise MotionError(
                    f"placing {item.name} at [{xy[0]:.3f}, {xy[1]:.3f}] would put it {1000 * gap:.0f} mm from "
                    f"{obstacle.name} (at least {1000 * self.config.place_gap_m:.0f} mm)"
                )

    def arm_for(self, goal: GraspObject) -> Side:
        """The arm that can reach the object (the nearer shoulder first); the nearer one when neither can."""
        centre = goal.centre_m
        by_distance = sorted(
            SIDES,
            key=lambda side: float(
                np.linalg.norm(self.kinematics.frame_pose(f"{side_prefix(side)}link2")[:3, 3] - centre)
            ),
        )
        for side in by_distance:
            plan, _ = self._reach_plan(side, goal, None, 0.0)
            try:
                plan()
            except MotionError:
                continue
            return side
        return by_distance[0]

    # --- goals -----------------------------------------------------------------------------------------------------

    def grasp_pose(self, side: Side, item: GraspObject, back_off_m: float = 0.0) -> FloatArray:
        """Tool pose with the palm against the object's side at mid-height, drawn back by `back_off_m`."""
        rotation = GRASP_ROTATION[side]
        depth = palm_face_offset_m(self.kinematics, side) + item.half_width_m + self.config.grasp_clearance_m
        return pose_matrix(item.centre_m - rotation[:, 0] * (depth + back_off_m), rotation)

    # --- the skills ------------------------------------------------------------------------------------------------

    def reach(
        self,
        side: Side,
        goal: GraspObject | npt.ArrayLike,
        approach: npt.ArrayLike | None = None,
        lift_m: float = 0.0,
    ) -> SkillAction[FloatArray]:
        """To a 4x4 tool pose, or to grasp an object: pre-grasp pose, then straight along the approach.

        `approach` is the world direction of the final straight move (default: the palm's normal, onto the goal);
        `lift_m` raises the goal (placing an object just above the table).
        """
        plan, what = self._reach_plan(side, goal, approach, lift_m)
        return _PlanThenMove(f"reach {what} with the {side} hand", self.robot, side, self.executor, plan)

    def check_reach(self, side: Side, goal: GraspObject | npt.ArrayLike) -> SkillAction[JointTrajectory]:
        """Plan a reach without moving: succeeds when the arm can get there, fails saying why it cannot."""
        plan, what = self._reach_plan(side, goal, None, 0.0)
        return WorkerAction(f"check the {side} hand can reach {what}", self.executor, plan)

    def _reach_plan(
        self, side: Side, goal: GraspObject | npt.ArrayLike, approach: npt.ArrayLike | None, lift_m: float
    ) -> tuple[Callable[[], JointTrajectory], str]:
        if isinstance(goal, GraspObject):
            final = self.grasp_pose(side, goal)
            what = goal.name
        else:
            final = np.asarray(goal, dtype=float).copy()
            what = "pose"
        final[2, 3] += lift_m
        direction = final[:3, 0] if approach is None else np.asarray(approach, dtype=float)
        unit = direction / np.linalg.norm(direction)
        pre_grasp = final.copy()
        pre_grasp[:3, 3] -= unit * self.config.pre_grasp_m

        exclude = {goal.name} if isinstance(goal, GraspObject) else set()

        def plan() -> JointTrajectory:
            start = self.robot.arms[side].read_positions()
            scene = self._scene(side, exclude)
            # The pre-grasp pose is a way point: near enough will do, the straight approach is solved exactly.
            at_pre = self._solve(side, pre_grasp, start, "the pre-grasp pose", PRE_GRASP_TOLERANCE)
            line = self._straight(side, at_pre, pre_grasp, final)
            # When the straight joint path dips the hand or hits the body: go up, across above the goal, then down.
            return self._direct_or_detour(
                side,
                [start, at_pre, *line],
                lambda: [start, *self._via_above(side, start, pre_grasp), at_pre, *line],
                scene,
            )

        return plan, what

    def _via_above(self, side: Side, start: FloatArray, pre_grasp: FloatArray) -> list[FloatArray]:
        """Joints that raise the hand by `via_lift_m` where it is, then carry it to above the pre-grasp pose."""
        at_up = self._raised(side, start)
        above = pre_grasp.copy()
        above[2, 3] += self.config.via_lift_m
        return [at_up, self._solve(side, above, at_up, "the pose above the pre-grasp pose")]

    def _raised(self, side: Side, joints: FloatArray) -> FloatArray:
        """Joints that put the hand `via_lift_m` above where `joints` have it, same orientation."""
        up = pose_matrix(*self.chains[side].pose(joints))
        up[2, 3] += self.config.via_lift_m
        return self._solve(side, up, joints, "the lifted pose on the way")

    def _direct_or_detour(
        self, side: Side, direct: Sequence[FloatArray], detour: Callable[[], Sequence[FloatArray]], scene: _Scene
    ) -> JointTrajectory:
        """The direct path when it passes the checks, else the detour; when both fail, the direct path's reason."""
        try:
            return self._trajectory(side, direct, scene)
        except MotionError as blocked:
            try:
                return self._trajectory(side, detour(), scene)
            except MotionError:
                raise blocked from None

    def park(self, side: Side) -> SkillAction[FloatArray]:
        """Back to the park pose, out of the person's way and the eyes' view; up first if the direct path is blocked."""

        def plan() -> JointTrajectory:
            start = self.robot.arms[side].read_positions()
            goal = np.array(self.config.park_rad[side], dtype=float)
            return self._direct_or_detour(
                side, [start, goal], lambda: [start, self._raised(side, start), goal], self._scene(side)
            )

        return _PlanThenMove(f"park the {side} arm", self.robot, side, self.executor, plan)

    def retract(self, side: Side) -> SkillAction[FloatArray]:
        """Draw the hand straight back along its palm's normal, away from what it touched."""
        return self._linear(side, "retract", lambda pose: -pose[:3, 0] * self.config.retract_m)

    def lift(self, side: Side, height_m: float | None = None) -> SkillAction[FloatArray]:
        """Raise the hand straight up, keeping its orientation (an object held stays upright)."""
        height = self.config.lift_m if height_m is None else height_m
        return self._linear(side, "lift", lambda pose: np.array([0.0, 0.0, height]))

    def move_to_handover_pose(self, side: Side, person_hand_m: npt.ArrayLike | None = None) -> SkillAction[FloatArray]:
        """Offer what the hand holds: toward the person's hand when seen (kept on the robot's side of the table)."""
        if person_hand_m is None:
            position = np.array(self.config.handover_xyz_m[side])
        else:
            seen = np.asarray(person_hand_m, dtype=float)
            short_of_the_hand = seen - np.array([HANDOVER_GAP_M, 0.0, 0.0])
            position = np.clip(short_of_the_hand, *HANDOVER_BOX_M[side])

        def plan() -> JointTrajectory:
            start = self.robot.arms[side].read_positions()
            _, rotation = self.chains[side].pose(start)
            joints = self._solve(side, pose_matrix(position, rotation), start, "the handover pose")
            return self._direct_or_detour(
                side, [start, joints], lambda: [start, self._raised(side, start), joints], self._scene(side)
            )

        return _PlanThenMove(f"offer with the {side} hand", self.robot, side, self.executor, plan)

    def point_at(self, target_m: npt.ArrayLike, side: Side | None = None) -> SkillAction[FloatArray]:
        """Point the fingers at a world point, the hand `pointing_reach_m` out from the shoulder toward it."""
        target = np.asarray(target_m, dtype=float)
        arm: Side = side or ("right" if target[1] <= 0.0 else "left")
        shoulder = self.kinematics.frame_pose(f"{side_prefix(arm)}link2")[:3, 3]
        direction = target - shoulder
        if np.linalg.norm(direction) < 1e-6:
            raise MotionError("point_at: the target is at the shoulder")
        direction /= np.linalg.norm(direction)
        fingers = -direction  # the tool's y axis runs against the fingers
        thumb_side = np.cross(fingers, [0.0, 0.0, 1.0])
        if np.linalg.norm(thumb_side) < 1e-6:
            thumb_side = np.array([1.0, 0.0, 0.0])
        normal = np.cross(fingers, thumb_side / np.linalg.norm(thumb_side))
        rotation = np.column_stack([normal, fingers, np.cross(normal, fingers)])
        position = shoulder + direction * self.config.pointing_reach_m
        position[2] = max(position[2], TABLE_TOP_Z_M + POINTING_MIN_HEIGHT_M)

        def plan() -> JointTrajectory:
            start = self.robot.arms[arm].read_positions()
            joints = self._solve(arm, pose_matrix(position, rotation), start, "the pointing pose", POINTING_TOLERANCE)
            return self._trajectory(arm, [start, joints], self._scene(arm))

        return _PlanThenMove(f"point with the {arm} hand", self.robot, arm, self.executor, plan)

    # --- planning --------------------------------------------------------------------------------------------------

    def _linear(self, side: Side, what: str, offset: Callable[[FloatArray], FloatArray]) -> SkillAction[FloatArray]:
        def plan() -> JointTrajectory:
            start = self.robot.arms[side].read_positions()
            here = pose_matrix(*self.chains[side].pose(start))
            there = here.copy()
            there[:3, 3] += offset(here)
            return self._trajectory(side, [start, *self._straight(side, start, here, there)], self._scene(side))

        return _PlanThenMove(f"{what} the {side} hand", self.robot, side, self.executor, plan)

    def _solve(
        self, side: Side, pose: FloatArray, seed: FloatArray, what: str, tolerance: IKTolerance | None = None
    ) -> FloatArray:
        target = pose_target(side, pose[:3, 3], pose[:3, :3])
        result = self.solvers[side].solve(target, seed, self.config.ik_budget_s, tolerance or self.tolerance)
        if result.joints_rad is None or not result.reached:
            raise MotionError(
                f"no IK solution for {what} of the {side} hand ({result.solver}: closest "
                f"{result.position_error_m * 1000:.1f} mm, {result.orientation_error_deg:.1f} deg off)"
            )
        return result.joints_rad

    def _straight(self, side: Side, start: FloatArray, here: FloatArray, there: FloatArray) -> list[FloatArray]:
        """Joint waypoints moving the tool on the line from `here` to `there`, each solved from the previous."""
        chain = self.chains[side]
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.array([here[:3, :3], there[:3, :3]])))
        waypoints = []
        joints = start
        count = self.config.approach_waypoints
        for step in range(1, count + 1):
            share = step / count
            position = here[:3, 3] + share * (there[:3, 3] - here[:3, 3])
            target = pose_target(side, position, slerp([share]).as_matrix()[0])
            joints, errors, _ = refine_dls(chain, Goal(chain, target), joints, self.tolerance, STRAIGHT_ITERATIONS)
            if not Goal(chain, target).meets(*errors, self.tolerance):
                raise MotionError(
                    f"the {side} hand cannot follow the straight line ({errors[0] * 1000:.1f} mm off at "
                    f"{share:.0%} of the way)"
                )
            waypoints.append(joints)
        return waypoints

    def _trajectory(self, side: Side, waypoints: Sequence[FloatArray], scene: _Scene | None = None) -> JointTrajectory:
        """Check the path through the waypoints (clear of `scene`, default all the objects) and time it."""
        scene = self._scene(side) if scene is None else scene
        other: Side = "left" if side == "right" else "right"
        other_joints = self.robot.arms[other].read_positions()
        self.kinematics.set_joints(dict(zip(arm_joint_names(other), other_joints, strict=True)))
        self.kinematics.set_joints(dict(zip(arm_joint_names(side), waypoints[0], strict=True)))
        # An object the hand starts nearer than the clearance (the one it just let go) may only be left behind.
        at_start = self._clearances_m(scene)[0]
        allowed = np.minimum(self.config.object_clearance_m, at_start - CLOSER_TOLERANCE_M)
        times, positions = [], []
        elapsed = 0.0
        for previous, current in itertools.pairwise(waypoints):
            self._check_segment(side, previous, current, scene, allowed)
            change = float(np.max(np.abs(current - previous)))
            elapsed += max(change / self.config.speed_rad_s, 0.05)
            times.append(elapsed)
            positions.append(current)
        return JointTrajectory(np.array(times), np.array(positions))

    def _clearances_m(self, scene: _Scene) -> tuple[FloatArray, list[str]]:
        """Per obstacle: the least gap between the probe spheres (posed as the model is now) and it, and the frame."""
        if not scene.obstacles:
            return np.zeros(0), []
        centres = np.concatenate(
            [(self.kinematics.frame_pose(probe.frame) @ probe.points.T).T[:, :3] for probe in scene.probes]
        )
        radii = np.concatenate([probe.radii_m for probe in scene.probes])
        frames = [probe.label for probe in scene.probes for _ in probe.radii_m]
        gaps, nearest = [], []
        for obstacle in scene.obstacles:
            distances = obstacle.distances_m(centres) - radii
            index = int(np.argmin(distances))
            gaps.append(float(distances[index]))
            nearest.append(frames[index])
        return np.array(gaps), nearest

    def _check_segment(
        self,
        side: Side,
        start: FloatArray,
        end: FloatArray,
        scene: _Scene,
        allowed_m: FloatArray,
    ) -> None:
        """Each joint step of the segment: hand above the table, clear of `scene` by `allowed_m`, no self-collision."""
        steps = max(1, math.ceil(float(np.max(np.abs(end - start))) / self.config.check_step_rad))
        names = arm_joint_names(side)
        prefix = side_prefix(side)
        for step in range(1, steps + 1):
            joints = start + (end - start) * (step / steps)
            self.kinematics.set_joints(dict(zip(names, joints, strict=True)))
            for frame in HAND_CHECK_FRAMES:
                z = float(self.kinematics.frame_pose(prefix + frame)[2, 3])
                if z < TABLE_TOP_Z_M + self.config.table_clearance_m:
                    raise MotionError(
                        f"the {side} hand's {prefix + frame} would come within {1000 * (z - TABLE_TOP_Z_M):.0f} mm "
                        f"of the table top (clearance {1000 * self.config.table_clearance_m:.0f} mm)"
                    )
            gaps, frames = self._clearances_m(scene)
            for obstacle, gap, frame, allowed in zip(scene.obstacles, gaps, frames, allowed_m, strict=True):
                if gap < allowed:
                    raise MotionError(
                        f"the {side} arm's {frame} would come within {1000 * gap:.0f} mm of {obstacle.name} "
                        f"(clearance {1000 * self.config.object_clearance_m:.0f} mm)"
                    )
            hits = self.kinematics.self_collisions()
            if hits:
                hit = hits[0]
                raise MotionError(f"the {side} arm would collide: {hit.link_a} with {hit.link_b}")
