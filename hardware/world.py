"""The world a scenario declares: the objects on the table and the person across it, on every backend alike.

The simulator builds these as bodies; the real and the emulated robot need them too (where an object stands, what
the person does), so the schema belongs to no backend. Typed models checked on load (positions on the table,
positive sizes and speeds); YAML files are read through `nicol.config.loader`, which turns a failed check
into `file:line:col: field: message`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from nicol.hardware.model.parts import Side
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M
from nicol.hardware.phrases import spoken_words

Vector3 = tuple[float, float, float]
Rgb = tuple[float, float, float]

# Where the person expects each robot hand to offer an object: in front of it, on its own side [m, world].
HANDOVER_ZONE_CENTRES_M: dict[Side, Vector3] = {"right": (0.75, -0.25, 1.05), "left": (0.75, 0.25, 1.05)}
GRAB_REACH_M = 0.09  # the person's hand grabs an object whose centre is this close to it [m]
HEAD_SPEED_M_S = 0.5  # how fast the person moves their head [m/s]


class StrictModel(BaseModel):
    """A configuration model: unknown fields are mistakes, and a loaded value never changes."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _check_rgb(colour: Rgb) -> Rgb:
    if not all(0.0 <= channel <= 1.0 for channel in colour):
        raise ValueError("colour channels must be between 0 and 1")
    return colour


class ChessboardConfig(StrictModel):
    """A calibration chessboard printed on a box's top face: `squares` (along the box's x, along its y) of
    `square_m` each, black and white, centred; the rest of the box is white. Its inner corners, where a calibration
    finds them, come from `board_corners_m`."""

    squares: tuple[int, int] = Field(description="squares along the box's x and along its y")
    square_m: float = Field(gt=0.005, le=0.2, description="edge of one square [m]")

    @field_validator("squares")
    @classmethod
    def _enough_squares(cls, squares: tuple[int, int]) -> tuple[int, int]:
        if not all(3 <= count <= 32 for count in squares):
            raise ValueError("a chessboard has 3 to 32 squares each way")
        return squares

    @property
    def inner_corners(self) -> tuple[int, int]:
        """What `cv2.findChessboardCorners` is asked for: inner corners along x and along y."""
        return self.squares[0] - 1, self.squares[1] - 1


class ObjectConfig(StrictModel):
    """An object on the table: a cylinder (two colours: top and bottom half) or a box (a calibration board where it
    carries a `chessboard`)."""

    name: str = Field(min_length=1)
    shape: Literal["cylinder", "box"]
    position_xy_m: tuple[float, float] = Field(description="where it stands on the table [m, world x y]")
    yaw_rad: float = 0.0
    radius_m: float | None = Field(None, gt=0, le=0.2, description="cylinder radius [m]")
    height_m: float | None = Field(None, gt=0, le=0.5, description="cylinder height [m]")
    size_m: Vector3 | None = Field(None, description="box edge lengths x y z [m]")
    mass_kg: float = Field(0.1, gt=0, le=5.0)
    friction: float = Field(1.0, gt=0)
    top_colour_rgb: Rgb = (0.85, 0.1, 0.1)
    bottom_colour_rgb: Rgb = (0.1, 0.25, 0.85)
    chessboard: ChessboardConfig | None = Field(None, description="a box only: the board printed on its top")

    _colours = field_validator("top_colour_rgb", "bottom_colour_rgb")(_check_rgb)

    @field_validator("size_m")
    @classmethod
    def _positive_size(cls, size: Vector3 | None) -> Vector3 | None:
        if size is not None and not all(0 < edge <= 0.5 for edge in size):
            raise ValueError("box edges must be positive and at most 0.5 m")
        return size

    @model_validator(mode="after")
    def _shape_fields(self) -> ObjectConfig:
        if self.shape == "cylinder" and (self.radius_m is None or self.height_m is None):
            raise ValueError("a cylinder needs radius_m and height_m")
        if self.shape == "box" and self.size_m is None:
            raise ValueError("a box needs size_m")
        if self.chessboard is not None:
            if self.shape != "box" or self.size_m is None:
                raise ValueError("a chessboard is printed on a box")
            board = self.chessboard
            across = (board.squares[0] * board.square_m, board.squares[1] * board.square_m)
            if across[0] > self.size_m[0] + 1e-9 or across[1] > self.size_m[1] + 1e-9:
                raise ValueError(
                    f"the chessboard ({across[0]:.3f} x {across[1]:.3f} m) does not fit on the box's top "
                    f"({self.size_m[0]} x {self.size_m[1]} m)"
                )
        x, y = self.position_xy_m
        reach = self.footprint_radius_m
        if not (TABLE_X_RANGE_M[0] + reach <= x <= TABLE_X_RANGE_M[1] - reach):
            raise ValueError(f"position_xy_m x = {x} m is off the table (x must be within {TABLE_X_RANGE_M} m)")
        if not (TABLE_Y_RANGE_M[0] + reach <= y <= TABLE_Y_RANGE_M[1] - reach):
            raise ValueError(f"position_xy_m y = {y} m is off the table (y must be within {TABLE_Y_RANGE_M} m)")
        return self

    @property
    def footprint_radius_m(self) -> float:
        if self.shape == "cylinder":
            assert self.radius_m is not None
            return self.radius_m
        assert self.size_m is not None
        return 0.5 * max(self.size_m[0], self.size_m[1])

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the sphere around the object's centre that holds all of it [m]."""
        if self.shape == "cylinder":
            assert self.radius_m is not None
            return math.hypot(self.radius_m, self.object_height_m / 2.0)
        assert self.size_m is not None
        return 0.5 * math.hypot(*self.size_m)

    @property
    def object_height_m(self) -> float:
        if self.shape == "cylinder":
            assert self.height_m is not None
            return self.height_m
        assert self.size_m is not None
        return self.size_m[2]


