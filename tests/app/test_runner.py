"""The runner on the simulator: tick by tick, deterministic, recorded in a study log, stopped safely."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nicol.app.runner import ScenarioRun
from nicol.app.study_log import StudyFields, read_log

PERSON_STEPS = """\
scenario: person steps in
tick_rate_hz: 20
world:
  person:
    script:
      - {action: reach_handover, at_s: 0.2}
      - {action: withdraw, after_s: 0.3}
tree:
  sequence:
    - wait: 0.4
    - person_seen: {}
    - note: the person is there
    - wait: 2.0
"""


def _write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_run_ticks_on_the_sim_clock_and_records_human_events(tmp_path: Path) -> None:
    with ScenarioRun(_write(tmp_path, PERSON_STEPS)) as run:
        assert run.tick().name == "RUNNING" and run.ticks == 1
        assert run.sim_time_s == pytest.approx(0.05)
        summary = run.run()
    assert summary.status == "success" and summary.exit_code == 0
    assert summary.sim_time_s == pytest.approx(2.5, abs=0.06)
    kinds = [event.fields["event"] for event in run.human_events()]
    assert kinds[:2] == ["person_step", "person_step_done"] and "person_step" in kinds[2:]
    assert summary.human_events == len(kinds)


def test_the_same_seed_gives_the_same_run_event_for_event(tmp_path: Path) -> None:
    path = _write(tmp_path, PERSON_STEPS)

    def record(seed: int) -> list[tuple[str, float, str]]:
        with ScenarioRun(path, seed=seed) as run:
            run.run()
            return [(event.kind, event.sim_time_s, str(sorted(event.fields.items()))) for event in run.events.events]

    assert record(4) == record(4)


def test_the_study_log_has_a_header_every_event_and_a_summary(tmp_path: Path) -> None:
    log = tmp_path / "logs" / "run.jsonl"
    ticks = iter(np.arange(0.0, 1000.0, 0.001))
    study = StudyFields(participant="P07", session="2", condition="gaze-on")
    with ScenarioRun(
        _write(tmp_path, PERSON_STEPS), log_path=log, study=study, wall_clock=lambda: float(next(ticks))
    ) as run:
        run.run()
    records = read_log(log)
    header, *events, footer = records
    assert header["type"] == "header" and header["participant"] == "P07" and header["condition"] == "gaze-on"
    assert header["backend"] == "sim" and header["seed"] == 0 and len(header["scenario_sha256"]) == 64
    assert {"status", "human", "note"} <= {event["type"] for event in events}
    assert all("sim_time_s" in event and "wall_time_s" in event for event in events)
    assert footer["type"] == "summary" and footer["status"] == "success"


def test_a_run_past_its_time_limit_is_stopped(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: slow\nmax_sim_time_s: 0.5\ntree: {wait: 30}\n")
    with ScenarioRun(path) as run:
        summary = run.run()
    assert summary.status == "timeout" and summary.exit_code == 1 and "max_sim_time_s" in summary.reason
    assert summary.sim_time_s == pytest.approx(0.5, abs=0.06)


def test_an_e_stop_holds_the_arms_and_ends_the_run(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: long\ntree: {wait: 30}\n")
    with ScenarioRun(path) as run:
        arm = run.robot.arms["right"]
        handle = arm.move_to([1.2, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        run.tick()
        run.stop("e-stop pressed")
        held = arm.read_positions()
        for _ in range(10):
            run.robot.clock.advance(0.05)
        assert handle.status.value == "cancelled"
        assert np.allclose(arm.read_positions(), held, atol=2e-3)
        assert run.summary().status == "stopped" and run.tick().name == "FAILURE"


def test_a_failing_tree_says_which_node_failed(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: f\ntree:\n  sequence: [{wait: 0.1}, {fail: the cup is gone}]\n")
    with ScenarioRun(path) as run:
        summary = run.run()
    assert summary.status == "failure" and summary.reason == "fail 'the cup is gone': the cup is gone"


def test_ctrl_c_stops_the_arms_at_once_and_ends_with_a_message(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: long\ntree: {wait: 30}\n")

    def press_ctrl_c(run: ScenarioRun) -> None:
        if run.ticks == 3:
            raise KeyboardInterrupt

    with ScenarioRun(path) as run:
        handle = run.robot.arms["left"].move_to([-1.2, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        summary = run.run(on_tick=press_ctrl_c)
    assert summary.status == "stopped" and summary.reason == "stopped by Ctrl-C" and summary.ticks == 3
    assert handle.status.value == "cancelled"


def test_a_set_up_that_fails_leaves_the_robot_disconnected(
    tmp_path: Path, failing_tree_setup: Callable[[Exception], None], sim_disconnects: list[tuple[Any, ...]]
) -> None:
    failing_tree_setup(RuntimeError("a node could not load its model"))
    with pytest.raises(RuntimeError, match="could not load"):
        ScenarioRun(_write(tmp_path, PERSON_STEPS), log_path=tmp_path / "run.jsonl").start()
    assert len(sim_disconnects) == 1


def test_an_unwritable_study_log_is_refused_before_the_robot_starts(tmp_path: Path) -> None:
    from nicol.config.errors import ConfigError

    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ConfigError, match="cannot write the study log"):
        ScenarioRun(_write(tmp_path, PERSON_STEPS), log_path=blocker / "run.jsonl").start()


def test_incidents_are_logged_as_they_happen_and_listed_in_the_summary(tmp_path: Path) -> None:
    from nicol.app.run_summary import Incident
    from nicol.hardware.interfaces import RobotEvent

    log = tmp_path / "run.jsonl"
    path = _write(tmp_path, "scenario: placing\ntick_rate_hz: 20\ntree:\n  sequence: [{wait: 0.3}, {note: placed}]\n")
    with ScenarioRun(path, log_path=log) as run:
        run.tick()
        at_s = run.sim_time_s
        run.robot.publish(RobotEvent(at_s, "grasped", "cup", ""))  # not an incident
        run.robot.publish(RobotEvent(at_s, "off_table", "mug", "knocked off the table while placing the cup"))
        run.robot.publish(RobotEvent(at_s, "clipped", "right_arm", "joint2 target 2.1 rad clamped to 1.9 rad"))
        summary = run.run()
    assert summary.status == "success"  # the tree succeeded; what went wrong in the world is listed beside it
    assert summary.incidents == (
        Incident(round(at_s, 6), "off_table", "mug", "knocked off the table while placing the cup"),
        Incident(round(at_s, 6), "clipped", "right_arm", "joint2 target 2.1 rad clamped to 1.9 rad"),
    )
    records = read_log(log)
    logged = [(r["incident"], r["subject"], r["sim_time_s"]) for r in records if r["type"] == "incident"]
    assert logged == [("off_table", "mug", pytest.approx(at_s)), ("clipped", "right_arm", pytest.approx(at_s))]
    assert records.index(next(r for r in records if r["type"] == "incident")) < len(records) - 2  # as it happened
    assert [incident["kind"] for incident in records[-1]["incidents"]] == ["off_table", "clipped"]


def test_stops_and_timeouts_are_incidents(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: slow\nmax_sim_time_s: 0.2\ntree: {wait: 30}\n")
    with ScenarioRun(path) as run:
        summary = run.run()
    assert [(incident.kind, incident.subject) for incident in summary.incidents] == [("timeout", "run")]
    assert "max_sim_time_s" in summary.incidents[0].detail


RECOVERED_THEN_FAILS = """\
scenario: nobody takes it
tick_rate_hz: 20
tree:
  sequence:
    - name: find the object
      selector:
        - fail: the object is not in view
        - set: {key: object_position, value: [0.55, -0.35]}
    - name: wait for the person
      timeout: {duration_s: 0.2, child: {wait: 5}}
