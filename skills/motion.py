"""Arm motion skills: reach a pose or an object, retract, lift, park, go to a handover pose, point at something.

Each skill plans first and then moves. Planning (slow: IK and path checks, `nicol.skills.paths`) runs in the
injected executor, so a real robot's tick stays short and a simulated run stays deterministic (the inline
executor). A reach to an object tries the approach headings of `nicol.skills.grasp_poses` (the arm's natural one
first, others turned about the vertical), those whose corridor is clear of the other objects first; each goes to a
pre-grasp pose drawn back along the palm's normal, then straight onto the object; its final pose must leave room
for the fingers to close and for the lift after the grasp. When no heading passes, the same headings come down
from above beside the object and then straight in, then at a shorter pre-grasp distance, then from other IK
solutions (`MotionSkills._approaches`). An object too low for the side grasp is grasped from above: the palm on
its top, the hand coming straight down onto it from `pre_grasp_m` above (no way down beside it). The way to the
pre-grasp pose keeps `object_clearance_m` from every object; the straight lines from rest near the target keep
`approach_clearance_m`. The first way whose whole plan passes the checks is taken (`MotionSkills.last_approach`
says which; the run's record gives it); when none does, the reach fails with the reason of the first tried. A plan
that fails any check fails the skill; nothing moves.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Collection
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from nicol.config.errors import NicolError
from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import Robot
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import SIDES, Side, side_prefix
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.safety import JointTrajectory
from nicol.skills.action import InlineExecutor, SkillAction, WorkerAction
from nicol.skills.combinators import PlanThenMove, SequenceAction
from nicol.skills.grasp_poses import DEFAULT_HEADING_RAD, GraspObject, approach_headings, grasp_rotation
from nicol.skills.ik.base import IKSolver, IKTolerance
from nicol.skills.ik.chain import ArmChain
from nicol.skills.paths import (
    PRE_GRASP_TOLERANCE,
    MotionConfig,
    MotionError,
    Obstacle,
    PathPlanner,
    TransitBlockedError,
    UnreachableError,
    _Scene,
    palm_face_offset_m,
    pose_matrix,
)

__all__ = [
    "PRE_GRASP_TOLERANCE",
    "GraspObject",
    "MotionConfig",
    "MotionError",
    "MotionSkills",
    "Obstacle",
    "SequenceAction",
    "pose_matrix",
]


# A handover toward a seen hand stops this far short of it along x, inside this box (robot's side of the table),
# on the half of the arm in use: an arm does not offer across the body.
HANDOVER_GAP_M = 0.15
HANDOVER_BOX_M: dict[Side, tuple[FloatArray, FloatArray]] = {
    "right": (np.array([0.45, -0.6, 0.95]), np.array([0.75, -0.2, 1.25])),
    "left": (np.array([0.45, 0.2, 0.95]), np.array([0.75, 0.6, 1.25])),
}
POINTING_MIN_HEIGHT_M = 0.15  # a pointing hand stays this far above the table top
POINTING_TOLERANCE = IKTolerance(0.02, 8.0)  # pointing needs the direction, not millimetres
# The corridor an approach heading needs clear, for ranking the headings before planning: the hand's width about
# the line it comes in on (from the pre-grasp pose to the object), and the fingers' reach past the object.
CORRIDOR_HALF_WIDTH_M = 0.035
FINGER_REACH_M = 0.10
CORRIDOR_POINTS = 8
# From above, the tool stands this far along the fingers past the top's middle: the object sits nearer the wrist,
# whose flexion joint then carries its weight (at the top's middle the sim's wrist sagged past its 10 mrad arrival
# tolerance with a 0.12 kg object on some put-backs), and the fingertips curl further over its far edge.
TOP_GRASP_FORWARD_M = 0.01
TOP_GRASP_HAND_BACK_M = 0.12  # from above: the palm and wrist reach this far back from the tool along the fingers
# A grasp coming down from above starts over the objects within this distance of its line down (footprint), the
# hand's lowest part (the palm's edge, half its width below the tool frame, and a margin) clear over their tops.
NEAR_DESCENT_M = 0.15
HAND_BELOW_TOOL_M = 0.06
# A kept plan still holds when, since it was made, no joint moved further than this (about 2 mm at the hand) and no
# object further than that: the hand opening before a reach stirs the sim arm by up to 2 mrad, a just placed object
# settles by up to 0.5 mm, and the plan keeps 5 mm (near the target) to 15 mm (on the way) from the objects.
KEPT_PLAN_JOINT_RAD = 3e-3
KEPT_PLAN_OBJECT_M = 1e-3


@dataclass(frozen=True)
class _PlanStart:
    """What a plan was made for and from: its goal, both arms' joints, the objects where they stood, the held one."""

    goal: Any
    joints_rad: FloatArray
    objects: tuple[tuple[str, str | None, bool], ...]  # name, held by, on the table
    object_positions_m: FloatArray
    held: str | None

    def still_holds_for(self, now: _PlanStart) -> bool:
        """The same goal, held object and objects, none of them nor the joints moved by more than a stir."""
        return (
            self.goal == now.goal
            and self.held == now.held
            and self.objects == now.objects
            and bool(np.all(np.abs(self.joints_rad - now.joints_rad) <= KEPT_PLAN_JOINT_RAD))
            and bool(np.all(np.abs(self.object_positions_m - now.object_positions_m) <= KEPT_PLAN_OBJECT_M))
        )


