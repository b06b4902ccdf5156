"""Pick-up bench: over random table scenes, pick each object up with `arm: auto`, check it, put it back, park.

It measures motion only: the skills are given each object's true position (from the simulator), not a vision
estimate. Per object: `MotionSkills.arm_for` chooses the arm, `GraspSkills.pick_up` grasps and lifts, the hand
must hold it after the lift, the other objects must stand where they stood (moved < `DISTURB_M`, upright, on the
table, no `knocked_over` / `off_table` event), then `GraspSkills.place` puts it back and the arm parks. A pick-up
whose failing step is a plan the motion skills would not start (too near an object, no IK solution) is a refusal,
counted by its reason; one that failed in the world (the hand closed on nothing, a motion stopped short) a failure.

Runs are deterministic for a seed: `np.random.default_rng(seed)` draws the scenes, each scene's skills get their
own generator from the same seed, and the IK budgets count search steps (`MotionConfig.ik_step_s`), not wall-clock
time, so a loaded machine plans as a quiet one does (only the wall times differ). A position is kept only
when one arm can reach an object standing there alone (`MotionSkills.check_reach`, on an empty table), and at
least `MIN_GAP_M` from the objects already placed.
"""

from __future__ import annotations

import re
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rich.table import Table

from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import ObjectState, RobotEvent, holds
from nicol.hardware.model.camera import EYE_HORIZONTAL_FOV_RAD
from nicol.hardware.model.parts import SIDES, Side
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig
from nicol.lab.palette import PALETTE_RGB
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.motion import GraspObject, MotionSkills, Obstacle
from nicol.skills.toolbox import Skills

TICK_S = 1.0 / 20.0  # the runner's default tick period
MAX_TICKS = 2400  # 120 s of robot time for one skill: far longer than any reach, lift, place or park takes
SETTLE_TICKS = 10  # robot time after a place, for the object to come to rest before the checks
DISTURB_M = 0.005  # another object moved further than this was disturbed
MIN_GAP_M = 0.06  # least gap between two objects' footprints in a scene: room for the fingers
OBJECT_COUNT = (2, 5)  # objects per scene, both included
# Where positions are drawn before the reach check keeps or rejects them: a box round both arms' reach.
AREA_X_M = (0.25, 0.80)
AREA_Y_M = (-0.65, 0.65)
MAX_DRAWS_PER_OBJECT = 40
# Graspable sizes around the paper's cylinder (radius 0.03 m, height 0.14 m).
CYLINDER_RADIUS_M = (0.025, 0.035)
BOX_EDGE_M = (0.045, 0.065)
HEIGHT_M = (0.10, 0.18)
# `low_objects`: mugs and low boxes, grasped from above (lower than the side grasp's `SIDE_GRASP_MIN_HEIGHT_M`).
LOW_CYLINDER_RADIUS_M = (0.03, 0.045)
LOW_BOX_EDGE_M = (0.06, 0.085)
LOW_HEIGHT_M = (0.06, 0.08)
BOX_YAW_RAD = (-np.pi / 4.0, np.pi / 4.0)  # a box turned by any angle (its footprint repeats every quarter turn)
INCIDENTS = ("knocked_over", "off_table")
# What a failure that happened in the world says (the rest are plans the motion skills would not start): the hand
# closed on nothing, a motion stopped short of its goal (blocked), nothing held after the lift.
PHYSICAL_FAILURES = ("hold: ", "short of its target", "does not hold it")
_TINY_CAMERA = CameraConfig(width_px=32, height_px=24, horizontal_fov_rad=EYE_HORIZONTAL_FOV_RAD, near_m=0.03)
_CAMERAS = CamerasConfig(
    left_eye=_TINY_CAMERA, right_eye=_TINY_CAMERA, table=_TINY_CAMERA, overview=_TINY_CAMERA, face=_TINY_CAMERA
)  # (no camera is read: small images keep connect cheap)


