"""Where a hand goes to grasp an upright object: the grasp frame, and the approach directions worth trying.

The grasp closes on an upright object with the palm sideways against it, thumb up, the fingers reaching past it
so that closing wraps them around it. Its tool frame, for a hand approaching along world y (the right hand toward
+y, the left toward -y), is `GRASP_ROTATION`: x is the palm's normal (into the object), -y the fingers, z the thumb
side. Any other approach turns that frame about the vertical, so the fingers still close across the object: the
approach heading (the palm normal's direction in the table plane) is the one free choice. A cylinder can be
approached from any heading. A box is approached square to one of its faces first (the palm flat on a face, the
fingers closing across the two faces beside it), so its headings follow its yaw; then turned `BOX_OBLIQUE_TURN_DEG`
off a face (the palm on a vertical edge, the fingers across two faces), where the box is no wider across the
fingers than the widest cylinder taken (`MAX_ACROSS_M`): more ways in past a neighbour than three faces give.

An object lower than `SIDE_GRASP_MIN_HEIGHT_M` (a mug, a low box) is grasped from above instead: at its mid-height
the side grasp's little fingertip, 30 mm below the tool frame, would come within the planner's 15 mm table
clearance. The same frame tilted a quarter turn about the fingers (`grasp_rotation(..., from_above=True)`) lays the
palm on the object's top, the fingers (along the same line as the side grasp's) curling down over its far edge and
the thumb closing across its near one; the hand comes straight down onto it. `graspable_problem` says which
declared objects neither way holds (the sizes the simulated hand was measured to hold), before anything moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import ObjectState
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION
from nicol.hardware.model.parts import Side
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.world import ObjectConfig

# The approach heading of `GRASP_ROTATION` (palm normal's yaw in the world), and the sense that turns it toward the
# robot's front (-x side of the object: the hand coming from the body rather than from across the table).
DEFAULT_HEADING_RAD: dict[Side, float] = {"right": math.pi / 2.0, "left": -math.pi / 2.0}
FRONTWARD_SENSE: dict[Side, float] = {"right": -1.0, "left": 1.0}
# The turns from the default heading tried for a cylinder, in the order of preference [deg, frontward positive]:
# the arms' natural approach first, then toward the front (the forearm swings along the body), then back.
CYLINDER_TURNS_DEG = (0.0, 30.0, -30.0, 60.0, 90.0, -60.0)
BOX_TURN_LIMIT_DEG = 95.0  # a box's face whose normal is further than this from the default heading is not tried
BOX_OBLIQUE_TURN_DEG = 30.0  # a box's oblique headings: this far either side of a face's normal
OBLIQUE_TURN_LIMIT_DEG = 65.0  # an oblique heading further than this from the default heading is not tried
MAX_ACROSS_M = 0.090  # the widest a grasp closes across: the sim hand holds an oblique 65 mm box (89 mm across)
# Lower objects are grasped from above: at mid-height the side grasp's lowest fingertip (the little finger's, 30 mm
# below the tool frame with the thumb up) would come within `MotionConfig.table_clearance_m` (15 mm) of the table.
SIDE_GRASP_MIN_HEIGHT_M = 0.090
SIDE_GRASP_MIN_ACROSS_M = 0.030  # the narrowest object the side grasp was measured to hold (a 15 mm radius)
# From above, the fingers curl down over the far edge and the thumb closes across the near one: the object must be
# at least this wide along the fingers (the sim hand holds a 30 mm radius from above, not 25 mm) and this tall.
TOP_GRASP_MIN_ACROSS_M = 0.060
TOP_GRASP_MIN_HEIGHT_M = 0.030


@dataclass(frozen=True)
class GraspObject:
    """An upright object as a skill sees it: the centre of its base on the table, its height and half width [m].

    A box also gives its footprint (edges along its own x and y) and its yaw, so the palm can lie on a face;
    without them an object is grasped as a cylinder of `half_width_m`.
    """

    name: str
    base_m: tuple[float, float, float]
    height_m: float
    half_width_m: float
    shape: Literal["cylinder", "box"] = "cylinder"
    footprint_m: tuple[float, float] | None = None
    yaw_rad: float = 0.0

    @classmethod
    def box(
        cls, name: str, base_m: tuple[float, float, float], size_m: tuple[float, float, float], yaw_rad: float
    ) -> GraspObject:
        """A box of edges `size_m` (its x, its y, height) turned by `yaw_rad`, its half width the narrower side's."""
        width, depth, height = size_m
        return cls(name, base_m, height, min(width, depth) / 2.0, "box", (width, depth), yaw_rad)

    @classmethod
    def declared(
        cls, config: ObjectConfig, xy_m: tuple[float, float] | None = None, yaw_rad: float | None = None
    ) -> GraspObject:
        """A `world.objects` declaration as the skills plan for it, standing at `xy_m` (default: where declared),
        a box turned by `yaw_rad` (default: its declared yaw)."""
        x, y = config.position_xy_m if xy_m is None else xy_m
        base = (x, y, TABLE_TOP_Z_M)
        if config.shape == "box":
            assert config.size_m is not None
            return cls.box(config.name, base, config.size_m, config.yaw_rad if yaw_rad is None else yaw_rad)
        assert config.radius_m is not None and config.height_m is not None
        return cls(config.name, base, config.height_m, config.radius_m)

    @property
    def from_above(self) -> bool:
        """Whether the hand grasps it from above (too low for the side grasp to keep its fingers off the table)."""
        return self.height_m < SIDE_GRASP_MIN_HEIGHT_M

    @property
    def top_m(self) -> FloatArray:
        """The middle of its top face [m, world]."""
        x, y, z = self.base_m
        return np.array([x, y, z + self.height_m])

    @classmethod
    def from_state(cls, state: ObjectState, half_width_m: float = 0.03, height_m: float = 0.14) -> GraspObject:
        """As the backend sees it standing; a shape it does not tell is a cylinder of the given size."""
        x, y, z = state.position_m
        if state.size_m is None:
            return cls(state.name, (x, y, z - height_m / 2.0), height_m, half_width_m)
        width, depth, height = state.size_m
        base = (x, y, z - height / 2.0)
        if state.shape == "box":
            return cls.box(state.name, base, (width, depth, height), state.yaw_rad)
        return cls(state.name, base, height, max(width, depth) / 2.0)

    @property
    def centre_m(self) -> FloatArray:
        x, y, z = self.base_m
        return np.array([x, y, z + self.height_m / 2.0])

    def across_m(self, heading_rad: float) -> float:
        """The object's extent across a horizontal heading (what the closing fingers span) [m]."""
        return 2.0 * self.depth_m(heading_rad + math.pi / 2.0)

    def depth_m(self, heading_rad: float) -> float:
        """Half the object's extent along a horizontal heading: how far its face is from its centre there."""
        if self.shape != "box" or self.footprint_m is None:
            return self.half_width_m
        turn = heading_rad - self.yaw_rad
        return float(abs(math.cos(turn)) * self.footprint_m[0] + abs(math.sin(turn)) * self.footprint_m[1]) / 2.0