@dataclass(frozen=True)
class GraspApproach:
    """The way a reach to an object took (for the run's record): the grasp, its heading and how the hand came in."""

    object: str
    from_above: bool  # the palm on the object's top (a low object), else against its side
    heading_rad: float  # the palm normal's yaw (from above: the side grasp's whose fingers' line it keeps)
    down_beside: bool  # came down from above beside the object, then straight in
    pre_grasp_m: float
    ik_branch: int  # 0: the pre-grasp IK solution nearest the arm; else one of `ik_branches` seeded at random
    round_the_objects: bool = False  # the way to the pre-grasp pose was searched round the objects

    def as_record(self) -> dict[str, Any]:
        """The fields a study log records of it."""
        return {
            "object": self.object,
            "grasp": "from above" if self.from_above else "from the side",
            "heading_deg": round(math.degrees(self.heading_rad), 1),
            "down_beside": self.down_beside,
            "pre_grasp_m": self.pre_grasp_m,
            "ik_branch": self.ik_branch,
            "round_the_objects": self.round_the_objects,
        }


@dataclass(frozen=True, eq=False)
class _PoseRequest:
    """One way a reach may take to its final tool pose, for `MotionSkills._plan_to_pose`.

    `scene` is what the plan keeps clear of (the target and a held object left out); `transit` (default: `scene`)
    what the way to the pre-grasp pose keeps clear of: with the object to grasp among its obstacles, only the final
    straight lines may come near it (the arm does not sweep through it). `closing`: a grasp, whose fingers' closing
    and the lift after it are checked too.
    """

    final: FloatArray
    approach: npt.ArrayLike | None  # the world direction of the final straight move (default: the palm's normal)
    scene: _Scene
    transit: _Scene | None = None
    closing: bool = False
    # The pre-grasp pose: `pre_grasp_m` (default: the configured one) back along the approach; `from_above`: that far
    # above a point `from_above_back_m` back, the hand coming straight down to it, then straight in (for a neighbour
    # standing where the arm would be at the usual pre-grasp pose).
    from_above: bool = False
    pre_grasp_m: float | None = None
    ik_seed: FloatArray | None = None  # where the pre-grasp IK starts (default: where the arm is)
    budget_s: float | None = None  # the IK's time budget (default: the solver's)


