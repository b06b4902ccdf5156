"""The path planner under the motion skills: IK goals, straight lines, and every path checked before it moves.

A plan is a joint trajectory through checked waypoints:
- IK for a goal (GAIKPy by default, any registered solver), seeded with where the arm is;
- a straight line in task space solved waypoint by waypoint, warm-started from the previous one (GAIKPy's compiled
  damped least squares on the arm chain, so the hand really moves on the line and the joints move continuously);
- every waypoint and the joint-space interpolation between them, at `check_step_rad`, checked against the model:
  no self-collision (the table and scaffold are links of the model, so an arm through the table counts) and the
  hand's frames above the table top by `table_clearance_m`; the forearm, hand and any held object (spheres
  covering their links' collision shapes, from FK) kept `object_clearance_m` (or, on the slow straight lines near
  the target, the smaller `approach_clearance_m` a caller asks for) clear of every other object the robot knows of
  (`Robot.object_states()`, read when the plan starts; a backend that knows none leaves only the target known);
- a grasp's final pose also sweeps the fingers from open to closed (`check_closing`): a neighbour the closing
  fingers would touch refuses the grasp, naming it;
- times from the speed: each segment takes as long as its largest joint change needs at `speed_rad_s` (the arm's
  own cap still applies in the hardware layer).
A plan that fails any check raises `MotionError` with the reason; nothing moves.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.spatial.transform import Rotation, Slerp

from nicol.config.errors import NicolError
from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import ObjectState, Robot
from nicol.hardware.model.geometry import link_shapes
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import SIDES, Side, arm_joint_names, arm_tool_frame, hand_dof_joints, side_prefix
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.safety import JointTrajectory
from nicol.skills.ik.base import STRICT, IKSolver, IKTarget, IKTolerance, StepClock, WallClock, make_solver
from nicol.skills.ik.chain import ArmChain, Goal
from nicol.skills.ik.dls import refine_dls

PRE_GRASP_TOLERANCE = IKTolerance(0.010, 5.0)  # [m], [deg]
HAND_CHECK_FRAMES = ("palm", "tool0", "Itip", "Mtip", "Rtip", "Ltip", "Ttip")
STRAIGHT_ITERATIONS = 200  # damped least-squares steps for one waypoint of a straight line (a few are used)
# The links whose swept volume is checked against the objects on the table (suffixes after the side's prefix).
SWEPT_LINKS = (
    "link3",
    "link4",
    "link5",
    "link6",
    "forearm",
    "palm",
    *(f"{finger}{part}" for finger in "IMRLT" for part in ("proximal", "middle", "tip")),
)
# The probe spheres cover each link's collision shape (the physics' own) and overstate its sides by at most this
# much: a cylinder's (the ends by its radius), a box's faces (its edges by a little more).
PROBE_EXCESS_M = 0.001
BOX_PROBE_EXCESS_M = 0.002
# An object whose shape the backend does not tell is taken as the paper's grasp object (diameter, diameter, height).
UNKNOWN_OBJECT_SIZE_M = (0.06, 0.06, 0.14)
# A probe point that starts nearer an object than the clearance (the hand that just let go) may not get nearer.
CLOSER_TOLERANCE_M = 0.002
# The closing sweep of the fingers: each phalanx joint bends up to this much when the hand closes fully (the RH8D's
# tendons spread a DoF's travel evenly over its three joints), the thumb's abduction swings this far across the palm.
CLOSED_PHALANX_BEND_RAD = math.pi / 3.0
CLOSED_THUMB_ABDUCTION_RAD = 0.3 * math.pi
CLOSING_SWEEP_STEPS = 4  # poses of the closing fingers checked, from a quarter closed to fully closed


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


class UnreachableError(MotionError):
    """No IK solution puts the hand at a pose: the pose is out of the arm's reach (or the solver's time ran out)."""


class TransitBlockedError(MotionError):
    """The way to a pre-grasp pose is blocked, though the pose and the lines from it pass: `go_round` searches a
    way round the objects there and gives the whole plan (MotionError when there is none)."""

    def __init__(self, reason: str, go_round: Callable[[], JointTrajectory]) -> None:
        super().__init__(reason)
        self.go_round = go_round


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
    approach_clearance_m: float = Field(
        0.005,
        ge=0,
        le=0.2,
        description="the clearance kept instead near the target, on the slow straight motions only: the final "
        "approach from the settled pre-grasp pose, the fingers' closing sweep, the lift and the retract; the sim "
        "arm tracks those lines within 0.3 mm (the transit keeps `object_clearance_m`) [m]",
    )
    pre_grasp_settle_s: float = Field(
        0.4,
        ge=0,
        le=5.0,
        description="the hand rests this long at the pre-grasp pose, so the straight approach starts on its line "
        "(arriving on the move, the sim arm cuts the corner there by up to 7 mm) [s]",
    )
    place_gap_m: float = Field(0.01, ge=0, le=0.2, description="least gap between a placed object and another [m]")
    pointing_reach_m: float = Field(0.45, gt=0.1, le=0.8, description="hand distance from the shoulder when pointing")
    ik_solver: str = Field("gaikpy", description="IK solver for goals")
    ik_budget_s: float = Field(1.0, gt=0, description="time per IK solve [s]")
    heading_ik_budget_s: float = Field(
        0.25, gt=0, description="time for the pre-grasp IK of each approach heading after the first [s]"
    )
    ik_step_s: float | None = Field(
        0.001,
        gt=0,
        description="each IK search step (a GAIKPy generation, about 0.7-1 ms on one core) counts as this much of "
        "`ik_budget_s` and `heading_ik_budget_s`, whatever the machine's speed or load, so the same seed plans the "
        "same everywhere; null: the budgets are wall-clock time [s]",
    )
    ik_position_m: float = Field(STRICT.position_m, gt=0, description="IK position tolerance for motion goals [m]")
    ik_orientation_deg: float = Field(
        STRICT.orientation_deg, gt=0, description="IK orientation tolerance for motion goals [deg]"
    )
    from_above_back_m: float = Field(
        0.01,
        ge=0,
        le=0.3,
        description="a grasp whose straight-in approaches are all blocked comes down from `pre_grasp_m` (or clear "
        "over the objects near) above a point this far back from the grasp pose, then straight in (the arm then "
        "never stands where a neighbour behind the hand is) [m]",
    )
    pre_grasp_fallback_m: float = Field(
        0.05,
        ge=0,
        le=0.3,
        description="a shorter pre-grasp distance, tried when no approach at `pre_grasp_m` passes (an object at "
        "the edge of reach, a neighbour where the arm would stand); none when not shorter than it [m]",
    )
    ik_branches: int = Field(
        3,
        ge=0,
        le=20,
        description="when no approach passes from the pre-grasp IK solution nearest where the arm is, this many "
        "more solutions, seeded at random, are tried per approach (another elbow position may clear a neighbour)",
    )
    transit_search_nodes: int = Field(
        600,
        ge=0,
        le=20000,
        description="when the way to a pose is blocked both directly and up and over (to park, to the handover "
        "pose, to a pre-grasp pose), a search in joint space round the objects (RRT-Connect) grows this many joint "
        "positions at most; a reach searches so for the first `transit_search_tries` approaches blocked only on the "
        "way there, once no approach passes without; 0: no search",
    )
    transit_search_tries: int = Field(3, ge=0, le=20, description="approaches searched round as above")
    transit_step_rad: float = Field(
        0.3, gt=0, le=1.0, description="the search's step: the largest joint change between two of its positions"
    )
    transit_shortcuts: int = Field(
        80, ge=0, le=2000, description="tries to shorten a found way (two of its positions joined where clear)"
    )
    park_rad: dict[Side, tuple[float, ...]] = Field(
        default_factory=lambda: dict(PARK_RAD), description="joint values `park` returns an arm to [rad]"
    )
    handover_xyz_m: dict[Side, tuple[float, float, float]] = Field(
        default_factory=lambda: dict(DEFAULT_HANDOVER_XYZ_M),
        description="where a hand offers an object when no person is seen [m, world]",
    )

    @model_validator(mode="after")
    def _near_clearance_not_larger(self) -> MotionConfig:
        """The clearance near the target relaxes the transit's; a larger one would be a mistake, said at once."""
        if self.approach_clearance_m > self.object_clearance_m:
            raise ValueError(
                f"approach_clearance_m ({self.approach_clearance_m} m) must not exceed object_clearance_m "
                f"({self.object_clearance_m} m)"
            )
        return self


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
    """Spheres covering one link primitive, none reaching more than about `PROBE_EXCESS_M` past its sides.

    A cylinder: spheres along its axis, each wide enough to cover the slice of the cylinder up to halfway to the
    next (so the cover has no waist between them); only its flat ends are overstated, by a sphere's radius. A box:
    spheres over a grid of its two larger faces' middle, each covering its cell through the box's thickness.
    """
    rotation = Rotation.from_euler("xyz", shape.rpy_rad).as_matrix()
    if shape.kind == "cylinder":
        radius, length = shape.size
        spacing = 2.0 * math.sqrt((radius + PROBE_EXCESS_M) ** 2 - radius**2)
        count = max(2, math.ceil(length / min(spacing, radius)) + 1)
        local = np.stack([np.zeros(count), np.zeros(count), np.linspace(-length / 2, length / 2, count)], -1)
        radii = np.full(count, math.hypot(radius, length / (count - 1) / 2.0))
    elif shape.kind == "box":
        half = np.asarray(shape.size) / 2.0
        thin = int(np.argmin(half))
        wide = [axis for axis in range(3) if axis != thin]
        cell_reach = math.sqrt((half[thin] + BOX_PROBE_EXCESS_M) ** 2 - half[thin] ** 2)
        cells = max(1, math.ceil(float(np.hypot(half[wide[0]], half[wide[1]])) / cell_reach))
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


