"""The handover scenario, tick by tick on the simulator: the plain run and each interruption a person causes."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.runner import ScenarioRun
from nicol.behaviors.scenario import WorldConfig
from nicol.hardware.emulated.plant import SimPlant
from nicol.hardware.emulated.robot import EmulatedRobot
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import PersonConfig, PersonStep, grasp_object

HANDOVER = Path(__file__).resolve().parents[2] / "scenarios" / "handover.yaml"


def _world(*steps: PersonStep) -> WorldConfig:
    return WorldConfig(objects=[grasp_object()], person=PersonConfig(script=list(steps)))


def _said(run: ScenarioRun) -> list[str]:
    return [str(cue.fields["text"]) for cue in run.cues("utterance")]


def _sim(run: ScenarioRun) -> SimRobot:
    assert isinstance(run.robot, SimRobot)
    return run.robot


def _world_events(run: ScenarioRun) -> list[str]:
    return [str(event.fields["event"]) for event in run.events.events if event.kind in ("world", "human")]


def test_the_person_takes_the_object_and_is_thanked() -> None:
    with ScenarioRun(HANDOVER) as run:
        assert run.tick_until(lambda r: r.blackboard.has("object_position"), max_ticks=400)
        x, y = run.blackboard.get("object_position")
        assert abs(x - 0.55) < 0.05 and abs(y + 0.35) < 0.05
        summary = run.run()
        person = _sim(run).person
        assert person is not None and person.holding == "grasp_object"
    assert summary.status == "success", summary.reason
    assert _said(run) == ["Hello! I will hand you the cup.", "Please take it.", "Thank you!"]
    assert [cue.fields["expression"] for cue in run.cues("expression")] == [
        "neutral",
        "happiness",
        "neutral",
        "happiness",
    ]
    events = _world_events(run)
    assert events.index("grasped") < events.index("pulled") < events.index("released") < events.index("person_took")
    assert summary.sim_time_s < 40.0


def test_a_person_who_withdraws_and_comes_back_gets_it() -> None:
    world = _world(
        PersonStep(action="reach_handover", robot_says="please take it"),
        PersonStep(action="withdraw", after_s=1.0),
        PersonStep(action="reach_handover", robot_says="keep holding"),
        PersonStep(action="grab", robot_hand_in_zone=True),
        PersonStep(action="pull", after_s=0.4),
    )
    with ScenarioRun(HANDOVER, world=world) as run:
        assert run.tick_until(lambda r: "I will keep holding it for you." in _said(r), max_ticks=800)
        assert _sim(run).hands["right"].holding() == "grasp_object"  # still holding while it says so
        summary = run.run()
    assert summary.status == "success", summary.reason
    assert _said(run)[-1] == "Thank you!"


def test_a_person_who_never_comes_back_gets_it_put_back_on_the_table() -> None:
    world = _world(
        PersonStep(action="reach_handover", robot_says="please take it"),
        PersonStep(action="withdraw", after_s=1.0),
    )
    with ScenarioRun(HANDOVER, world=world) as run:
        summary = run.run()
        object_z = _sim(run).world.object_pose("grasp_object").position_m[2]
        held = _sim(run).hands["right"].holding()
    assert summary.status == "failure" and summary.exit_code == 1
    assert summary.reason.endswith("the person did not take the object")
    assert _said(run)[-2:] == ["I will keep holding it for you.", "Never mind, I will put it back."]
    assert held is None and object_z == pytest.approx(0.80 + 0.07, abs=0.01)  # standing on the table again


def test_the_handover_runs_unchanged_on_the_emulated_robot() -> None:
    with ScenarioRun(HANDOVER, backend="emulated") as run:
        summary = run.run()
        assert isinstance(run.robot, EmulatedRobot) and isinstance(run.robot.plant, SimPlant)
        person = run.robot.plant.person
        assert person is not None and person.holding == "grasp_object"  # the sim's person has it
    assert summary.status == "success", summary.reason
    assert _said(run)[-1] == "Thank you!"
    assert {"grasped", "pulled", "released"} <= set(_world_events(run))
    (found,) = [event.fields for event in run.events.of_kind("perception")]  # seen by the eyes, not assumed
    assert found["found"] and abs(found["position_m"][0] - 0.55) < 0.02 and abs(found["position_m"][1] + 0.35) < 0.02


def test_a_slip_makes_it_sad_say_so_and_pick_up_again() -> None:
    with ScenarioRun(HANDOVER) as run:
        world = _sim(run).world
        assert run.tick_until(lambda r: "grasped" in _world_events(r), max_ticks=600)
        # A knock just harder than the grip holds: the cup slips out as the hand starts to lift.
        run.robot.subscribe(lambda event: world.push_object("grasp_object", None) if event.kind == "slipped" else None)
        world.push_object("grasp_object", (0.0, 0.0, -45.0))
        summary = run.run()
    assert summary.status == "success", summary.reason
    said = _said(run)
    assert said[:2] == ["Hello! I will hand you the cup.", "Oh no, it slipped. Let me try again."]
    assert said[-2:] == ["Please take it.", "Thank you!"]
    assert "sadness" in [cue.fields["expression"] for cue in run.cues("expression")]
    assert _world_events(run).count("grasped") == 2
