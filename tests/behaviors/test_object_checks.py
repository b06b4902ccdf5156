"""Declared objects at check: a size a node repeats must be the declaration's, and an object a node grasps must be
one a grasp holds, each refused at its line before anything moves."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.behaviors.scenario import load_scenario
from nicol.config.loader import ConfigFileError

Write = Callable[..., Path]
WORLD = (
    "scenario: s\nblackboard: {p: [0.5, -0.3]}\nworld:\n  objects:\n"
    "    - {name: cup, shape: cylinder, position_xy_m: [0.55, -0.35], radius_m: 0.035, height_m: 0.12}\n"
    "    - {name: pen, shape: cylinder, position_xy_m: [0.5, 0.3], radius_m: 0.006, height_m: 0.14}\n"
    "    - {name: tray, shape: box, position_xy_m: [0.4, 0.0], size_m: [0.3, 0.2, 0.03]}\n"
    "tree:\n  sequence:\n"
)


def _errors(path: Path) -> list[str]:
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path)
    return [f"{issue.line}:{issue.column}: {issue.field}: {issue.message}" for issue in caught.value.issues]


def test_a_size_the_node_repeats_must_be_the_declared_one(write: Write) -> None:
    load_scenario(write(WORLD + "    - pick_up: {object: cup, at: $p, height_m: 0.12, radius_m: 0.035}\n"))
    path = write(
        WORLD + "    - pick_up: {object: cup, at: $p, height_m: 0.14}\n"
        "    - grasp: {object: cup, at: $p, radius_m: 0.03}\n"
        "    - can_reach: {object: tray, at: $p, radius_m: 0.03}\n"
    )
    assert _errors(path) == [
        "10:38: tree.sequence[0].pick_up.height_m: height_m 0.14 m disagrees with world.objects 'cup' (0.12 m tall); "
        "leave it out: the declared size is used",
        "11:36: tree.sequence[1].grasp.radius_m: radius_m 0.03 m disagrees with world.objects 'cup' (radius 0.035 m); "
        "leave it out: the declared size is used",
        "12:41: tree.sequence[2].can_reach.radius_m: radius_m: 'tray' is a box (size_m [0.3, 0.2, 0.03]); leave it "
        "out: the declared size is used",
    ]


def test_an_object_no_grasp_holds_is_refused_at_its_declaration_when_a_node_grasps_it(
    write: Write, capsys: pytest.CaptureFixture[str]
) -> None:
    load_scenario(write(WORLD + "    - can_reach: {object: pen, at: $p}\n    - can_reach: {object: tray, at: $p}\n"))
    path = write(
        WORLD + "    - pick_up: {object: pen, at: $p}\n"
        "    - reach: {object: pen, at: $p}\n"
        "    - grasp: {object: tray, at: $p}\n"
    )
    assert _errors(path) == [
        "6:7: world.objects[1]: pen (from the side, 140 mm tall): 12 mm across is narrower than the hand closes on "
        "(30 mm); no grasp holds it (`pick_up` at line 10 grasps it)",
        "7:7: world.objects[2]: tray (from above, 30 mm tall): no face of it is 60..90 mm across the fingers (its "
        "widths across them: 200..360 mm); no grasp holds it (`grasp` at line 12 grasps it)",
    ]
    assert main(["check", str(path)]) == 2
    assert "world.objects[1]: pen (from the side" in capsys.readouterr().err


def test_a_mug_is_graspable(write: Write) -> None:
    mug = "    - {name: mug, shape: cylinder, position_xy_m: [0.55, -0.35], radius_m: 0.035, height_m: 0.07}\n"
    load_scenario(
        write(
            WORLD.replace("world:\n  objects:\n", "world:\n  objects:\n" + mug)
            + "    - pick_up: {object: mug, at: $p}\n"
        )
    )