def _obstacles(states: dict[str, ObjectState], exclude: Collection[str]) -> list[Obstacle]:
    """Of the objects' states, those standing on the table, neither held nor named in `exclude`."""
    return [
        Obstacle.from_state(state)
        for state in states.values()
        if state.name not in exclude and state.held_by is None and state.on_table
    ]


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


def clearance_refusal(side: Side, part: str, obstacle: str, gap_m: float, allowed_m: float) -> MotionError:
    """The refusal of a path too near an object: what would come how near, and the clearance allowed there."""
    return MotionError(
        f"the {side} arm's {part} would come within {1000 * gap_m:.0f} mm of {obstacle} "
        f"(clearance allowed {1000 * allowed_m:.0f} mm)"
    )


def _budget_clock(step_s: float | None) -> WallClock:
    """The clock an IK budget runs on: counted steps (`MotionConfig.ik_step_s`), or the wall clock when None."""
    return time.perf_counter if step_s is None else StepClock(step_s)


class PathPlanner:
    """IK, straight lines and checked, timed joint paths for both arms of one robot (runs in the executor)."""

    def __init__(self, robot: Robot, rng: np.random.Generator, config: MotionConfig) -> None:
        self.robot = robot
        self.config = config
        self.rng = rng  # also draws the seeds of the IK's other branches (`MotionConfig.ik_branches`)
        self.kinematics = Kinematics()
        self.chains: dict[Side, ArmChain] = {side: ArmChain(side) for side in SIDES}
        self.solvers: dict[Side, IKSolver] = {
            side: make_solver(config.ik_solver, side, rng, _budget_clock(config.ik_step_s)) for side in SIDES
        }
        self.tolerance = IKTolerance(config.ik_position_m, config.ik_orientation_deg)
        self._arm_probes: dict[Side, list[_Probe]] = {side: arm_probes(self.kinematics, side) for side in SIDES}

    # --- the other objects -----------------------------------------------------------------------------------------

    def obstacles(self, exclude: Collection[str] = ()) -> list[Obstacle]:
        """The objects on the table the robot knows of, but those held or named in `exclude` (the target)."""
        return _obstacles(self.robot.object_states(), exclude)

    def _held_probe(self, side: Side, states: dict[str, ObjectState]) -> _Probe | None:
        """Spheres along the object the hand holds, where it sits in the hand (its axis along the tool's z).

        Its place in the tool frame comes from where the backend says it is and the tool's pose now (it moves with
        the hand), so any grasp is covered: a box taken square to a face or across an edge, a cylinder off-centre.
        Each sphere spans the object's whole footprint (a box's corners included) over its slice of the height.
        """
        try:
            held = self.robot.hands[side].holding()
        except (NicolError, KeyError):
            return None
        state = states.get(held or "")
        if state is None:
            return None
        size = state.size_m or UNKNOWN_OBJECT_SIZE_M
        position, rotation = self.chains[side].pose(self.robot.arms[side].read_positions())
        centre = rotation.T @ (np.asarray(state.position_m, dtype=float) - position)
        across = math.hypot(size[0], size[1]) if state.shape == "box" else max(size[0], size[1])
        radius = across / 2.0
        count = max(2, math.ceil(2.0 * size[2] / radius) + 1)  # spaced at most half a radius
        heights = np.linspace(-size[2] / 2.0, size[2] / 2.0, count)
        points = np.column_stack([np.tile(centre[:2], (count, 1)), centre[2] + heights, np.ones(count)])
        radii = np.full(count, math.hypot(radius, size[2] / (count - 1) / 2.0))
        return _Probe(arm_tool_frame(side), points, radii, f"held {state.name}")

    def scene(self, side: Side, exclude: Collection[str] = ()) -> _Scene:
        """What a plan for `side` keeps clear of, read once when it starts."""
        states = self.robot.object_states()
        held = self._held_probe(side, states)
        probes = [*self._arm_probes[side], *([] if held is None else [held])]
        return _Scene(_obstacles(states, exclude), probes)

    # --- goals and lines -------------------------------------------------------------------------------------------

    def solve(
        self,
        side: Side,
        pose: FloatArray,
        seed: FloatArray,
        what: str,
        tolerance: IKTolerance | None = None,
        budget_s: float | None = None,
    ) -> FloatArray:
        """Arm joints that put the tool at `pose`, from `seed`; raises naming `what` and how near it came."""
        target = pose_target(side, pose[:3, 3], pose[:3, :3])
        budget = self.config.ik_budget_s if budget_s is None else budget_s
        result = self.solvers[side].solve(target, seed, budget, tolerance or self.tolerance)
        if result.out_of_reach is not None:
            raise UnreachableError(f"no IK solution for {what} of the {side} hand: {result.out_of_reach}")
        if result.joints_rad is None or not result.reached:
            raise UnreachableError(
                f"no IK solution for {what} of the {side} hand ({result.solver}: closest "
                f"{result.position_error_m * 1000:.1f} mm, {result.orientation_error_deg:.1f} deg off)"
            )
        return result.joints_rad

    def straight(self, side: Side, start: FloatArray, here: FloatArray, there: FloatArray) -> list[FloatArray]:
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

    def raised(self, side: Side, joints: FloatArray) -> FloatArray:
        """Joints that put the hand `via_lift_m` above where `joints` have it, same orientation."""
        up = pose_matrix(*self.chains[side].pose(joints))
        up[2, 3] += self.config.via_lift_m
        return self.solve(side, up, joints, "the lifted pose on the way")

    def via_above(self, side: Side, start: FloatArray, pre_grasp: FloatArray) -> list[FloatArray]:
        """Joints that raise the hand by `via_lift_m` where it is, then carry it to above the pre-grasp pose."""
        at_up = self.raised(side, start)
        above = pre_grasp.copy()
        above[2, 3] += self.config.via_lift_m
        return [at_up, self.solve(side, above, at_up, "the pose above the pre-grasp pose")]

    # --- checked paths ---------------------------------------------------------------------------------------------

    def direct_or_detour(
        self,
        side: Side,
        direct: Sequence[FloatArray],
        detour: Callable[[], Sequence[FloatArray]],
        scene: _Scene,
        search: bool = True,
    ) -> JointTrajectory:
        """The direct path when it passes the checks, else the detour, else (with `search`) a way round the objects
        from its start to its end (`search_transit`); when all fail, the direct path's reason."""
        try:
            return self.trajectory(side, direct, scene)
        except MotionError as blocked:
            try:
                return self.trajectory(side, detour(), scene)
            except MotionError:
                if not search:
                    raise blocked from None
            try:
                return self.way_round(side, direct[0], direct[-1], scene)
            except MotionError:
                raise blocked from None

    def way_round(self, side: Side, start: FloatArray, goal: FloatArray, scene: _Scene) -> JointTrajectory:
        """The checked, timed path of `search_transit`'s way from `start` to `goal`."""
        return self.trajectory(side, self.search_transit(side, start, goal, scene), scene)

    def search_transit(self, side: Side, start: FloatArray, goal: FloatArray, scene: _Scene) -> list[FloatArray]:
        """Joint waypoints from `start` to `goal` round the objects, for a way the direct path and the detour over
        the top both block (a neighbour under the forearm's sweep, an arm that starts beside an object).

        RRT-Connect (Kuffner and LaValle, 2000) in the arm's joint space: two trees, from each end, grow by at
        most `transit_step_rad` towards joints drawn from the planner's generator, each edge checked as a path is
        (`check_segment`, at the clearance `trajectory` will keep), until they join or hold `transit_search_nodes`
        positions; the way found is then shortened by joining two of its positions where clear. The generator is
        the seeded one, the budget a count, so the same seed finds the same way. Raises MotionError when none.
        """
        chain = self.chains[side]
        lower, upper = chain.lower_rad, chain.upper_rad
        self._pose_other_arm(side)
        self.kinematics.set_joints(dict(zip(arm_joint_names(side), start, strict=True)))
        allowed = self._allowed_m(scene, self.config.object_clearance_m)
        self.check_segment(side, goal, goal, scene, allowed)  # a goal among the objects: no way there to search for
        step_rad = self.config.transit_step_rad

        def clear(a: FloatArray, b: FloatArray) -> bool:
            try:
                self.check_segment(side, a, b, scene, allowed)
            except MotionError:
                return False
            return True

        def steer(nodes: list[FloatArray], target: FloatArray) -> tuple[int, FloatArray]:
            """The tree's node nearest `target` and one step from it towards `target`."""
            nearest = int(np.argmin(np.max(np.abs(np.asarray(nodes) - target), axis=1)))
            offset = target - nodes[nearest]
            reach = float(np.max(np.abs(offset)))
            return nearest, target.copy() if reach <= step_rad else nodes[nearest] + offset * (step_rad / reach)

        trees: tuple[list[FloatArray], list[FloatArray]] = ([start.copy()], [goal.copy()])
        parents: tuple[list[int], list[int]] = ([-1], [-1])
        joined: tuple[int, int] | None = None
        grow = 0  # the tree that grows towards the sample; the other then tries to join it
        while joined is None and len(trees[0]) + len(trees[1]) < self.config.transit_search_nodes:
            sample = self.rng.uniform(lower, upper)
            nearest, new = steer(trees[grow], sample)
            if clear(trees[grow][nearest], new):
                trees[grow].append(new)
                parents[grow].append(nearest)
                other = 1 - grow
                while len(trees[0]) + len(trees[1]) < self.config.transit_search_nodes:
                    near, towards = steer(trees[other], new)
                    if not clear(trees[other][near], towards):
                        break
                    trees[other].append(towards)
                    parents[other].append(near)
                    if np.array_equal(towards, new):
                        joined = (len(trees[0]) - 1, len(trees[1]) - 1)
                        break
            grow = 1 - grow
        if joined is None:
            raise MotionError(
                f"no way round the objects for the {side} arm within {self.config.transit_search_nodes} searched "
                "joint positions"
            )

        def branch(tree: int, index: int) -> list[FloatArray]:
            nodes = []
            while index >= 0:
                nodes.append(trees[tree][index])
                index = parents[tree][index]
            return nodes

        way = branch(0, joined[0])[::-1] + branch(1, joined[1])[1:]
        for _ in range(self.config.transit_shortcuts):
            if len(way) < 3:
                break
            first, last = sorted(int(index) for index in self.rng.choice(len(way), size=2, replace=False))
            if last - first > 1 and clear(way[first], way[last]):
                way = way[: first + 1] + way[last:]
        return way

    def _pose_other_arm(self, side: Side) -> None:
        other: Side = "left" if side == "right" else "right"
        other_joints = self.robot.arms[other].read_positions()
        self.kinematics.set_joints(dict(zip(arm_joint_names(other), other_joints, strict=True)))

    def _allowed_m(self, scene: _Scene, clearance_m: float) -> FloatArray:
        """Per obstacle, the clearance a path must keep: `clearance_m`, less where the hand starts nearer."""
        # An object the hand starts nearer than the clearance (the one it just let go) may only be left behind.
        at_start = self.clearances_m(scene)[0]
        return np.minimum(clearance_m, at_start - CLOSER_TOLERANCE_M)

    def trajectory(
        self,
        side: Side,
        waypoints: Sequence[FloatArray],
        scene: _Scene | None = None,
        clearance_m: float | None = None,
    ) -> JointTrajectory:
        """Check the path through the waypoints (clear of `scene`, default all the objects) and time it.

        `clearance_m` (default `object_clearance_m`) is how far from the objects the path keeps.
        """
        scene = self.scene(side) if scene is None else scene
        self._pose_other_arm(side)
        self.kinematics.set_joints(dict(zip(arm_joint_names(side), waypoints[0], strict=True)))
        allowed = self._allowed_m(scene, self.config.object_clearance_m if clearance_m is None else clearance_m)
        times, positions = [], []
        elapsed = 0.0
        for previous, current in itertools.pairwise(waypoints):
            self.check_segment(side, previous, current, scene, allowed)
            change = float(np.max(np.abs(current - previous)))
            elapsed += max(change / self.config.speed_rad_s, 0.05)
            times.append(elapsed)
            positions.append(current)
        return JointTrajectory(np.array(times), np.array(positions))

    def clearances_m(self, scene: _Scene) -> tuple[FloatArray, list[str]]:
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

    def _check_clear(self, side: Side, scene: _Scene, allowed_m: FloatArray, while_: str = "") -> None:
        gaps, frames = self.clearances_m(scene)
        for obstacle, gap, frame, allowed in zip(scene.obstacles, gaps, frames, allowed_m, strict=True):
            if gap < allowed:
                raise clearance_refusal(side, frame + while_, obstacle.name, gap, float(allowed))

    def check_segment(
        self, side: Side, start: FloatArray, end: FloatArray, scene: _Scene, allowed_m: FloatArray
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
            self._check_clear(side, scene, allowed_m)
            hits = self.kinematics.self_collisions()
            if hits:
                hit = hits[0]
                raise MotionError(f"the {side} arm would collide: {hit.link_a} with {hit.link_b}")

    def check_closing(self, side: Side, joints: FloatArray, scene: _Scene, clearance_m: float | None = None) -> None:
        """The fingers closing at `joints` (open to fully closed) keep clear of `scene`, else refuse naming it.

        The target is not in `scene`: the fingers stop on it. Checked at `clearance_m` (default
        `object_clearance_m`), less where the open hand already is nearer.
        """
        self._pose_other_arm(side)
        self.kinematics.set_joints(dict(zip(arm_joint_names(side), joints, strict=True)))
        clearance = self.config.object_clearance_m if clearance_m is None else clearance_m
        allowed = np.minimum(clearance, self._allowed_m(scene, clearance) + CLOSER_TOLERANCE_M)
        dof_joints = hand_dof_joints(side)
        try:
            for step in range(1, CLOSING_SWEEP_STEPS + 1):
                share = step / CLOSING_SWEEP_STEPS
                bends = {
                    joint: share * (CLOSED_THUMB_ABDUCTION_RAD if dof == "thumb_abduction" else CLOSED_PHALANX_BEND_RAD)
                    for dof, names in dof_joints.items()
                    for joint in names
                }
                self.kinematics.set_joints(bends)
                self._check_clear(side, scene, allowed, f" ({share:.0%} closed)")
        finally:
            self.kinematics.set_joints({joint: 0.0 for names in dof_joints.values() for joint in names})
