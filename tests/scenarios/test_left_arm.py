"""Either arm, with no extra settings: a left-arm handover, and `arm: auto` choosing the arm that can reach."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.runner import ScenarioRun
from nicol.behaviors.scenario import load_scenario
from nicol.hardware.sim.robot import SimRobot

# The shipped handover, cut down: the object stands where `set` puts it (no locate), on the half of `y_m`.
HANDOVER = """
scenario: handover_{name}
tick_rate_hz: 20
max_sim_time_s: 60
seed: 0
world:
  objects:
    - {{name: grasp_object, shape: cylinder, position_xy_m: [0.55, {y_m}], radius_m: 0.03, height_m: 0.14,
       mass_kg: 0.12}}
  person:
    script:
      - {{action: reach_handover, robot_says: please take it}}
      - {{action: grab, robot_hand_in_zone: true}}
      - {{action: pull, after_s: 0.4, distance_m: 0.25}}
tree:
  sequence:
    - set: {{key: object_position, value: [0.55, {y_m}]}}
    - pick_up: {{arm: {arm}, object: grasp_object, at: $object_position}}
    - move_to_handover_pose: {{arm: {offer}, output: handover_point}}
    - say: Please take it.
    - wait_for_take: {later}
    - release: {later}
    - say: Thank you!
    - park: {later}
"""


def _scenario(tmp_path: Path, name: str, y_m: float, arm: str, offer: str, later: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(HANDOVER.format(name=name, y_m=y_m, arm=arm, offer=offer, later=later))
    return path


def _sim(run: ScenarioRun) -> SimRobot:
    assert isinstance(run.robot, SimRobot)
    return run.robot


def test_a_left_arm_handover_succeeds_with_the_defaults(tmp_path: Path) -> None:
    path = _scenario(tmp_path, "left", 0.35, arm="left", offer="left", later="left")
    with ScenarioRun(path) as run:
        summary = run.run()
        person = _sim(run).person
        assert person is not None and person.holding == "grasp_object"
        assert _sim(run).hands["left"].holding() is None
        offered = run.blackboard.get("handover_point")
    assert summary.status == "success", summary.reason
    assert offered[1] > 0.0  # offered on the left, where the left hand is
    assert summary.sim_time_s < 40.0


@pytest.mark.parametrize(("y_m", "expected"), [(0.35, "left"), (-0.35, "right")])
def test_auto_picks_the_arm_on_the_objects_side_and_later_nodes_use_it(
    tmp_path: Path, y_m: float, expected: str
) -> None:
    path = _scenario(tmp_path, f"auto_{expected}", y_m, arm="auto", offer="$arm", later="$arm")
    load_scenario(path)  # the checker takes `auto` and `$arm` (written by pick_up before they read it)
    with ScenarioRun(path) as run:
        assert run.tick_until(lambda r: r.blackboard.has("arm"), max_ticks=20)
        assert run.blackboard.get("arm") == expected
        summary = run.run()
        person = _sim(run).person
        assert person is not None and person.holding == "grasp_object"
    assert summary.status == "success", summary.reason
    starts = [event.fields for event in run.events.events if event.kind == "cue" and event.fields.get("motion")]
    assert {fields["arm"] for fields in starts} == {expected}


PICK_AND_PLACE = """
scenario: pick_and_place_left
tick_rate_hz: 20
max_sim_time_s: 40
seed: 0
world:
  objects:
    - {name: grasp_object, shape: cylinder, position_xy_m: [0.55, 0.35], radius_m: 0.03, height_m: 0.14}
    - {name: neighbour, shape: cylinder, position_xy_m: [0.45, 0.1], radius_m: 0.03, height_m: 0.14}
tree:
  sequence:
    - pick_up: {arm: auto, object: grasp_object, at: [0.55, 0.35]}
    - place: {arm: auto, object: grasp_object, at: [0.55, 0.35], to: [0.45, 0.22]}
    - park: $arm
"""


def test_auto_places_with_the_hand_that_holds_and_leaves_the_neighbour_standing(tmp_path: Path) -> None:
    path = tmp_path / "pick_and_place.yaml"
    path.write_text(PICK_AND_PLACE)
    with ScenarioRun(path) as run:
        neighbour_before = _sim(run).object_states()["neighbour"]
        summary = run.run()
        states = _sim(run).object_states()
        incidents = [event.kind for event in _sim(run).world.events if event.kind in ("knocked_over", "off_table")]
    assert summary.status == "success", summary.reason
    assert run.blackboard.get("arm") == "left"
    placed = states["grasp_object"]
    assert placed.upright and placed.on_table and abs(placed.position_m[0] - 0.45) < 0.02
    assert abs(placed.position_m[1] - 0.22) < 0.02
    assert states["neighbour"].upright and not incidents
    assert abs(states["neighbour"].position_m[1] - neighbour_before.position_m[1]) < 0.005