class MotionSkills:
    """Reach, retract, lift, park, handover and pointing for both arms of one robot."""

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
        self.planner = PathPlanner(robot, rng, self.config)
        # The heading each hand last grasped an object with (name, heading): a place keeps the held object's grip.
        self._grasp_heading: dict[Side, tuple[str, float]] = {}
        # The last outcome per arm and what it was planned from (the plan and its heading, or the refusal's reason),
        # so `arm_for` and the reach after it plan once, and a refused one is refused at once with the same reason.
        self._last_plan: dict[Side, tuple[_PlanStart, JointTrajectory | str, GraspApproach | None]] = {}
        # The way the last plan to an object took, per arm (none while a plan is made or when it was refused).
        self.last_approach: dict[Side, GraspApproach] = {}

    @property
    def kinematics(self) -> Kinematics:
        return self.planner.kinematics

    @property
    def chains(self) -> dict[Side, ArmChain]:
        return self.planner.chains

    @property
    def solvers(self) -> dict[Side, IKSolver]:
        return self.planner.solvers

    @property
    def tolerance(self) -> IKTolerance:
        return self.planner.tolerance

    # --- the other objects -----------------------------------------------------------------------------------------

    def obstacles(self, exclude: Collection[str] = ()) -> list[Obstacle]:
        """The objects on the table the robot knows of, but those held or named in `exclude` (the target)."""
        return self.planner.obstacles(exclude)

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
        """The arm that can reach the object (the nearer shoulder first); the nearer one when neither can.

        The plans that decided are kept, refusals too: the reach that follows, from the same start among the same
        objects, uses the plan or gives the refusal's reason without planning again.
        """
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

    def grasp_pose(
        self, side: Side, item: GraspObject, back_off_m: float = 0.0, heading_rad: float | None = None
    ) -> FloatArray:
        """Tool pose with the palm against the object's side at mid-height, drawn back by `back_off_m`.

        `heading_rad` is the palm normal's yaw (default: the arm's natural approach, along world y).
        An object too low for the side grasp (`GraspObject.from_above`) gets the palm on its top instead, the
        fingers along the same line: the tool `TOP_GRASP_FORWARD_M` past the top's middle along the fingers, the
        palm's face `grasp_clearance_m` above the top.
        """
        palm_gap = palm_face_offset_m(self.kinematics, side) + self.config.grasp_clearance_m
        if item.from_above:
            rotation = grasp_rotation(side, DEFAULT_HEADING_RAD[side] if heading_rad is None else heading_rad, True)
            fingers = -rotation[:, 1]
            over = item.top_m + fingers * TOP_GRASP_FORWARD_M
            return pose_matrix(over - rotation[:, 0] * (palm_gap + back_off_m), rotation)
        rotation = GRASP_ROTATION[side] if heading_rad is None else grasp_rotation(side, heading_rad)
        heading = math.atan2(rotation[1, 0], rotation[0, 0])
        depth = palm_face_offset_m(self.kinematics, side) + item.depth_m(heading) + self.config.grasp_clearance_m
        return pose_matrix(item.centre_m - rotation[:, 0] * (depth + back_off_m), rotation)

    def _corridor_gap_m(self, side: Side, item: GraspObject, heading_rad: float, obstacles: list[Obstacle]) -> float:
        """The least gap between the other objects and the hand's way in along a heading (a cheap first look)."""
        if not obstacles:
            return math.inf
        rotation = grasp_rotation(side, heading_rad)
        inward, fingers = rotation[:2, 0], -rotation[:2, 1]
        centre = item.centre_m[:2]
        if item.from_above:  # the hand comes down over the object: the palm and wrist behind it, the fingers ahead
            behind = np.linspace(0.0, TOP_GRASP_HAND_BACK_M, CORRIDOR_POINTS)
            ahead = np.linspace(0.0, FINGER_REACH_M, CORRIDOR_POINTS)
            points = np.concatenate([centre - np.outer(behind, fingers), centre + np.outer(ahead, fingers)])
            return min(
                obstacle.footprint_distance_m((float(x), float(y))) - CORRIDOR_HALF_WIDTH_M
                for obstacle in obstacles
                for x, y in points
            )
        face = item.depth_m(heading_rad)
        back = np.linspace(face, face + self.config.pre_grasp_m + 0.08, CORRIDOR_POINTS)
        ahead = np.linspace(0.0, FINGER_REACH_M, CORRIDOR_POINTS)
        points = np.concatenate([centre - np.outer(back, inward), centre + np.outer(ahead, fingers)])
        return min(
            obstacle.footprint_distance_m((float(x), float(y))) - CORRIDOR_HALF_WIDTH_M
            for obstacle in obstacles
            for x, y in points
        )

    def _ranked_headings(self, side: Side, item: GraspObject, headings: list[float], scene: _Scene) -> list[float]:
        """Headings with a clear corridor first, in their order of preference; then the others, clearest first."""
        gaps = [self._corridor_gap_m(side, item, heading, scene.obstacles) for heading in headings]
        clear = [heading for heading, gap in zip(headings, gaps, strict=True) if gap >= self.config.object_clearance_m]
        blocked = sorted(
            (pair for pair in zip(gaps, headings, strict=True) if pair[0] < self.config.object_clearance_m),
            key=lambda pair: -pair[0],
        )
        return clear + [heading for _, heading in blocked]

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
        `lift_m` raises the goal (placing an object just above the table). An object held by this hand is put
        down with the heading it was grasped with.
        """
        plan, what = self._reach_plan(side, goal, approach, lift_m)
        return PlanThenMove(f"reach {what} with the {side} hand", self.robot, side, self.executor, plan)

    def check_reach(self, side: Side, goal: GraspObject | npt.ArrayLike) -> SkillAction[JointTrajectory]:
        """Plan a reach without moving: succeeds when the arm can get there, fails saying why it cannot."""
        plan, what = self._reach_plan(side, goal, None, 0.0)
        return WorkerAction(f"check the {side} hand can reach {what}", self.executor, plan)

    def _headings(self, side: Side, item: GraspObject, placing: bool) -> list[float]:
        """The headings a reach to `item` may take: for putting down what this hand holds, the one it grasped with."""
        grasped = self._grasp_heading.get(side)
        if placing and grasped is not None and grasped[0] == item.name and self.robot.hands[side].holding():
            return [grasped[1]]
        return approach_headings(side, item)

    def _plan_start(self, side: Side, goal: Any) -> _PlanStart:
        """What a plan for `goal` depends on besides the goal: both arms' joints and the objects where they stand."""
        states = list(self.robot.object_states().values())
        try:
            held = self.robot.hands[side].holding()
        except (NicolError, KeyError):  # a backend without the hand: the plan does not hang on it
            held = None
        return _PlanStart(
            goal,
            np.concatenate([self.robot.arms[arm].read_positions() for arm in SIDES]),
            tuple((state.name, state.held_by, state.on_table) for state in states),
            np.array([state.position_m for state in states], dtype=float).reshape(-1, 3),
            held,
        )

    def _reach_plan(
        self, side: Side, goal: GraspObject | npt.ArrayLike, approach: npt.ArrayLike | None, lift_m: float
    ) -> tuple[Callable[[], JointTrajectory], str]:
        """The planning a reach runs (in the executor, when it starts) and what it reaches, for the action's name."""
        if not isinstance(goal, GraspObject):
            final = np.asarray(goal, dtype=float).copy()
            final[2, 3] += lift_m
            return lambda: self._plan_reach_to_pose(side, final, approach), "pose"
        return lambda: self._plan_reach_to_object(side, goal, approach, lift_m), goal.name

    def _plan_reach_to_pose(self, side: Side, final: FloatArray, approach: npt.ArrayLike | None) -> JointTrajectory:
        """Straight in along `approach` to a tool pose; round the objects when only the way there is blocked."""
        try:
            return self._plan_to_pose(side, _PoseRequest(final, approach, self.planner.scene(side, set())))
        except TransitBlockedError as blocked:
            try:
                return blocked.go_round()
            except MotionError:
                raise blocked from None

    def _plan_reach_to_object(
        self, side: Side, item: GraspObject, approach: npt.ArrayLike | None, lift_m: float
    ) -> JointTrajectory:
        """A grasp of `item` (no `approach`, no lift) or the put-down of it: the first of `_approaches` that passes.

        The plan kept from `arm_for` (or the refusal's reason) is given again while it still holds.
        """
        placing = approach is not None or lift_m > 0.0
        key_goal = (item, None if approach is None else tuple(np.asarray(approach, dtype=float)), lift_m)
        key = self._plan_start(side, key_goal)
        kept = self._last_plan.get(side)
        self.last_approach.pop(side, None)
        if kept is not None and kept[0].still_holds_for(key):
            if isinstance(kept[1], str):
                raise MotionError(kept[1])
            return self._taken(side, item, kept[1], kept[2], placing)
        scene = self.planner.scene(side, {item.name})
        # On the way to the pre-grasp pose the object to grasp is an obstacle; one to put down is held.
        transit = scene if placing else self.planner.scene(side)
        headings = self._ranked_headings(side, item, self._headings(side, item, placing), scene)
        first: MotionError | None = None
        tries = self._approaches(headings, placing or item.from_above)
        out_of_reach: set[float] = set()  # headings whose grasp pose itself no IK reaches: no other way in
        # The ways blocked only on the way to their pre-grasp pose, with their heading: when no way passes as it is,
        # the first few go round the objects there (slower: only when nothing simpler passes).
        blocked_on_the_way: list[tuple[GraspApproach, TransitBlockedError]] = []
        for rank, (heading, from_above, distance, branch) in enumerate(tries):
            if heading in out_of_reach:
                continue
            budget = None if rank == 0 else self.config.heading_ik_budget_s
            way = GraspApproach(item.name, item.from_above, heading, from_above, distance, branch)
            final = self.grasp_pose(side, item, heading_rad=heading)
            final[2, 3] += lift_m
            request = _PoseRequest(
                final,
                approach,
                scene,
                transit,
                closing=not placing,
                from_above=from_above,
                pre_grasp_m=distance,
                ik_seed=None if branch == 0 else self.chains[side].random_joints(self.planner.rng),
                budget_s=budget,
            )
            try:
                trajectory = self._plan_to_pose(side, request)
            except TransitBlockedError as blocked:
                first = first or blocked
                blocked_on_the_way.append((way, blocked))
                continue
            except MotionError as blocked:
                first = first or blocked
                if isinstance(blocked, UnreachableError) and not self._reachable(side, final, budget):
                    out_of_reach.add(heading)
                continue
            return self._kept(side, key, item, trajectory, way, placing)
        for way, on_the_way in blocked_on_the_way[: self.config.transit_search_tries]:
            try:
                trajectory = on_the_way.go_round()
            except MotionError:
                continue
            return self._kept(side, key, item, trajectory, dataclasses.replace(way, round_the_objects=True), placing)
        assert first is not None
        tried = f"; {len(tries)} approaches tried, none clear" if len(tries) > 1 else ""
        self._last_plan[side] = (key, f"{first}{tried}", None)
        raise MotionError(f"{first}{tried}")

    def _reachable(self, side: Side, pose: FloatArray, budget_s: float | None) -> bool:
        """Whether an IK solution puts the tool at `pose` (from where the arm is)."""
        try:
            self.planner.solve(side, pose, self.robot.arms[side].read_positions(), "the grasp pose", None, budget_s)
        except MotionError:
            return False
        return True

    def _approaches(self, headings: list[float], straight_only: bool) -> list[tuple[float, bool, float, int]]:
        """The ways to try, in order: (heading, from above, pre-grasp distance, IK branch: 0 nearest the arm).

        Every heading straight in; then (a grasp from the side, not `straight_only`) every heading coming down from
        above beside the object; then the same at the
        shorter `pre_grasp_fallback_m` (an object at the edge of reach, a neighbour behind the pre-grasp pose);
        then at the full distance from `ik_branches` other IK solutions (the elbow elsewhere).
        """
        distances = [self.config.pre_grasp_m]
        if 0 < self.config.pre_grasp_fallback_m < self.config.pre_grasp_m:
            distances.append(self.config.pre_grasp_fallback_m)
        kinds = [False] if straight_only else [False, True]
        tries = [(heading, above, distance, 0) for distance in distances for above in kinds for heading in headings]
        branches = range(1, self.config.ik_branches + 1)
        return tries + [
            (heading, above, distances[0], branch) for branch in branches for above in kinds for heading in headings
        ]

    def _kept(
        self,
        side: Side,
        key: _PlanStart,
        item: GraspObject,
        trajectory: JointTrajectory,
        way: GraspApproach,
        placing: bool,
    ) -> JointTrajectory:
        """The plan found, kept with what it was planned from (`arm_for` and the reach after it plan once)."""
        self._last_plan[side] = (key, trajectory, way)
        return self._taken(side, item, trajectory, way, placing)

    def _taken(
        self, side: Side, item: GraspObject, trajectory: JointTrajectory, way: GraspApproach | None, placing: bool
    ) -> JointTrajectory:
        """The plan given to the reach: its way recorded, and a grasp's heading kept for putting the object down."""
        if way is not None:
            self.last_approach[side] = way
            if not placing:
                self._grasp_heading[side] = (item.name, way.heading_rad)
        return trajectory

    def _plan_to_pose(self, side: Side, request: _PoseRequest) -> JointTrajectory:
        """From where the arm is to a pre-grasp pose, then straight to `request.final`; the fingers' closing checked
        there when `request.closing`.

        A way to the pre-grasp pose that is blocked, where every other check passed, raises `TransitBlockedError`,
        whose `go_round` completes this plan with a way round the objects.
        """
        planner = self.planner
        config = self.config
        final, scene, closing, budget_s = request.final, request.scene, request.closing, request.budget_s
        direction = final[:3, 0] if request.approach is None else np.asarray(request.approach, dtype=float)
        direction = direction / np.linalg.norm(direction)
        start = self.robot.arms[side].read_positions()
        transit_scene = scene if request.transit is None else request.transit
        distance = config.pre_grasp_m if request.pre_grasp_m is None else request.pre_grasp_m
        legs = [final]
        pre_grasp = final.copy()
        if request.from_above:
            legs.insert(0, final.copy())
            legs[0][:3, 3] -= direction * config.from_above_back_m
            rise = max(distance, self._rise_over_m(legs[0], transit_scene))
            pre_grasp[:3, 3] = legs[0][:3, 3] + np.array([0.0, 0.0, rise])
        else:
            pre_grasp[:3, 3] -= direction * distance
        # The pre-grasp pose is a way point: near enough will do, the straight approach is solved exactly.
        seed = start if request.ik_seed is None else request.ik_seed
        at_pre = planner.solve(side, pre_grasp, seed, "the pre-grasp pose", PRE_GRASP_TOLERANCE, budget_s)
        lines = self._straight_legs(side, at_pre, pre_grasp, legs, budget_s)
        at_pre, joints = lines[0][0], lines[-1][-1]
        # On the way to the pre-grasp pose the target is an obstacle like any other: only the final straight lines
        # may come near it. When the joint path there dips the hand or hits something: go up, across, then down.
        on_the_way: str | None = None
        try:
            to_pre = planner.direct_or_detour(
                side,
                [start, at_pre],
                lambda: [start, *planner.via_above(side, start, pre_grasp), at_pre],
                transit_scene,
                search=False,
            )
        except MotionError as blocked:
            on_the_way = f"{blocked} on the way to the pre-grasp pose"
        # The lines from the pre-grasp pose, the closing and the lift do not depend on the way there: a way blocked
        # only there is worth a search round the objects (`TransitBlockedError`).
        try:
            checked = [
                self._checked_line(side, index, line, scene, transit_scene, len(lines) - 1)
                for index, line in enumerate(lines)
            ]
            if closing:
                planner.check_closing(side, joints, scene, config.approach_clearance_m)
                self._check_lift(side, joints, final, scene)
        except MotionError:
            if on_the_way is not None:
                raise MotionError(on_the_way) from None  # the reason of the first check that failed
            raise
        if on_the_way is not None:
            raise TransitBlockedError(
                on_the_way, lambda: self._joined(planner.way_round(side, start, at_pre, transit_scene), lines, checked)
            )
        return self._joined(to_pre, lines, checked)

    def _joined(
        self, to_pre: JointTrajectory, lines: list[list[FloatArray]], legs: list[JointTrajectory]
    ) -> JointTrajectory:
        """The way to the pre-grasp pose, then each straight leg from rest (the hand settles before each)."""
        # From rest at the pre-grasp pose (and at each corner) the hand moves on straight lines the arm tracks
        # closely: there, and for the closing fingers and the lift, the smaller clearance near the target applies.
        settle_s = self.config.pre_grasp_settle_s
        times, positions, elapsed = [to_pre.times_s], [to_pre.positions_rad], to_pre.duration_s
        for line, leg in zip(lines, legs, strict=True):
            if settle_s > 0:
                elapsed += settle_s
                times.append(np.array([elapsed]))
                positions.append(np.reshape(line[0], (1, -1)))
            times.append(leg.times_s + elapsed)
            positions.append(leg.positions_rad)
            elapsed += leg.duration_s
        return JointTrajectory(np.concatenate(times), np.concatenate(positions))

    def _checked_line(
        self, side: Side, index: int, line: list[FloatArray], scene: _Scene, transit_scene: _Scene, last: int
    ) -> JointTrajectory:
        """One straight leg from the pre-grasp pose, checked at the clearance near the target and timed."""
        # Only the last line comes onto the target; the way down beside it keeps clear of it too.
        near = scene if index == last else transit_scene
        try:
            return self.planner.trajectory(side, line, near, self.config.approach_clearance_m)
        except MotionError as blocked:
            raise MotionError(f"{blocked} on the straight approach") from None

    def _straight_legs(
        self, side: Side, at_pre: FloatArray, pre_grasp: FloatArray, legs: list[FloatArray], budget_s: float | None
    ) -> list[list[FloatArray]]:
        """Joint waypoints of each straight leg from the pre-grasp pose through `legs` (the first from `at_pre`)."""
        planner = self.planner
        lines: list[list[FloatArray]] = []
        joints, here = at_pre, pre_grasp
        for index, there in enumerate(legs):
            try:
                lines.append([joints, *planner.straight(side, joints, here, there)])
            except MotionError:
                if index > 0:
                    raise
                # The pre-grasp joints found may lie on a branch of the arm's solutions the line cannot follow
                # (a joint at its limit): solve the line's end instead and follow it back to the pre-grasp pose.
                end = planner.solve(side, there, at_pre, "the end of the straight approach", None, budget_s)
                lines.append([end, *planner.straight(side, end, there, here)][::-1])
            joints, here = lines[-1][-1], there
        return lines

    def _rise_over_m(self, pose: FloatArray, scene: _Scene) -> float:
        """How far above `pose` the hand must start to come down clear over the objects standing near it."""
        x, y, z = (float(value) for value in pose[:3, 3])
        tops = [
            obstacle.centre_m[2] + obstacle.size_m[2] / 2.0
            for obstacle in scene.obstacles
            if obstacle.footprint_distance_m((x, y)) < NEAR_DESCENT_M
        ]
        return max(tops, default=-math.inf) + HAND_BELOW_TOOL_M + self.config.object_clearance_m - z

    def _check_lift(self, side: Side, joints: FloatArray, grasp: FloatArray, scene: _Scene) -> None:
        """The lift that follows a grasp must be possible from its pose: else another heading is tried."""
        raised = grasp.copy()
        raised[2, 3] += self.config.lift_m
        waypoints = [joints, *self.planner.straight(side, joints, grasp, raised)]
        try:
            self.planner.trajectory(side, waypoints, scene, self.config.approach_clearance_m)
        except MotionError as blocked:
            raise MotionError(f"lifting after the grasp: {blocked}") from None

    def park(self, side: Side) -> SkillAction[FloatArray]:
        """Back to the park pose, out of the person's way and the eyes' view; up first if the direct path is blocked."""

        def plan() -> JointTrajectory:
            start = self.robot.arms[side].read_positions()
            goal = np.array(self.config.park_rad[side], dtype=float)
            return self.planner.direct_or_detour(
                side, [start, goal], lambda: [start, self.planner.raised(side, start), goal], self.planner.scene(side)
            )

        return PlanThenMove(f"park the {side} arm", self.robot, side, self.executor, plan)

    def retract(self, side: Side) -> SkillAction[FloatArray]:
        """Draw the hand straight back along its palm's normal, away from what it touched; where that way is
        blocked (a hand that came down from above beside a neighbour), straight up the way it came."""
        up = np.array([0.0, 0.0, self.config.retract_m])
        return self._linear(side, "retract", lambda pose: -pose[:3, 0] * self.config.retract_m, lambda pose: up)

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
            joints = self.planner.solve(side, pose_matrix(position, rotation), start, "the handover pose")
            return self.planner.direct_or_detour(
                side,
                [start, joints],
                lambda: [start, self.planner.raised(side, start), joints],
                self.planner.scene(side),
            )

        return PlanThenMove(f"offer with the {side} hand", self.robot, side, self.executor, plan)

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
            pose = pose_matrix(position, rotation)
            joints = self.planner.solve(arm, pose, start, "the pointing pose", POINTING_TOLERANCE)
            return self.planner.trajectory(arm, [start, joints], self.planner.scene(arm))

        return PlanThenMove(f"point with the {arm} hand", self.robot, arm, self.executor, plan)

    def _linear(self, side: Side, what: str, *offsets: Callable[[FloatArray], FloatArray]) -> SkillAction[FloatArray]:
        """A straight move by the first of `offsets` whose path passes the checks; else the first one's reason."""

        def plan() -> JointTrajectory:
            start = self.robot.arms[side].read_positions()
            here = pose_matrix(*self.chains[side].pose(start))
            scene = self.planner.scene(side)
            first: MotionError | None = None
            for offset in offsets:
                there = here.copy()
                there[:3, 3] += offset(here)
                try:
                    waypoints = [start, *self.planner.straight(side, start, here, there)]
                    # A slow straight line from rest, tracked closely: the clearance near the target applies.
                    return self.planner.trajectory(side, waypoints, scene, self.config.approach_clearance_m)
                except MotionError as blocked:
                    first = first or blocked
            assert first is not None
            raise first

        return PlanThenMove(f"{what} the {side} hand", self.robot, side, self.executor, plan)