@dataclass(frozen=True)
class ObjectSizes:
    """The ranges a scene's objects are drawn from (each uniform) [m]."""

    cylinder_radius_m: tuple[float, float] = CYLINDER_RADIUS_M
    box_edge_m: tuple[float, float] = BOX_EDGE_M
    height_m: tuple[float, float] = HEIGHT_M


TALL_OBJECTS = ObjectSizes()
LOW_OBJECTS = ObjectSizes(LOW_CYLINDER_RADIUS_M, LOW_BOX_EDGE_M, LOW_HEIGHT_M)


@dataclass
class ArmFigures:
    """What one arm did: pick-ups tried, held after the lift, refused or failed (by reason), objects disturbed."""

    tried: int = 0
    succeeded: int = 0
    refused: Counter[str] = field(default_factory=Counter)
    failed: Counter[str] = field(default_factory=Counter)
    disturbed: int = 0
    target_knocked: int = 0
    placed_back: int = 0
    place_failed: Counter[str] = field(default_factory=Counter)
    parked: int = 0  # the arm back at its park pose after each object (a refused park leaves it among them)
    park_failed: Counter[str] = field(default_factory=Counter)
    pick_up_wall_s: list[float] = field(default_factory=list)

    @property
    def success_percent(self) -> float:
        return 100.0 * self.succeeded / self.tried if self.tried else 0.0


@dataclass
class PickupFigures:
    """The bench's result: per arm, and the scenes it ran (object names, shapes and positions, for a rerun)."""

    scenes: int
    seed: int
    objects: int
    per_arm: dict[Side, ArmFigures]
    disturbances: list[str]
    scene_objects: list[list[ObjectConfig]]
    wall_time_s: float
    skipped: list[str] = field(default_factory=list)  # objects not tried: already off the table or fallen
    min_gap_m: float = MIN_GAP_M
    turned_boxes: bool = True
    sizes: ObjectSizes = TALL_OBJECTS

    @property
    def total(self) -> ArmFigures:
        """Both arms together."""
        both = ArmFigures()
        for figures in self.per_arm.values():
            both.tried += figures.tried
            both.succeeded += figures.succeeded
            both.refused.update(figures.refused)
            both.failed.update(figures.failed)
            both.disturbed += figures.disturbed
            both.target_knocked += figures.target_knocked
            both.placed_back += figures.placed_back
            both.place_failed.update(figures.place_failed)
            both.parked += figures.parked
            both.park_failed.update(figures.park_failed)
            both.pick_up_wall_s += figures.pick_up_wall_s
        return both

    def comparable(self) -> dict[str, Any]:
        """Everything but the wall times: equal for equal seeds."""
        return {
            "objects": [[config.model_dump() for config in scene] for scene in self.scene_objects],
            "per_arm": {
                side: (
                    f.tried,
                    f.succeeded,
                    dict(f.refused),
                    dict(f.failed),
                    f.disturbed,
                    f.target_knocked,
                    f.placed_back,
                    f.parked,
                )
                for side, f in self.per_arm.items()
            },
            "disturbances": list(self.disturbances),
            "skipped": list(self.skipped),
        }


def _obstacle(config: ObjectConfig) -> Obstacle:
    """The object's footprint as the motion skills see it (a box turned by its yaw)."""
    if config.shape == "cylinder":
        assert config.radius_m is not None and config.height_m is not None
        diameter = 2.0 * config.radius_m
        return Obstacle(
            config.name, "cylinder", (*config.position_xy_m, TABLE_TOP_Z_M), (diameter, diameter, config.height_m)
        )
    assert config.size_m is not None
    return Obstacle(config.name, "box", (*config.position_xy_m, TABLE_TOP_Z_M), config.size_m, config.yaw_rad)


def _corners_m(config: ObjectConfig) -> FloatArray:
    """A box's four footprint corners on the table (x, y rows)."""
    assert config.size_m is not None
    cos, sin = np.cos(config.yaw_rad), np.sin(config.yaw_rad)
    half = np.array([[sx, sy] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5)]) * np.asarray(config.size_m[:2])
    corners: FloatArray = half @ np.array([[cos, sin], [-sin, cos]]) + np.asarray(config.position_xy_m)
    return corners


