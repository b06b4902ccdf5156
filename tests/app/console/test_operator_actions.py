"""Operator actions on a run through the test API (no server): each changes what it says, is logged with its
tick and what it changed, and one that does not apply now is refused with one line."""

from __future__ import annotations

from pathlib import Path

import pytest
from py_trees.common import Status

from nicol.app.runner import ScenarioRun
from nicol.app.study_log import read_log
from nicol.behaviors.operator_nodes import OperatorError

from .conftest import DECISION_SCENARIO, at_decision, small_cameras


def test_choose_answers_the_decision_and_the_tree_takes_that_branch(decision_run: ScenarioRun) -> None:
    assert decision_run.tick_until(at_decision)
    decision_run.choose("yes")
    summary = decision_run.run()
    assert summary.status == "success"
    assert decision_run.blackboard.get("ready") == "yes"
    answered = [e.fields for e in decision_run.events.of_kind("decision") if e.fields["state"] == "answered"]
    assert answered == [
        {
            "node": "ready?",
            "state": "answered",
            "question": "Is the person ready?",
            "option": "yes",
            "source": "operator",
            "output": "ready",
        }
    ]


def test_without_an_answer_the_default_is_taken_at_the_timeout(decision_run: ScenarioRun) -> None:
    assert decision_run.tick_until(at_decision)
    opened_s = decision_run.sim_time_s
    summary = decision_run.run()
    assert summary.status == "failure" and summary.failed_node is not None
    assert decision_run.blackboard.get("ready") == "no"
    answered = [e for e in decision_run.events.of_kind("decision") if e.fields["state"] == "answered"]
    assert answered[0].fields["source"] == "default"
    assert answered[0].sim_time_s == pytest.approx(opened_s + 5.0, abs=0.11)


def test_an_option_not_offered_or_no_open_decision_is_refused(decision_run: ScenarioRun) -> None:
    with pytest.raises(OperatorError, match="no decision is waiting"):
        decision_run.choose("yes")
    decision_run.tick_until(at_decision)
    with pytest.raises(OperatorError, match=r"'maybe' is not an option \(yes, no\)"):
        decision_run.choose("maybe")
    refused = [e.fields for e in decision_run.events.of_kind("operator")]
    assert [item["refused"] for item in refused] == [
        "no decision is waiting for an answer",
        "'maybe' is not an option (yes, no)",
    ]


def test_pause_stops_the_robot_clock_and_the_tree(decision_run: ScenarioRun) -> None:
    decision_run.tick()
    decision_run.pause()
    clock_s, ticks = decision_run.sim_time_s, decision_run.ticks
    for _ in range(5):
        decision_run.tick()
    assert (decision_run.sim_time_s, decision_run.ticks) == (clock_s, ticks)
    with pytest.raises(OperatorError, match="paused already"):
        decision_run.pause()
    decision_run.resume()
    decision_run.tick()
    assert decision_run.sim_time_s > clock_s


@pytest.mark.parametrize(
    ("action", "status"), [("succeed", Status.SUCCESS), ("fail", Status.FAILURE), ("skip", Status.SUCCESS)]
)
def test_forcing_the_running_leaf(decision_run: ScenarioRun, action: str, status: Status) -> None:
    decision_run.tick_until(lambda run: run.node("wait a moment").status is Status.RUNNING)
    with pytest.raises(OperatorError, match="is not running"):
        decision_run.force("ready?", action)
    with pytest.raises(OperatorError, match="not a leaf"):
        decision_run.force("n0", action)
    answer = decision_run.force("wait a moment", action)
    done = {"succeed": "succeeded", "fail": "failed", "skip": "skipped"}[action]
    assert answer["changed"] == f"wait a moment (n2) {done}"
    decision_run.tick()
    node = decision_run.node("wait a moment")
    assert node.status is status
    assert "by the operator" in node.feedback_message
    if status is Status.FAILURE:
        assert decision_run.done and decision_run.failed_node == "wait a moment"
    else:
        assert decision_run.node("ready?").status is Status.RUNNING


def test_say_expression_and_look_at_are_operator_cues(decision_run: ScenarioRun) -> None:
    decision_run.tick()
    decision_run.operator({"action": "say", "text": "One moment please."})
    decision_run.operator({"action": "expression", "expression": "surprise"})
    decision_run.operator({"action": "look_at", "target": [0.5, -0.3]})
    with pytest.raises(OperatorError, match="look_at"):
        decision_run.operator({"action": "look_at", "target": "the_moon"})
    with pytest.raises(OperatorError, match="unknown expression"):
        decision_run.operator({"action": "expression", "expression": "smug"})
    cues = [(e.fields["cue"], e.fields["source"]) for e in decision_run.cues()]
    assert ("utterance", "tree") in cues
    assert [cue for cue in cues if cue[1] == "operator"] == [
        ("utterance", "operator"),
        ("expression", "operator"),
        ("gaze", "operator"),
    ]
    for _ in range(10):
        decision_run.tick()
    assert decision_run.robot.face.current is not None