"""


def test_a_failure_a_selector_recovered_from_is_never_blamed(tmp_path: Path) -> None:
    with ScenarioRun(_write(tmp_path, RECOVERED_THEN_FAILS)) as run:
        summary = run.run()
        assert run.node("fail 'the object is not in view'").status.name == "FAILURE"  # stale, still there
    assert summary.status == "failure" and summary.reason == "wait for the person: timed out after 0.2 s"
    assert summary.failed_node == "wait for the person"


# a tree that fails -> how the summary's reason starts and ends, and the node it blames
BLAMED = [
    (
        """\
parallel:
    children:
      - sequence: [{wait: 0.2}, {fail: the person left}]
      - selector:
          memory: false
          children: [{fail: not seen yet}, {wait: 5}]
""",
        "",
        ": the person left",
        "fail 'the person left'",
    ),
    (
        """\
sequence:
    - selector: [{fail: early}, {succeed: {}}]
    - name: nobody there
      inverter: {child: {succeed: {}}}
""",
        "nobody there",
        "",
        "nobody there",
    ),
]


@pytest.mark.parametrize(("tree", "starts", "ends", "blamed"), BLAMED, ids=["parallel", "decorator"])
def test_the_node_that_failed_for_its_own_reason_is_blamed(
    tmp_path: Path, tree: str, starts: str, ends: str, blamed: str
) -> None:
    """A parallel blames its failing child, not a later branch; a decorator failing for its own reason is blamed."""
    with ScenarioRun(_write(tmp_path, f"scenario: blame\ntick_rate_hz: 20\ntree:\n  {tree}")) as run:
        summary = run.run()
    assert summary.reason.startswith(starts) and summary.reason.endswith(ends) and summary.failed_node == blamed


def test_a_success_or_a_stop_blames_no_node(tmp_path: Path) -> None:
    with ScenarioRun(_write(tmp_path, PERSON_STEPS)) as run:
        assert run.run().failed_node is None
    with ScenarioRun(_write(tmp_path, "scenario: slow\nmax_sim_time_s: 0.2\ntree: {wait: 30}\n")) as run:
        assert run.run().failed_node is None


def test_a_real_locate_failure_recovered_from_is_not_blamed_for_a_later_timeout(tmp_path: Path) -> None:
    text = """\