def _separation_m(first: FloatArray, second: FloatArray, axes: FloatArray) -> float:
    """The largest gap between two point sets' projections on any of `axes` (negative: they overlap on all)."""
    a, b = first @ axes.T, second @ axes.T
    return float(np.max(np.maximum(b.min(axis=0) - a.max(axis=0), a.min(axis=0) - b.max(axis=0))))


def footprint_gap_m(first: ObjectConfig, second: ObjectConfig) -> float:
    """Gap between two upright footprints, boxes turned by their yaw [m]; negative where they overlap."""
    if first.shape == "cylinder" and second.shape == "cylinder":
        assert first.radius_m is not None and second.radius_m is not None
        centres = np.subtract(first.position_xy_m, second.position_xy_m)
        return float(np.hypot(*centres)) - first.radius_m - second.radius_m
    if first.shape == "cylinder" or second.shape == "cylinder":
        circle, box = (first, second) if first.shape == "cylinder" else (second, first)
        assert circle.radius_m is not None
        return _obstacle(box).footprint_distance_m(circle.position_xy_m) - circle.radius_m
    corners = [_corners_m(first), _corners_m(second)]
    axes = np.array(
        [[np.cos(yaw), np.sin(yaw)] for yaw in (first.yaw_rad, second.yaw_rad) for yaw in (yaw, yaw + np.pi / 2.0)]
    )
    overlap = _separation_m(corners[0], corners[1], axes)
    if overlap <= 0.0:
        return overlap
    # Apart: the nearest points of two convex footprints include a corner of one of them.
    return min(
        _obstacle(box).footprint_distance_m((float(x), float(y)))
        for box, other in ((first, corners[1]), (second, corners[0]))
        for x, y in other
    )


def grasp_item(
    config: ObjectConfig, xy_m: tuple[float, float] | None = None, yaw_rad: float | None = None
) -> GraspObject:
    """The object as the skills take it: a cylinder by its radius, a box by its footprint and yaw (faces to grasp)."""
    return GraspObject.declared(config, xy_m, yaw_rad)


def _random_object(
    rng: np.random.Generator,
    name: str,
    colour: str,
    xy_m: tuple[float, float],
    turned_boxes: bool,
    sizes: ObjectSizes = TALL_OBJECTS,
) -> ObjectConfig:
    rgb = PALETTE_RGB[colour]
    height = float(rng.uniform(*sizes.height_m))
    if rng.random() < 0.5:
        return ObjectConfig(
            name=name,
            shape="cylinder",
            position_xy_m=xy_m,
            radius_m=float(rng.uniform(*sizes.cylinder_radius_m)),
            height_m=height,
            mass_kg=0.12,
            top_colour_rgb=rgb,
            bottom_colour_rgb=rgb,
        )
    edges = (float(rng.uniform(*sizes.box_edge_m)), float(rng.uniform(*sizes.box_edge_m)), height)
    yaw = round(float(rng.uniform(*BOX_YAW_RAD)), 4) if turned_boxes else 0.0
    return ObjectConfig(
        name=name,
        shape="box",
        position_xy_m=xy_m,
        size_m=edges,
        yaw_rad=yaw,
        mass_kg=0.12,
        top_colour_rgb=rgb,
        bottom_colour_rgb=rgb,
    )


def _reachable(probe: MotionSkills, item: GraspObject) -> bool:
    """Whether one arm can reach the object standing alone on the table (the skills' own check).

    `probe` plans inline (its default executor), so the check has ended when `check_reach` returns.
    """
    return any(probe.check_reach(side, item).poll() is SkillStatus.SUCCEEDED for side in SIDES)