def test_estop_and_stop_end_the_run(tmp_path: Path) -> None:
    with ScenarioRun(DECISION_SCENARIO, output_dir=tmp_path / "a", cameras=small_cameras()) as run:
        run.tick()
        run.operator({"action": "estop"})
        run.tick()
        assert run.summary().status == "estop"
        with pytest.raises(OperatorError, match="ended"):
            run.pause()
    with ScenarioRun(DECISION_SCENARIO, output_dir=tmp_path / "b", cameras=small_cameras()) as run:
        run.tick()
        run.pause()
        run.operator({"action": "stop"})
        run.tick()  # a paused run still stops
        assert run.summary().status == "stopped" and run.summary().reason == "stopped by the operator"


@pytest.mark.parametrize(
    "request_",
    [
        {},
        {"action": "dance"},
        {"action": "say"},
        {"action": "say", "text": " "},
        {"action": "look_at", "target": [1, 2, 3, 4]},
        "pause",
    ],
)
def test_malformed_requests_are_one_line(decision_run: ScenarioRun, request_: object) -> None:
    with pytest.raises(OperatorError) as raised:
        decision_run.operator(request_)  # type: ignore[arg-type]
    assert "\n" not in str(raised.value)


def test_the_study_log_holds_every_operator_action_and_the_cue_source(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    with ScenarioRun(DECISION_SCENARIO, log_path=log, output_dir=tmp_path / "o", cameras=small_cameras()) as run:
        run.tick_until(at_decision)
        run.operator({"action": "say", "text": "Are you ready?"})
        run.choose("yes")
        run.run()
    records = read_log(log)
    operator = [r for r in records if r["type"] == "operator"]
    assert [(r["action"], r.get("text"), r.get("option")) for r in operator] == [
        ("say", "Are you ready?", None),
        ("choose", None, "yes"),
    ]
    assert all(isinstance(r["tick"], int) and r["changed"] and "sim_time_s" in r for r in operator)
    cues = [r for r in records if r["type"] == "cue"]
    assert {r["source"] for r in cues} == {"tree", "operator"}
    assert [r["text"] for r in cues if r["source"] == "operator"] == ["Are you ready?"]


def test_a_pause_on_the_emulated_robot_holds_while_its_clock_goes_on(tmp_path: Path) -> None:
    with ScenarioRun(DECISION_SCENARIO, backend="emulated", output_dir=tmp_path) as run:
        assert not run.simulated_clock
        run.tick_until(lambda r: r.node("wait a moment").status is Status.RUNNING)
        run.pause()
        clock_s, ticks = run.sim_time_s, run.ticks
        for _ in range(4):
            run.tick()
        assert run.ticks == ticks  # the tree waits
        assert run.sim_time_s == pytest.approx(clock_s + 4 * run.period_s)  # real time goes on
        assert run.node("wait a moment").status is Status.RUNNING
        run.resume()
        assert run.tick_until(at_decision)


@pytest.mark.parametrize(
    ("choices", "pick", "expected"),
    [
        (["a", "b"], "b", "success"),
        (["a", "a"], "a", "options repeat 'a'"),
        (["a", "b"], "c", "not one of the options"),
    ],
)
def test_options_and_default_from_the_blackboard_are_checked_when_it_starts(
    tmp_path: Path, choices: list[str], pick: str, expected: str
) -> None:
    path = tmp_path / "ask.yaml"
    path.write_text(
        "scenario: ask\nblackboard: {choices: " + str(choices) + ", pick: " + pick + "}\ntree:\n  sequence:\n"
        '    - ask_operator: {question: "Which?", options: $choices, default: $pick, timeout_s: 0.1, output: got}\n'
        '    - check: {value: $got, op: "==", against: $pick}\n',
        encoding="utf-8",
    )
    with ScenarioRun(path, output_dir=tmp_path / "out", cameras=small_cameras()) as run:
        summary = run.run()
    if expected == "success":
        assert summary.status == "success"
    else:
        assert summary.status == "failure" and expected in summary.reason and "\n" not in summary.reason