def calibration_board(
    name: str = "calibration_board",
    position_xy_m: tuple[float, float] = (0.5, 0.0),
    squares: tuple[int, int] = (8, 6),
    square_m: float = 0.03,
    yaw_rad: float = 0.0,
    margin_m: float = 0.02,
    thickness_m: float = 0.004,
) -> ObjectConfig:
    """A chessboard lying flat on the table: a thin white box with the squares printed on its top."""
    size = (squares[0] * square_m + 2 * margin_m, squares[1] * square_m + 2 * margin_m, thickness_m)
    white = (1.0, 1.0, 1.0)
    return ObjectConfig(
        name=name,
        shape="box",
        position_xy_m=position_xy_m,
        yaw_rad=yaw_rad,
        size_m=size,
        mass_kg=0.2,
        top_colour_rgb=white,
        bottom_colour_rgb=white,
        chessboard=ChessboardConfig(squares=squares, square_m=square_m),
    )


def board_corner_offsets_m(item: ObjectConfig) -> list[tuple[float, float]]:
    """A board's inner corners in the box's frame (x, y on its top face [m]), row by row: x fastest, then y."""
    if item.chessboard is None:
        raise ValueError(f"{item.name!r} carries no chessboard")
    board = item.chessboard
    columns, rows = board.inner_corners
    x0 = -(columns - 1) / 2.0 * board.square_m
    y0 = -(rows - 1) / 2.0 * board.square_m
    return [(x0 + i * board.square_m, y0 + j * board.square_m) for j in range(rows) for i in range(columns)]


def board_corners_m(item: ObjectConfig) -> list[Vector3]:
    """A board's inner corners in the world [m] as it stands where declared (flat on the table, turned by its yaw),
    in `board_corner_offsets_m`'s order: the points a calibration pairs with the corners found in a frame."""
    offsets = board_corner_offsets_m(item)
    assert item.size_m is not None
    cos, sin = math.cos(item.yaw_rad), math.sin(item.yaw_rad)
    x, y = item.position_xy_m
    top_z = TABLE_TOP_Z_M + item.size_m[2]
    return [(x + cos * dx - sin * dy, y + sin * dx + cos * dy, top_z) for dx, dy in offsets]


def unique_object_names(objects: list[ObjectConfig]) -> list[ObjectConfig]:
    """The objects as given; ValueError when two share a name (a node names an object by it)."""
    names = [item.name for item in objects]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(f"object names must be unique: {', '.join(twice)} used twice")
    return objects


def default_objects() -> list[ObjectConfig]:
    """What stands on the table when a scenario declares nothing: the grasp object."""
    return [grasp_object()]


def grasp_object(position_xy_m: tuple[float, float] = (0.55, -0.35), name: str = "grasp_object") -> ObjectConfig:
    """The paper's grasp object: an upright cylinder, red on top and blue below, sized for the RH8D's grip."""
    return ObjectConfig(
        name=name, shape="cylinder", position_xy_m=position_xy_m, radius_m=0.03, height_m=0.14, mass_kg=0.12
    )


PersonAction = Literal["move_hand", "reach_handover", "grab", "pull", "release", "withdraw", "move_head", "wait"]
PersonParameter = Literal["to_m", "distance_m", "speed_m_s"]


@dataclass(frozen=True)
class PersonActionInfo:
    """What one action of the person's script does, the parameters it takes and whether its step lasts until the
    hand has arrived (else the step is done as soon as it starts)."""

    what: str
    parameters: tuple[PersonParameter, ...] = ()
    until_hand_arrives: bool = False


