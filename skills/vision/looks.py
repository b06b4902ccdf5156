"""What a declared object looks like: its shape, size and colours, from the scenario's declaration.

The scenario declares each object (`world.objects`: shape, size, top and bottom colour); on the robot the same
declarations describe the real objects. Beside one object's looks, the others declared tell what a blob of its
colours may be instead: another object that shares a colour (a rival), the colour that would make a blob another
object's part (a partner), and the colours of other objects that stand in front of it (foreign).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

from nicol.skills.vision.detector import VisionError
from nicol.skills.vision.segmentation import rgb_tuple, same_colour, segmentable


class ObjectDeclaration(Protocol):
    """A declared object as a scenario's `world.objects` gives it (the fields of the world's ObjectConfig)."""

    @property
    def name(self) -> str: ...
    @property
    def shape(self) -> str: ...
    @property
    def radius_m(self) -> float | None: ...
    @property
    def height_m(self) -> float | None: ...
    @property
    def size_m(self) -> tuple[float, float, float] | None: ...
    @property
    def yaw_rad(self) -> float: ...
    @property
    def top_colour_rgb(self) -> tuple[float, float, float]: ...
    @property
    def bottom_colour_rgb(self) -> tuple[float, float, float]: ...


@dataclass(frozen=True)
class ObjectLooks:
    """What a declared object looks like: shape, size and the colours a camera sees.

    A cylinder shows its top colour on its upper half and its bottom colour on the lower half; a box shows one
    colour all over, its bottom colour (as the simulator paints a box and as the paper's objects are made).
    """

    name: str
    shape: Literal["cylinder", "box"]
    height_m: float
    radius_m: float = 0.0
    size_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    top_colour_rgb: tuple[float, float, float] = (0.85, 0.1, 0.1)
    bottom_colour_rgb: tuple[float, float, float] = (0.1, 0.25, 0.85)

    @classmethod
    def from_declaration(cls, item: ObjectDeclaration) -> ObjectLooks:
        """From a `world.objects` entry (the scenario's declaration, ObjectConfig's fields)."""
        top, bottom = rgb_tuple(item.top_colour_rgb), rgb_tuple(item.bottom_colour_rgb)
        if item.shape == "box":
            if item.size_m is None:
                raise VisionError(f"object {item.name!r}: a box needs size_m")
            x, y, z = (float(v) for v in item.size_m)
            return cls(
                item.name,
                "box",
                z,
                size_m=(x, y, z),
                yaw_rad=float(item.yaw_rad),
                top_colour_rgb=top,
                bottom_colour_rgb=bottom,
            )
        if item.height_m is None or item.radius_m is None:
            raise VisionError(f"object {item.name!r}: a cylinder needs radius_m and height_m")
        return cls(
            item.name,
            "cylinder",
            float(item.height_m),
            radius_m=float(item.radius_m),
            top_colour_rgb=top,
            bottom_colour_rgb=bottom,
        )

    def parts(self) -> list[tuple[tuple[float, float, float], float, float]]:
        """(colour, lowest z, highest z above the table [m]) of each differently coloured part."""
        h = self.height_m
        if self.shape == "box" or same_colour(self.top_colour_rgb, self.bottom_colour_rgb):
            return [(self.bottom_colour_rgb, 0.0, h)]
        return [(self.bottom_colour_rgb, 0.0, h / 2.0), (self.top_colour_rgb, h / 2.0, h)]

    @property
    def footprint_radius_m(self) -> float:
        return self.radius_m if self.shape == "cylinder" else 0.5 * math.hypot(self.size_m[0], self.size_m[1])

    @property
    def bounding_radius_m(self) -> float:
        return math.hypot(self.footprint_radius_m, self.height_m / 2.0)

    def description(self) -> tuple[object, ...]:
        """Two objects with equal descriptions cannot be told apart by looking."""
        colours = tuple(tuple(round(c, 3) for c in colour) for colour, _, _ in self.parts())
        size = (round(self.radius_m, 4),) if self.shape == "cylinder" else tuple(round(v, 4) for v in self.size_m)
        return (self.shape, round(self.height_m, 4), size, colours)


def partner_colours(looks: ObjectLooks, others: Sequence[ObjectLooks]) -> list[tuple[float, float, float]]:
    """The colours that, beside one of this object's colours, would make another declared object."""
    own = [colour for colour, _, _ in looks.parts()]
    partners: list[tuple[float, float, float]] = []
    for other in others:
        colours = [colour for colour, _, _ in other.parts()]
        if len(colours) != 2 or other.description() == looks.description():
            continue
        for mine, theirs in ((colours[0], colours[1]), (colours[1], colours[0])):
            mine_is_own = any(same_colour(mine, c) for c in own)
            theirs_is_new = not any(same_colour(theirs, c) for c in [*own, *partners])
            if mine_is_own and theirs_is_new and segmentable(theirs):
                partners.append(theirs)
    return partners


def rivals(looks: ObjectLooks, others: Sequence[ObjectLooks]) -> list[ObjectLooks]:
    """The other declared objects that have one of this object's colours (and another description): a blob of that
    colour may be theirs."""
    own = [colour for colour, _, _ in looks.parts()]
    return [
        other
        for other in others
        if other.description() != looks.description()
        and any(same_colour(colour, mine) for colour, _, _ in other.parts() for mine in own)
    ]


def foreign_colours(looks: ObjectLooks, others: Sequence[ObjectLooks]) -> list[tuple[float, float, float]]:
    """The other declared objects' colours that this object has not: where they show, one of those stands in front
    of it (or beside it, where this one does not reach)."""
    own = [colour for colour, _, _ in looks.parts()]
    foreign: list[tuple[float, float, float]] = []
    for other in others:
        for colour, _, _ in other.parts():
            if segmentable(colour) and not any(same_colour(colour, known) for known in [*own, *foreign]):
                foreign.append(colour)
    return foreign