def _wrapped(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def approach_headings(side: Side, item: GraspObject) -> list[float]:
    """The headings (palm normal's yaw, world) worth trying for `item` with `side`, most natural first."""
    default = DEFAULT_HEADING_RAD[side]
    sense = FRONTWARD_SENSE[side]
    if item.shape != "box" or item.footprint_m is None:
        return [_wrapped(default + sense * math.radians(turn)) for turn in CYLINDER_TURNS_DEG]
    normals = [_wrapped(item.yaw_rad + quarter * math.pi / 2.0) for quarter in range(4)]
    oblique = [_wrapped(normal + sign * math.radians(BOX_OBLIQUE_TURN_DEG)) for normal in normals for sign in (1, -1)]
    square = _nearest_first(default, sense, normals, BOX_TURN_LIMIT_DEG)
    narrow = [heading for heading in oblique if item.across_m(heading) <= MAX_ACROSS_M + 1e-9]
    return square + _nearest_first(default, sense, narrow, OBLIQUE_TURN_LIMIT_DEG)


def _nearest_first(default: float, sense: float, headings: list[float], limit_deg: float) -> list[float]:
    """The headings within `limit_deg` of the default; nearest it first, of two as near the frontward one."""
    turns = [(_wrapped(heading - default) * sense, heading) for heading in headings]
    kept = [(turn, heading) for turn, heading in turns if abs(turn) <= math.radians(limit_deg)]
    return [heading for _, heading in sorted(kept, key=lambda pair: (round(abs(pair[0]), 6), -pair[0]))]


def grasp_rotation(side: Side, heading_rad: float, from_above: bool = False) -> FloatArray:
    """The grasp frame turned about the vertical so the palm's normal points along `heading_rad`; `from_above`:
    then tilted a quarter turn about the fingers, the palm's normal pointing down (the fingers stay on their line)."""
    turn = heading_rad - DEFAULT_HEADING_RAD[side]
    cos, sin = math.cos(turn), math.sin(turn)
    about_z = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
    rotation = np.asarray(about_z @ GRASP_ROTATION[side])
    if not from_above:
        return rotation
    normal = rotation[:, 0]
    axis = np.cross(normal, [0.0, 0.0, -1.0])  # horizontal, along the fingers' line: the palm turns face down
    axis /= np.linalg.norm(axis)
    cross = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    quarter_turn = np.eye(3) + cross + cross @ cross  # Rodrigues' formula at 90 degrees
    return np.asarray(quarter_turn @ rotation)


def _extent_problem(what: str, across_m: float, low: float) -> str | None:
    if across_m < low - 1e-9:
        return f"{what} {1000 * across_m:.0f} mm across is narrower than the hand closes on ({1000 * low:.0f} mm)"
    if across_m > MAX_ACROSS_M + 1e-9:
        widest = 1000 * MAX_ACROSS_M
        return f"{what} {1000 * across_m:.0f} mm across is wider than the hand closes across ({widest:.0f} mm)"
    return None


def graspable_problem(config: ObjectConfig) -> str | None:
    """Why no grasp holds a declared object (None: one may), from its size alone: where it stands is the planner's.

    Taller than `SIDE_GRASP_MIN_HEIGHT_M`: the side grasp, across `SIDE_GRASP_MIN_ACROSS_M`..`MAX_ACROSS_M`; lower:
    from above, at least `TOP_GRASP_MIN_HEIGHT_M` tall and `TOP_GRASP_MIN_ACROSS_M`..`MAX_ACROSS_M` across. A box
    needs one face (square or oblique) whose width across the fingers is in range.
    """
    item = GraspObject.declared(config)
    height_m = item.height_m
    if item.from_above and height_m < TOP_GRASP_MIN_HEIGHT_M - 1e-9:
        return (
            f"{config.name} is {1000 * height_m:.0f} mm tall: too low to grasp (from above it must be at least "
            f"{1000 * TOP_GRASP_MIN_HEIGHT_M:.0f} mm; the side grasp needs {1000 * SIDE_GRASP_MIN_HEIGHT_M:.0f} mm)"
        )
    low = TOP_GRASP_MIN_ACROSS_M if item.from_above else SIDE_GRASP_MIN_ACROSS_M
    way = "from above" if item.from_above else "from the side"
    what = f"{config.name} ({way}, {1000 * height_m:.0f} mm tall):"
    if item.shape != "box":
        problem = _extent_problem(what, 2.0 * item.half_width_m, low)
        return None if problem is None else f"{problem}; no grasp holds it"
    problems = [_extent_problem(what, item.across_m(heading), low) for heading in _box_headings(item)]
    if any(problem is None for problem in problems):
        return None
    narrowest = min(item.across_m(heading) for heading in _box_headings(item))
    widest = max(item.across_m(heading) for heading in _box_headings(item))
    return (
        f"{what} no face of it is {1000 * low:.0f}..{1000 * MAX_ACROSS_M:.0f} mm across the fingers "
        f"(its widths across them: {1000 * narrowest:.0f}..{1000 * widest:.0f} mm); no grasp holds it"
    )


def _box_headings(item: GraspObject) -> list[float]:
    """Every square and oblique heading of a box (either arm's), for what its faces measure across."""
    normals = [item.yaw_rad + quarter * math.pi / 2.0 for quarter in range(4)]
    return normals + [normal + sign * math.radians(BOX_OBLIQUE_TURN_DEG) for normal in normals for sign in (1, -1)]