scenario: nobody takes it
tick_rate_hz: 20
skills: {vision_pipeline: colour}
world:  # the object stands where the left eye cannot see it: the locate fails
  objects: [{name: grasp_object, shape: cylinder, position_xy_m: [0.4, 0.8], radius_m: 0.03, height_m: 0.14}]
tree:
  sequence:
    - name: find the object
      selector:
        - locate: {object: grasp_object, output: object_position}
        - set: {key: object_position, value: [0.55, -0.35]}
    - name: wait for the person
      timeout: {duration_s: 0.5, child: {wait: 5}}
"""
    with ScenarioRun(_write(tmp_path, text), log_path=tmp_path / "run.jsonl") as run:
        summary = run.run()
        assert run.node("locate 'grasp_object'").status.name == "FAILURE"
    assert summary.reason == "wait for the person: timed out after 0.5 s"
    assert summary.failed_node == "wait for the person"
    footer = read_log(tmp_path / "run.jsonl")[-1]
    assert footer["failed_node"] == "wait for the person" and footer["reason"] == summary.reason


def test_the_handover_where_nobody_takes_the_object_blames_the_last_fallback(tmp_path: Path) -> None:
    from nicol.behaviors.scenario import WorldConfig
    from nicol.hardware.world import PersonConfig, PersonStep, grasp_object

    handover = Path(__file__).resolve().parents[2] / "scenarios" / "handover.yaml"
    person = PersonConfig(
        script=[PersonStep(action="reach_handover", robot_says="please take it"), PersonStep(action="withdraw")]
    )
    with ScenarioRun(handover, world=WorldConfig(objects=[grasp_object()], person=person)) as run:
        summary = run.run()
    assert summary.status == "failure"
    assert summary.reason == "fail 'the person did not take the object': the person did not take the object"
    assert summary.failed_node == "fail 'the person did not take the object'"


def test_an_error_inside_the_run_ends_the_log_with_an_error_summary(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    text = "scenario: reads too early\ntick_rate_hz: 20\ntree:\n  sequence: [{wait: 0.1}, {note: hi}]\n"
    with pytest.raises(RuntimeError, match="a node broke"), ScenarioRun(_write(tmp_path, text), log_path=log) as run:
        run.tick()
        raise RuntimeError("a node broke\nwith a long trace")
    summary = read_log(log)[-1]
    assert summary["type"] == "summary" and summary["status"] == "error" and summary["reason"] == "a node broke"
    assert run.summary().exit_code == 1


def test_a_fault_while_stopping_still_leaves_the_reason_in_the_summary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from nicol.config.errors import NicolError

    def faulted(reason: str = "") -> None:
        raise NicolError("right_arm bus: no answer from servo 3")

    log = tmp_path / "run.jsonl"
    path = _write(tmp_path, "scenario: long\ntree: {wait: 30}\n")
    with pytest.raises(NicolError, match="servo 3"), ScenarioRun(path, log_path=log) as run:
        run.tick()
        monkeypatch.setattr(run.robot, "stop_all", faulted)
        run.stop("e-stop pressed")
    summary = read_log(log)[-1]
    assert summary["status"] == "stopped" and summary["reason"] == "e-stop pressed"


def test_a_refused_value_that_sent_a_selector_to_its_fallback_is_blamed(tmp_path: Path) -> None:
    """The handover's mistake: a timeout given '15 s' fails at once, the put-back branch runs and fails too; the
    summary names the timeout's refused value, the first error, not the put-back's last leaf."""
    text = """\
