"""The object leaves plan for the object the scenario declares: its shape, size and yaw, unless the node says."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from nicol.app.runner import ScenarioRun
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


def test_a_declared_cylinder_gives_its_size_and_the_node_s_own_values_win(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    item = _planned(tmp_path, monkeypatch, "mug", "0.5, 0.3")
    assert (item.shape, item.height_m, item.half_width_m) == ("cylinder", 0.1, 0.035)
    given = _planned(tmp_path / "given", monkeypatch, "mug", "0.5, 0.3", ", height_m: 0.12, radius_m: 0.03")
    assert (given.height_m, given.half_width_m) == (0.12, 0.03)