def random_scene(
    rng: np.random.Generator,
    probe: MotionSkills,
    object_count: tuple[int, int] = OBJECT_COUNT,
    min_gap_m: float = MIN_GAP_M,
    turned_boxes: bool = True,
    sizes: ObjectSizes = TALL_OBJECTS,
) -> list[ObjectConfig]:
    """Upright objects of distinct colours and `sizes`, each reachable by one arm and `min_gap_m` from the others;
    boxes turned by a random yaw unless not `turned_boxes`."""
    count = int(rng.integers(object_count[0], object_count[1] + 1))
    colours = [str(colour) for colour in rng.choice(list(PALETTE_RGB), size=count, replace=False)]
    kept: list[ObjectConfig] = []
    for colour in colours:
        for _ in range(MAX_DRAWS_PER_OBJECT):
            xy = (round(float(rng.uniform(*AREA_X_M)), 3), round(float(rng.uniform(*AREA_Y_M)), 3))
            candidate = _random_object(rng, f"{colour}_object", colour, xy, turned_boxes, sizes)
            if any(footprint_gap_m(candidate, other) < min_gap_m for other in kept):
                continue
            if _reachable(probe, grasp_item(candidate)):
                kept.append(candidate)
                break
    return kept


def _run(robot: SimRobot, action: SkillAction[Any]) -> SkillStatus:
    """Poll, then advance the robot's clock one tick, as the runner does, until the action ends."""
    for _ in range(MAX_TICKS):
        status = action.poll()
        if status is not SkillStatus.RUNNING:
            return status
        robot.clock.advance(TICK_S)
    action.cancel(f"still running after {MAX_TICKS * TICK_S:.0f} s of robot time")
    return SkillStatus.CANCELLED


def reason_kind(reason: str) -> str:
    """The failing step and its message, without numbers and object names, so reasons of one kind count together.

    "pick up X with the right hand: lift the right hand: <message>" becomes "lift: <message>".
    """
    steps = re.match(r"^(?:([^:(]*?)(?: with)? the (?:left|right) (?:hand|arm): )+", reason)
    text = reason
    if steps is not None:
        text = f"{steps.group(1).split(' ')[0]}: {reason[steps.end() :]}"
    text = re.sub(r"^(?:\w+: )?hold \w+: ", "hold: ", text)  # the check after closing the hand
    text = re.sub(r"\b\w+_object\b", "<object>", text)
    return re.sub(r"-?\d+(?:\.\d+)?", "#", text).strip() or "no reason given"


def is_refusal(status: SkillStatus, kind: str) -> bool:
    """A failed pick-up whose reason (from `reason_kind`) is a plan the motion skills would not start."""
    return status is SkillStatus.FAILED and not any(sign in kind for sign in PHYSICAL_FAILURES)


def _disturbed(
    before: dict[str, ObjectState], after: dict[str, ObjectState], incidents: list[RobotEvent], target: str
) -> list[str]:
    """The other objects that moved more than `DISTURB_M`, fell, left the table or had an incident."""
    hit = {event.subject for event in incidents if event.kind in INCIDENTS and event.subject != target}
    for name, was in before.items():
        if name == target:
            continue
        now = after[name]
        moved = float(np.linalg.norm(np.subtract(now.position_m, was.position_m)))
        if moved >= DISTURB_M or (was.upright and not now.upright) or (was.on_table and not now.on_table):
            hit.add(name)
    return sorted(hit)