scenario: timed handover
tick_rate_hz: 20
blackboard: {take_timeout_s: 15}
tree:
  selector:
    - name: wait for the take
      timeout: {duration_s: $take_timeout_s, child: {wait: 5}}
    - name: put it back
      sequence: [{wait: 0.2}, {fail: the left hand closed on nothing}]
"""
    # an override given in code is the runner's caller's to check (`run --set` and studies check theirs)
    with ScenarioRun(_write(tmp_path, text), blackboard={"take_timeout_s": "15 s"}) as run:
        summary = run.run()
    assert summary.status == "failure" and summary.failed_node == "wait for the take"
    assert "take_timeout_s, which holds '15 s': expected a number > 0" in summary.reason
    with ScenarioRun(_write(tmp_path, text.replace("15}", "0.1}"))) as run:
        assert run.run().failed_node == "fail 'the left hand closed on nothing'"


ANNOUNCEMENTS = """\
scenario: two announcements
tick_rate_hz: 20
blackboard: {announce_text: Hello.}
tree:
  sequence:
    - say: "${announce_text}"
    - set: {key: announce_text, value: Here it comes.}
    - say: "${announce_text}"
    - sequence:
        - wait: 0.1
        - fail: the cup is not there
"""


def test_the_log_says_the_words_a_say_node_said_and_the_failing_leaf_s_reason(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    with ScenarioRun(_write(tmp_path, ANNOUNCEMENTS), log_path=log) as run:
        assert run.run().status == "failure"
    records = read_log(log)
    statuses = [record for record in records if record["type"] == "status"]
    said = [(r["node"], r["said"]) for r in statuses if r["status"] == "SUCCESS" and "said" in r]
    assert said == [("say '${announce_text}'", "Hello."), ("say '${announce_text}'", "Here it comes.")]
    assert not any("said" in r for r in records if r["type"] == "status" and not r["node"].startswith("say"))
    failed = {r["node"]: r for r in records if r["type"] == "status" and r["status"] == "FAILURE"}
    assert failed["sequence"]["reason"] == "the cup is not there"  # the root's own message is py_trees' bookkeeping
    assert "reason" not in failed["fail 'the cup is not there'"]  # its message says it already
