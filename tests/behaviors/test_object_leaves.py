"""The object leaves plan for the object the scenario declares: its shape, size and yaw, unless the node says."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from nicol.app.runner import ScenarioRun
from nicol.config.loader import ConfigFileError
from nicol.skills.grasp_poses import GraspObject

SCENARIO = """\
scenario: declared sizes
tick_rate_hz: 20
world:
  objects:
    - {name: tea_box, shape: box, position_xy_m: [0.5, -0.3], yaw_rad: 0.4, size_m: [0.05, 0.07, 0.11],
       top_colour_rgb: [0.1, 0.7, 0.2], bottom_colour_rgb: [0.1, 0.7, 0.2]}
    - {name: mug, shape: cylinder, position_xy_m: [0.5, 0.3], radius_m: 0.035, height_m: 0.1,
       top_colour_rgb: [0.9, 0.8, 0.1], bottom_colour_rgb: [0.9, 0.8, 0.1]}
tree:
  pick_up: {arm: auto, object: OBJECT, at: [AT]EXTRA}
"""


def _planned(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, at: str, extra: str = "") -> GraspObject:
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "sizes.yaml"
    path.write_text(SCENARIO.replace("OBJECT", name).replace("AT", at).replace("EXTRA", extra), encoding="utf-8")
    seen: list[GraspObject] = []
    with ScenarioRun(path, output_dir=tmp_path / "out") as run:
        original = run.skills.grasping.pick_up

        def pick_up(side: Any, item: GraspObject) -> Any:
            seen.append(item)
            return original(side, item)

        monkeypatch.setattr(run.skills.grasping, "pick_up", pick_up)
        run.tick()
    assert len(seen) == 1
    return seen[0]


def test_a_declared_box_is_planned_as_that_box(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    item = _planned(tmp_path, monkeypatch, "tea_box", "0.5, -0.3")
    assert (item.shape, item.footprint_m, item.yaw_rad, item.height_m) == ("box", (0.05, 0.07), 0.4, 0.11)
    assert item.half_width_m == pytest.approx(0.025)


def test_a_declared_cylinder_gives_its_size_and_the_node_may_only_repeat_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    item = _planned(tmp_path, monkeypatch, "mug", "0.5, 0.3")
    assert (item.shape, item.height_m, item.half_width_m) == ("cylinder", 0.1, 0.035)
    given = _planned(tmp_path / "given", monkeypatch, "mug", "0.5, 0.3", ", height_m: 0.1, radius_m: 0.035")
    assert (given.height_m, given.half_width_m) == (0.1, 0.035)
    with pytest.raises(ConfigFileError, match=re.escape("height_m 0.12 m disagrees with world.objects 'mug'")):
        _planned(tmp_path / "other", monkeypatch, "mug", "0.5, 0.3", ", height_m: 0.12")


def _run_records(tmp_path: Path, tree: str, blackboard: str = "") -> list[Any]:
    path = tmp_path / "cup.yaml"
    path.write_text(
        "scenario: a declared cup\ntick_rate_hz: 20\n" + blackboard + "world:\n  objects:\n"
        "    - {name: cup, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.035, height_m: 0.12}\n"
        "tree:\n  " + tree + "\n",
        encoding="utf-8",
    )
    with ScenarioRun(path, output_dir=tmp_path / "out") as run:
        run.run()
        return list(run.events.events)


def test_the_record_says_the_size_planned_with_and_the_way_in_taken(tmp_path: Path) -> None:
    """A declared 0.12 m / 0.035 m cup was logged with the node's defaults (0.14 m / 0.03 m) as if they were used."""
    events = _run_records(tmp_path, "pick_up: {object: cup, at: [0.5, -0.3]}")
    (start,) = [event.fields for event in events if event.kind == "leaf_start"]
    assert start["params"]["height_m"] is None and start["params"]["radius_m"] is None  # none written
    assert start["planned_for"] == {
        "name": "cup",
        "shape": "cylinder",
        "height_m": 0.12,
        "radius_m": 0.035,
        "at": [0.5, -0.3],
        "grasp": "from the side",
    }
    (end,) = [event.fields for event in events if event.kind == "leaf_end"]
    assert end["status"] == "succeeded", end["reason"]
    approach = end["approach"]
    assert approach["object"] == "cup" and approach["grasp"] == "from the side"
    assert {"heading_deg", "down_beside", "pre_grasp_m", "ik_branch", "round_the_objects"} <= set(approach)


def test_a_key_s_size_that_disagrees_fails_the_node_with_the_same_reason(tmp_path: Path) -> None:
    events = _run_records(tmp_path, "pick_up: {object: cup, at: [0.5, -0.3], height_m: $h}", "blackboard: {h: 0.14}\n")
    (end,) = [event.fields for event in events if event.kind == "leaf_end"]
    assert end["status"] == "failed" and "approach" not in end
    assert end["reason"] == (
        "height_m 0.14 m disagrees with world.objects 'cup' (0.12 m tall); leave it out: the declared size is used"
    )