def _pick_and_put_back(
    robot: SimRobot,
    skills: Skills,
    config: ObjectConfig,
    events: list[RobotEvent],
    figures: dict[Side, ArmFigures],
    disturbances: list[str],
    skipped: list[str],
    label: str,
) -> None:
    """One object: auto arm, pick up, check held and the others, place back, park; figures go to its arm."""
    states = robot.object_states()
    if not (states[config.name].upright and states[config.name].on_table):
        skipped.append(f"{label}: {config.name} was no longer standing on the table")
        return
    here = states[config.name].position_m
    item = grasp_item(config, (here[0], here[1]), states[config.name].yaw_rad)
    seen = len(events)
    start = time.perf_counter()
    side = skills.motion.arm_for(item)
    arm = figures[side]
    arm.tried += 1
    pick_up = skills.grasping.pick_up(side, item)
    status = _run(robot, pick_up)
    arm.pick_up_wall_s.append(time.perf_counter() - start)
    held = holds(robot.hands[side].holding(), config.name) and robot.object_states()[config.name].held_by == side
    if status is SkillStatus.SUCCEEDED and held:
        arm.succeeded += 1
    else:
        why = pick_up.reason or ("the hand does not hold it after the lift" if status is SkillStatus.SUCCEEDED else "")
        kind = reason_kind(why or status.value)
        (arm.refused if is_refusal(status, kind) else arm.failed)[kind] += 1
    hit = _disturbed(states, robot.object_states(), events[seen:], config.name)
    if held:
        place = skills.grasping.place(side, item, item.base_m)
        if _run(robot, place) is SkillStatus.SUCCEEDED:
            for _ in range(SETTLE_TICKS):
                robot.clock.advance(TICK_S)
            placed = robot.object_states()[config.name]
            standing = placed.upright and placed.on_table and robot.hands[side].holding() is None
            arm.placed_back += int(standing)
            if not standing:
                arm.place_failed["placed, but not left standing on the table"] += 1
        else:
            arm.place_failed[reason_kind(place.reason or place.status.value)] += 1
    if robot.hands[side].holding() is not None:  # a place that failed: let go where the hand is (counted above)
        _run(robot, skills.grasping.release(side))
    park = skills.motion.park(side)
    if _run(robot, park) is SkillStatus.SUCCEEDED:
        arm.parked += 1
    else:
        arm.park_failed[reason_kind(park.reason or park.status.value)] += 1
    hit = sorted(set(hit) | set(_disturbed(states, robot.object_states(), events[seen:], config.name)))
    knocked = [event for event in events[seen:] if event.subject == config.name and event.kind in INCIDENTS]
    arm.target_knocked += int(bool(knocked))
    arm.disturbed += len(hit)
    disturbances += [f"{label}: picking {config.name} with the {side} arm disturbed {name}" for name in hit]


def pickup_bench(
    scenes: int,
    seed: int,
    *,
    object_count: tuple[int, int] = OBJECT_COUNT,
    min_gap_m: float = MIN_GAP_M,
    turned_boxes: bool = True,
    low_objects: bool = False,
) -> PickupFigures:
    """Run `scenes` random scenes from `seed` (`object_count` objects each, both included, at least `min_gap_m`
    apart, boxes at random yaw unless not `turned_boxes`; `low_objects`: mugs and low boxes, `LOW_OBJECTS`, else
    sizes round the paper's object); every object of each is picked up in turn, then put back."""
    if scenes < 1 or not 1 <= object_count[0] <= object_count[1] <= len(PALETTE_RGB) or min_gap_m < 0:
        raise ValueError(
            f"scenes must be >= 1, object_count within 1..{len(PALETTE_RGB)} and min_gap_m >= 0, got "
            f"{scenes}, {object_count}, {min_gap_m}"
        )
    started = time.perf_counter()
    sizes = LOW_OBJECTS if low_objects else TALL_OBJECTS
    rng = np.random.default_rng(seed)
    figures: dict[Side, ArmFigures] = {side: ArmFigures() for side in SIDES}
    disturbances: list[str] = []
    skipped: list[str] = []
    scene_objects: list[list[ObjectConfig]] = []
    with SimRobot(SimConfig(objects=[], cameras=_CAMERAS)) as empty:
        probe = MotionSkills(empty, np.random.default_rng(seed))
        for _ in range(scenes):
            scene_objects.append(random_scene(rng, probe, object_count, min_gap_m, turned_boxes, sizes))
    for index, objects in enumerate(scene_objects):
        with SimRobot(SimConfig(objects=objects, cameras=_CAMERAS)) as robot:
            events: list[RobotEvent] = []
            robot.subscribe(events.append)
            skills = Skills(robot, np.random.default_rng([seed, index]))
            for config in objects:
                _pick_and_put_back(robot, skills, config, events, figures, disturbances, skipped, f"scene {index}")
    return PickupFigures(
        scenes,
        seed,
        sum(len(scene) for scene in scene_objects),
        figures,
        disturbances,
        scene_objects,
        time.perf_counter() - started,
        skipped,
        min_gap_m,
        turned_boxes,
        sizes,
    )


