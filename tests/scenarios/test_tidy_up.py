"""The tidy-up scenario, tick by tick on the simulator: three objects found by description, picked with the arm that
reaches each, two put in their trays and one handed over; and an ambiguous pair that NICOL says it cannot tell apart."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nicol.app.run_summary import RunSummary
from nicol.app.runner import ScenarioRun
from nicol.behaviors.scenario import WorldConfig, load_scenario
from nicol.hardware.emulated.plant import SimPlant
from nicol.hardware.emulated.robot import EmulatedRobot
from nicol.hardware.interfaces import ObjectState
from nicol.hardware.world import ObjectConfig

TIDY_UP = Path(__file__).resolve().parents[2] / "scenarios" / "tidy_up.yaml"
TRAY_TOLERANCE_M = 0.02
LOCATE_TOLERANCE_M = 0.005  # "a few mm": the rectified fisheye eyes locate them within 2 mm


def _said(run: ScenarioRun) -> list[str]:
    return [str(cue.fields["text"]) for cue in run.cues("utterance")]


def _grasps(run: ScenarioRun) -> dict[str, str]:
    """Which arm picked up which object, from the motion cues."""
    return {
        str(cue.fields["object"]): str(cue.fields["arm"])
        for cue in run.cues("motion")
        if cue.fields.get("motion") == "pick_up"
    }


def test_every_object_is_found_and_tidied_with_the_arm_that_reaches_it() -> None:
    with ScenarioRun(TIDY_UP) as run:
        summary = run.run()
        states = run.robot.object_states()
        trays = {name: run.blackboard.get(f"{name}_tray") for name in ("green", "yellow")}
    assert summary.status == "success", summary.reason
    assert summary.incidents == ()
    assert _grasps(run) == {"green_cylinder": "left", "yellow_cylinder": "right", "grasp_object": "left"}
    for colour, tray in trays.items():
        state = states[f"{colour}_cylinder"]
        assert state.upright and state.on_table
        assert np.hypot(state.position_m[0] - tray[0], state.position_m[1] - tray[1]) < TRAY_TOLERANCE_M
    assert not states["grasp_object"].on_table  # the person has it
    assert _said(run)[-1] == "That was 3 of 3. Thank you!"
    found = [event.fields for event in run.events.of_kind("perception")]
    assert [fields["object"] for fields in found] == ["green_cylinder", "yellow_cylinder", "grasp_object"]
    assert all(fields["found"] and fields["pipeline"] == "describe" for fields in found)


@dataclass(frozen=True)
class EmulatedTidyUp:
    """One tidy-up on `--backend emulated`, with its study log, and what the plant's world says at its end."""

    run: ScenarioRun
    summary: RunSummary
    plant_is_the_sim: bool
    driver_object_states: dict[str, ObjectState]
    states: dict[str, ObjectState]
    trays: dict[str, Any]
    log: list[dict[str, Any]]


@pytest.fixture(scope="module")
def emulated_tidy_up(tmp_path_factory: pytest.TempPathFactory) -> EmulatedTidyUp:
    log_path = tmp_path_factory.mktemp("emulated_tidy_up") / "run.jsonl"
    with ScenarioRun(TIDY_UP, backend="emulated", log_path=log_path) as run:
        summary = run.run()
        robot = run.robot
        plant_is_the_sim = isinstance(robot, EmulatedRobot) and isinstance(robot.plant, SimPlant)
        states = robot.plant.world.object_states() if isinstance(robot, EmulatedRobot) and robot.plant else {}
        trays = {name: run.blackboard.get(f"{name}_tray") for name in ("green", "yellow")}
        driver_object_states = dict(robot.object_states())
    log = [json.loads(line) for line in log_path.read_text(encoding="utf-8").splitlines()]
    return EmulatedTidyUp(run, summary, plant_is_the_sim, driver_object_states, states, trays, log)


def test_tidy_up_runs_on_the_real_drivers_with_the_simulator_as_their_world(emulated_tidy_up: EmulatedTidyUp) -> None:
    """`--backend emulated`: every bus and the eyes through the real drivers, the sim's world behind the emulators."""
    run, summary, states = emulated_tidy_up.run, emulated_tidy_up.summary, emulated_tidy_up.states
    assert emulated_tidy_up.plant_is_the_sim
    assert emulated_tidy_up.driver_object_states == {}  # the drivers know only what the eyes found
    assert summary.status == "success", summary.reason
    assert summary.incidents == ()
    assert _grasps(run) == {"green_cylinder": "left", "yellow_cylinder": "right", "grasp_object": "left"}
    for colour, tray in emulated_tidy_up.trays.items():
        state = states[f"{colour}_cylinder"]
        assert state.upright and state.on_table
        assert np.hypot(state.position_m[0] - tray[0], state.position_m[1] - tray[1]) < TRAY_TOLERANCE_M
    assert not states["grasp_object"].on_table  # the person has it
    assert _said(run)[-1] == "That was 3 of 3. Thank you!"
    found = [event.fields for event in run.events.of_kind("perception")]
    assert [fields["object"] for fields in found] == ["green_cylinder", "yellow_cylinder", "grasp_object"]
    assert all(fields["found"] and fields["pipeline"] == "describe" for fields in found)


def test_the_emulated_eyes_locate_each_object_within_mm_of_where_the_sim_has_it(
    emulated_tidy_up: EmulatedTidyUp,
) -> None:
    """The rectified fisheye frames through the real camera driver: the log's `locate` records against its `world`
    record (where the sim put each object: the declared place, which the emulated drivers cannot know)."""
    (world,) = [record for record in emulated_tidy_up.log if record["type"] == "world" and "objects" in record]
    placed = {entry["name"]: entry["position_m"][:2] for entry in world["objects"]}
    located = {
        record["object"]: record["position_m"]
        for record in emulated_tidy_up.log
        if record["type"] == "perception" and record["found"]
    }
    assert set(located) == {"green_cylinder", "yellow_cylinder", "grasp_object"}
    for name, (x_m, y_m) in located.items():
        assert np.hypot(x_m - placed[name][0], y_m - placed[name][1]) < LOCATE_TOLERANCE_M, name


def test_two_yellow_cylinders_are_ambiguous_and_nicol_says_so_and_goes_on() -> None:
    declared = load_scenario(TIDY_UP).header.world
    assert declared.objects is not None
    twin = next(item for item in declared.objects if item.name == "yellow_cylinder")
    second = ObjectConfig(**{**twin.model_dump(), "name": "another_yellow_cylinder", "position_xy_m": (0.45, -0.55)})
    world = WorldConfig(objects=[*declared.objects, second], person=declared.person)
    with ScenarioRun(TIDY_UP, world=world) as run:
        summary = run.run()
        states = run.robot.object_states()
    assert summary.status == "success", summary.reason
    assert "I cannot tell which yellow cylinder you mean." in _said(run)
    assert _said(run)[-1] == "That was 2 of 3. Thank you!"
    yellow = next(
        event.fields for event in run.events.of_kind("perception") if event.fields["object"] == "yellow_cylinder"
    )
    assert not yellow["found"] and "ambiguous" in str(yellow["reason"])
    assert "2 objects fit its description" in str(yellow["reason"])
    assert len(yellow["candidates"]) == 2  # the log says what the failure was decided from
    assert "yellow_cylinder" not in _grasps(run)  # neither was touched
    for name, (x, y) in (("yellow_cylinder", twin.position_xy_m), ("another_yellow_cylinder", (0.45, -0.55))):
        state = states[name]
        assert state.upright and np.hypot(state.position_m[0] - x, state.position_m[1] - y) < 0.005
    assert summary.incidents == ()