# The one home of what the simulated person can do: its script's checks, the simulator and the docs read it.
PERSON_ACTIONS: dict[PersonAction, PersonActionInfo] = {
    "move_hand": PersonActionInfo("move the hand to a point", ("to_m", "speed_m_s"), until_hand_arrives=True),
    "reach_handover": PersonActionInfo(
        "reach for the object a robot hand offers in its handover zone, else to the zone of the hand that holds one "
        "(the right hand's when none does)",
        ("speed_m_s",),
        until_hand_arrives=True,
    ),
    "grab": PersonActionInfo(
        f"close the hand on the nearest object whose centre is within {GRAB_REACH_M} m of it (nothing within reach: "
        "nothing happens), holding it with `grip_force_n`"
    ),
    "pull": PersonActionInfo(
        "draw the hand back toward its rest position by `distance_m`", ("distance_m", "speed_m_s"), True
    ),
    "release": PersonActionInfo("let go of what the hand holds"),
    "withdraw": PersonActionInfo("move the hand back to `hand_rest_m`", ("speed_m_s",), until_hand_arrives=True),
    "move_head": PersonActionInfo(
        f"move the head to a point at {HEAD_SPEED_M_S} m/s (the step does not wait)", ("to_m",)
    ),
    "wait": PersonActionInfo("nothing: a step that only waits for its trigger"),
}
assert set(PERSON_ACTIONS) == set(get_args(PersonAction)), "every action of PersonAction needs its PERSON_ACTIONS entry"


class PersonStep(StrictModel):
    """One thing the simulated person does, and when.

    Triggers (all given must hold; steps run in order, each after the previous finished; none given: at once):
    `at_s` sim time reached, `after_s` seconds since the previous step ended, `robot_says` the robot has started
    saying this phrase since the previous step began (so a phrase said again starts a new round; matched by
    `nicol.hardware.phrases`), `robot_hand_in_zone` a robot hand is inside its handover zone.
    """

    action: PersonAction = Field(description="what the person does (see the actions)")
    at_s: float | None = Field(None, ge=0, description="start once the sim time has reached this [s]")
    after_s: float | None = Field(None, ge=0, description="start this long after the previous step ended [s]")
    robot_says: str | None = Field(
        None, description="start once the robot has started saying this phrase since the previous step began"
    )
    robot_hand_in_zone: bool = Field(False, description="start only while a robot hand is inside its handover zone")
    to_m: Vector3 | None = Field(None, description="target for move_hand / move_head [m, world]")
    distance_m: float = Field(0.25, gt=0, description="how far `pull` draws the hand back [m]")
    speed_m_s: float | None = Field(
        None, gt=0, description="hand speed for this step [m/s] (default: the person's `hand_speed_m_s`)"
    )

    @field_validator("robot_says")
    @classmethod
    def _has_words(cls, phrase: str | None) -> str | None:
        if phrase is not None and not spoken_words(phrase):
            raise ValueError("robot_says needs a word to listen for (punctuation and case do not count)")
        return phrase

    @model_validator(mode="after")
    def _parameters(self) -> PersonStep:
        takes = PERSON_ACTIONS[self.action].parameters
        unused = [name for name in get_args(PersonParameter) if name in self.model_fields_set and name not in takes]
        if unused:
            uses = ", ".join(takes) or "no parameters"
            raise ValueError(f"{self.action} does not use {', '.join(unused)} (it takes {uses})")
        if "to_m" in takes and self.to_m is None:
            raise ValueError(f"{self.action} needs to_m")
        return self


class PersonConfig(StrictModel):
    """The person across the table: a head for gaze and a hand that reaches, grabs and pulls."""

    enabled: bool = Field(True, description="false: the simulator puts no person at the table")
    head_position_m: Vector3 = Field((1.35, -0.1, 1.45), description="where the head starts [m, world]")
    hand_rest_m: Vector3 = Field(
        (1.2, -0.3, 0.95), description="where the hand starts and `withdraw` takes it [m, world]"
    )
    hand_speed_m_s: float = Field(0.35, gt=0, le=3.0, description="the hand's speed where a step sets none [m/s]")
    grip_force_n: float = Field(25.0, gt=0, description="how hard the person's hand holds and pulls [N]")
    handover_zone_centre_m: Vector3 | None = Field(
        None,
        description="one handover zone for both robot hands [m, world]; unset: one in front of each hand, on its side",
    )
    handover_zone_radius_m: float = Field(
        0.15, gt=0, description="a robot hand this close to its zone's centre is in the zone [m]"
    )
    script: list[PersonStep] = Field(default_factory=list, description="what the person does, step by step")

    def handover_zone_m(self, side: Side) -> Vector3:
        """Where the person expects the robot's `side` hand to offer an object."""
        return self.handover_zone_centre_m or HANDOVER_ZONE_CENTRES_M[side]

    @field_validator("head_position_m", "hand_rest_m")
    @classmethod
    def _across_the_table(cls, position: Vector3) -> Vector3:
        if position[0] <= TABLE_X_RANGE_M[1] - 0.3:
            raise ValueError(f"the person stands across the table: x must be beyond {TABLE_X_RANGE_M[1] - 0.3} m")
        return position