CAPTION = (
    "Motion only: the skills get each object's true position from the simulator (no vision). Per object: `arm: "
    "auto`, pick up, held after the lift, other objects undisturbed (< {disturb_mm:.0f} mm, upright, on the table, no "
    "incident), put back, park (parked: the arm back at its park pose after each). Refused: a planned step (reach, "
    "lift) the motion skills would not start, with their reason; failed: the hand closed on nothing or a motion "
    "stopped short; target incident: the object itself was knocked over or left the table. Wall time per pick-up: "
    "choosing the arm, planning, grasp and lift. {scenes} scenes of {objects} objects ({gap_mm:.0f} mm apart at "
    "least, boxes {boxes}; {sizes}), seed {seed}; targets: success >= 99 %, 0 disturbed."
)


def _reasons(counter: Counter[str]) -> str:
    return "; ".join(f"{count}x {reason}" for reason, count in counter.most_common()) or "-"


def pickup_rows(figures: PickupFigures) -> list[list[str]]:
    """One row per arm and one for both: the cells of the table, shared by the rich and Markdown renderings."""
    rows = []
    for label, arm in [*figures.per_arm.items(), ("both", figures.total)]:
        wall = arm.pick_up_wall_s
        rows.append(
            [
                label,
                str(arm.tried),
                f"{arm.succeeded} ({arm.success_percent:.1f} %)",
                f"{sum(arm.refused.values())}: {_reasons(arm.refused)}",
                f"{sum(arm.failed.values())}: {_reasons(arm.failed)}",
                str(arm.target_knocked),
                str(arm.disturbed),
                f"{arm.placed_back}" + (f" (not: {_reasons(arm.place_failed)})" if arm.place_failed else ""),
                f"{arm.parked}" + (f" (not: {_reasons(arm.park_failed)})" if arm.park_failed else ""),
                f"{np.mean(wall):.1f} / {np.max(wall):.1f}" if wall else "-",
            ]
        )
    return rows


HEADERS = [
    "arm",
    "tried",
    "held after lift",
    "refused (by reason)",
    "failed (by reason)",
    "target incident",
    "others disturbed",
    "put back",
    "parked",
    "wall s per pick-up (mean / max)",
]


def pickup_caption(figures: PickupFigures) -> str:
    return CAPTION.format(
        disturb_mm=DISTURB_M * 1000,
        scenes=figures.scenes,
        objects=figures.objects,
        seed=figures.seed,
        gap_mm=figures.min_gap_m * 1000,
        boxes="at random yaw" if figures.turned_boxes else "square to the table",
        sizes=_sizes_text(figures.sizes),
    )


def _sizes_text(sizes: ObjectSizes) -> str:
    def mm(span: tuple[float, float]) -> str:
        return f"{1000 * span[0]:.0f}-{1000 * span[1]:.0f}"

    return (
        f"heights {mm(sizes.height_m)} mm, cylinder radii {mm(sizes.cylinder_radius_m)} mm, "
        f"box edges {mm(sizes.box_edge_m)} mm"
    )


def pickup_table(figures: PickupFigures) -> Table:
    """The figures as a rich table, captioned with what they measure."""
    table = Table(title="Pick-up bench", caption=pickup_caption(figures))
    for header in HEADERS:
        table.add_column(header)
    for row in pickup_rows(figures):
        table.add_row(*row)
    return table


def pickup_markdown(figures: PickupFigures) -> str:
    """The figures as a Markdown table with its caption, and the disturbances and skipped objects listed."""
    lines = [f"*{pickup_caption(figures)}*", "", "| " + " | ".join(HEADERS) + " |", "|" + "---|" * len(HEADERS)]
    lines += ["| " + " | ".join(cell.replace("|", "/") for cell in row) + " |" for row in pickup_rows(figures)]
    lines += [f"- {line}" for line in figures.disturbances + figures.skipped]
    lines.append(f"\nWall time {figures.wall_time_s:.0f} s.")
    return "\n".join(lines) + "\n"
