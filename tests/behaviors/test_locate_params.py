"""`locate`'s options in a scenario: near, region, eye, min_confidence, and the perception record in the log."""

from __future__ import annotations

from pathlib import Path

from nicol.app.runner import ScenarioRun

SCENARIO = """\
scenario: find the green box
tick_rate_hz: 20
world:
  objects:
    - {name: grasp_object, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.03, height_m: 0.14}
    - {name: green_box, shape: box, position_xy_m: [0.45, 0.3], size_m: [0.06, 0.06, 0.1],
       top_colour_rgb: [0.1, 0.7, 0.2], bottom_colour_rgb: [0.1, 0.7, 0.2]}
tree:
  sequence:
    - locate: {object: green_box, near: [0.4, 0.3], region: left, eye: right, min_confidence: MIN}
"""


def _run(tmp_path: Path, min_confidence: str) -> tuple[str, list[dict[str, object]], object]:
    path = tmp_path / "scenario.yaml"
    path.write_text(SCENARIO.replace("MIN", min_confidence), encoding="utf-8")
    with ScenarioRun(path) as run:
        summary = run.run()
        records = [event.fields for event in run.events.events if event.kind == "perception"]
        found = run.blackboard.get("object_position") if run.blackboard.has("object_position") else None
        return summary.status, records, found


def test_locate_writes_the_position_and_a_perception_record(tmp_path: Path) -> None:
    status, records, position = _run(tmp_path, "0.5")
    assert status == "success"
    assert isinstance(position, list) and abs(position[0] - 0.45) < 0.006 and abs(position[1] - 0.3) < 0.006
    (record,) = records
    assert record["object"] == "green_box" and record["pipeline"] == "describe" and record["found"] is True
    assert record["position_m"] == position and float(record["confidence"]) > 0.5  # type: ignore[arg-type]
    assert record["candidates"]


def test_min_confidence_refuses_a_less_sure_answer(tmp_path: Path) -> None:
    status, records, position = _run(tmp_path, "1.0")
    assert status == "failure" and position is None
    (record,) = records
    assert record["refused"] and "sure" in str(record["refused"])
