"""A study's own measures on hand-written logs: which event counts, and a trial without one has no value."""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any

import pytest
from pydantic import ValidationError

from nicol.app.cli import main
from nicol.app.study.measures import MeasureSpec, event_times, measure_value
from nicol.app.study.report import write_report
from nicol.app.study.spec import load_study
from nicol.app.study.trials import SessionOptions, run_session
from nicol.app.study_log import read_log
from nicol.config.loader import ConfigFileError


def _at(time_s: float, kind: str, **fields: Any) -> dict[str, Any]:
    return {"type": kind, "sim_time_s": time_s, "wall_time_s": time_s, **fields}


def _cue(cue_id: int, cue: str, asked: float, started: float | None, ended: float, **fields: Any) -> list[Any]:
    records = [_at(asked, "cue", cue_id=cue_id, cue=cue, **fields)]
    if started is not None:
        records.append(_at(started, "cue_started", cue_id=cue_id, node=fields.get("node", "")))
    outcome = "reached" if started is not None else "failed"
    records.append(_at(ended, "cue_ended", cue_id=cue_id, node=fields.get("node", ""), outcome=outcome))
    return records


def _measure(source: dict[str, Any], target: dict[str, Any]) -> MeasureSpec:
    return MeasureSpec.model_validate({"name": "m_s", "from": source, "to": target})


ASK = {"cue": "utterance", "text": "Please take it.", "at": "start"}
LOG = [
    {"type": "header"},
    _at(0.0, "status", node="handover", status="started"),
    _at(0.0, "status", node="handover", status="RUNNING"),
    *_cue(1, "utterance", 1.0, 1.05, 2.0, text="Please take it.", node="say 'Please take it.'"),
    _at(1.5, "human", event="person_step", subject="reach_handover"),
    _at(1.8, "human", event="person_took", subject="cup"),
    *_cue(2, "utterance", 3.0, 3.05, 4.0, text="Please take it.", node="say 'Please take it.'"),
    _at(3.4, "human", event="person_took", subject="cup"),
    _at(3.6, "human", event="person_took", subject="plate"),
    *_cue(3, "gaze", 4.0, None, 4.0, target="person_face", node="look_at 'person_face'"),
    _at(4.5, "note", node="note 'mark'", message="mark"),
    _at(5.0, "decision", node="what next", state="open", options=["go", "stay"]),
    _at(5.5, "operator", action="choose", option="go", refused="nothing to choose"),
    _at(6.0, "operator", action="choose", option="go", changed=True),
    _at(6.05, "decision", node="what next", state="answered", option="go", source="operator"),
    _at(7.0, "status", node="look_at 'person_face'", status="SUCCESS"),
    _at(7.0, "status", node="handover", status="SUCCESS"),
    _at(8.0, "status", node="handover", status="timeout"),
    {"type": "summary", "status": "success", "sim_time_s": 8.0},
]


def test_from_the_first_request_starting_to_the_person_taking_the_cup() -> None:
    assert measure_value(LOG, _measure(ASK, {"person": "person_took"})) == pytest.approx(1.8 - 1.05)


def test_occurrences_count_from_the_chosen_from_and_to_is_looked_for_at_or_after_it() -> None:
    last_ask = {**ASK, "occurrence": "last"}
    assert measure_value(LOG, _measure(last_ask, {"person": "person_took"})) == pytest.approx(3.4 - 3.05)
    assert measure_value(LOG, _measure(last_ask, {"person": "person_took", "occurrence": 2})) == pytest.approx(
        3.6 - 3.05
    )
    assert measure_value(LOG, _measure(last_ask, {"person": "person_took", "subject": "plate"})) == pytest.approx(
        3.6 - 3.05
    )
    # The person reached before the second request only: nothing at or after it, so no value (never 0).
    assert measure_value(LOG, _measure(last_ask, {"person": "person_step"})) is None
    assert measure_value(LOG, _measure({**ASK, "occurrence": 3}, {"person": "person_took"})) is None


def test_a_measure_whose_event_did_not_happen_has_no_value() -> None:
    unsaid = {"cue": "utterance", "text": "Here you are."}
    assert measure_value(LOG, _measure(unsaid, {"person": "person_took"})) is None
    assert measure_value(LOG, _measure(ASK, {"person": "person_released"})) is None
    # A gaze refused before it started has no start, though it was asked and ended.
    gaze = {"cue": "gaze", "target": "person_face"}
    assert event_times(LOG, _measure(gaze, ASK).from_) == []
    assert event_times(LOG, _measure({**gaze, "at": "asked"}, ASK).from_) == [4.0]
    assert event_times(LOG, _measure({**gaze, "at": "end", "outcome": "reached"}, ASK).from_) == []


def test_cue_moments_nodes_notes_decisions_and_operator_actions() -> None:
    by_node = {"cue": "utterance", "node": "say 'Please take it.'", "at": "end"}
    assert event_times(LOG, _measure(by_node, ASK).from_) == [2.0, 4.0]
    assert event_times(LOG, _measure({"note": True}, ASK).from_) == [4.5]
    assert event_times(LOG, _measure({"note": "mark", "node": "note 'other'"}, ASK).from_) == []
    opened = {"decision": "open", "node": "what next"}
    answered = {"decision": "answered", "option": "go"}
    assert measure_value(LOG, _measure(opened, answered)) == pytest.approx(1.05)
    # The refused choice at 5.5 s did not happen: the operator's choice is the one at 6.0 s.
    assert measure_value(LOG, _measure(opened, {"operator": "choose", "option": "go"})) == pytest.approx(1.0)


def test_node_status_changes_started_succeeded_and_ended() -> None:
    started = {"status": "started", "node": "handover"}
    assert event_times(LOG, _measure(started, ASK).from_) == [0.0]  # `started` then RUNNING: one start
    assert measure_value(LOG, _measure(started, {"status": "succeeded", "node": "handover"})) == 7.0
    assert event_times(LOG, _measure({"status": "ended", "node": "handover"}, ASK).from_) == [7.0, 8.0]
    # A leaf that succeeds in the tick it starts has one status record: it started and succeeded then.
    leaf = {"status": "started", "node": "look_at 'person_face'"}
    assert measure_value(LOG, _measure(leaf, {"status": "succeeded", "node": "look_at 'person_face'"})) == 0.0
    assert event_times(LOG, _measure({"status": "failed", "node": "handover"}, ASK).from_) == []


@pytest.mark.parametrize(
    ("event", "message"),
    [
        ({"person": "person_tookk"}, "no person event 'person_tookk'; did you mean 'person_took'?"),
        ({"cue": "utterance", "person": "person_took"}, "an event is one of cue, person, note, decision, operator"),
        ({"text": "Hello"}, "an event is one of cue, person"),
        ({"cue": "gaze", "text": "Hello"}, "'text' narrows down a utterance cue, not a gaze cue"),
        ({"person": "person_took", "node": "x"}, "a person event takes no 'node'"),
        ({"status": "started"}, "a status event names its node"),
        ({"cue": "expression", "expression": "joy"}, "no expression 'joy'"),
        ({"operator": "dance"}, "no operator action 'dance'"),
        ({"person": "person_step", "subject": "jump"}, "person_step's subject is a script step"),
        ({"cue": "utterance", "occurrence": 0}, "first, last or a number 1, 2, ..."),
        ({"cue": "utterance", "occurrence": "second"}, "first, last or a number 1, 2, ..."),
        ({"cue": "utterance", "at": "middle"}, "'asked', 'start' or 'end'"),
    ],
)
def test_an_event_that_cannot_be_is_refused(event: dict[str, Any], message: str) -> None:
    with pytest.raises(ValidationError, match=re.escape(message)):
        _measure(event, ASK)


def test_a_measure_name_is_a_column_in_seconds_that_the_report_does_not_have() -> None:
    for name in ("take latency", "take_latency", "duration_s", "Take_s"):
        with pytest.raises(ValidationError, match=r"cannot name a measure|a figure the report has already"):
            MeasureSpec.model_validate({"name": name, "from": ASK, "to": ASK})


# --- the study file: measures checked against the conditions' trees, with file:line:col ----------------------------

SCENARIO = """\
scenario: ask
tick_rate_hz: 20
max_sim_time_s: 30
blackboard: {ask: true}
world:
  person:
    script:
      - {action: reach_handover, robot_says: please take it}
tree:
  sequence:
    - look_at: person_face
    - say: Hello!
    - if:
        condition: {check: {value: $ask, op: "==", against: true}}
        then: {say: Please take it.}
    - wait: 1.0
    - note: waited
"""
STUDY = """\
study: asking
conditions:
  - {name: ask, scenario: ask.yaml}
  - {name: silent, scenario: ask.yaml, blackboard: {ask: false}}
design: latin_square
trials_per_participant: 2
measures:
  - name: reach_latency_s
    from: {cue: utterance, text: "Please take it.", at: start}
    to: {person: person_step_done, subject: reach_handover}
    description: from the request starting to the person's hand at the handover point
  - name: hello_to_note_s
    from: {cue: utterance, node: "say 'Hello!'", at: end}
    to: {note: waited}
"""


def _study_file(folder: Path, study: str = STUDY) -> Path:
    (folder / "ask.yaml").write_text(SCENARIO, encoding="utf-8")
    path = folder / "study.yaml"
    path.write_text(study, encoding="utf-8")
    return path


def test_a_study_file_declares_its_measures(tmp_path: Path) -> None:
    study = load_study(_study_file(tmp_path))
    assert [measure.name for measure in study.spec.measures] == ["reach_latency_s", "hello_to_note_s"]
    assert study.spec.measures[0].to.subject == "reach_handover" and study.warnings == ()


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            ("{person: person_step_done,", "{person: person_stepdone,"),
            "study.yaml:10:10: measures[0].to.person: no person event 'person_stepdone'; "
            "did you mean 'person_step_done'?",
        ),
        (
            ("node: \"say 'Hello!'\"", "node: \"say 'Hi!'\""),
            "study.yaml:13:28: measures[1].from.node: no node \"say 'Hi!'\" in the conditions' trees; "
            "did you mean \"say 'Hello!'\"?",
        ),
        (
            ("{cue: utterance, node: \"say 'Hello!'\"", "{cue: gaze, node: \"say 'Hello!'\""),
            "study.yaml:13:23: measures[1].from.node: \"say 'Hello!'\" makes no gaze cue",
        ),
        (
            ("{cue: utterance, node: \"say 'Hello!'\"", "{cue: motion, node: \"say 'Hello!'\""),
            "study.yaml:13:12: measures[1].from.cue: no node of the conditions' trees makes a motion cue",
        ),
        (("name: hello_to_note_s", "name: reach_latency_s"), "study.yaml:12:5: measures[1].name: measure "),
        (("name: hello_to_note_s", "name: duration_s"), "study.yaml:12:5: measures[1].name: "),
        (
            ("to: {note: waited}", "to: {note: waited, at: end}"),
            "study.yaml:14:5: measures[1].to: a note event takes no 'at'",
        ),
    ],
)
def test_a_measure_naming_an_event_that_cannot_happen_is_one_line_with_file_line_column(
    tmp_path: Path, change: tuple[str, str], expected: str
) -> None:
    assert change[0] in STUDY
    with pytest.raises(ConfigFileError) as caught:
        load_study(_study_file(tmp_path, STUDY.replace(change[0], change[1])))
    assert expected in str(caught.value).splitlines()[0], str(caught.value)


def test_words_no_say_of_the_trees_says_are_a_warning_not_an_error(tmp_path: Path) -> None:
    changed = STUDY.replace('text: "Please take it."', 'text: "Please take it"').replace("note: waited}", "note: w}")
    study = load_study(_study_file(tmp_path, changed))
    assert [str(issue) for issue in study.warnings] == [
        f"{tmp_path / 'study.yaml'}:9:28: measures[0].from.text: no `say` of the conditions' trees says "
        "'Please take it': only an operator's could",
        f"{tmp_path / 'study.yaml'}:14:10: measures[1].to.note: no `note` of the conditions' trees writes 'w'",
    ]


def test_study_check_and_report_refuse_an_impossible_measure_and_show_warnings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _study_file(tmp_path, STUDY.replace("{person: person_step_done,", "{person: person_stepdone,"))
    for command in (["check", str(path)], ["report", str(path), "--report-dir", str(tmp_path / "report")]):
        assert main(["study", *command]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "study.yaml:10:10: measures[0].to.person:" in err, err
    assert not (tmp_path / "report").exists()
    _study_file(tmp_path, STUDY.replace('"Please take it."', '"Please take it"'))
    assert main(["study", "check", str(path)]) == 0
    captured = capsys.readouterr()
    assert "ok (2 conditions, 2 trials per participant, 2 measures, backend sim)" in captured.out
    assert captured.err.startswith("warning: ") and "study.yaml:9:28: measures[0].from.text:" in captured.err


# --- a real study on the simulator ---------------------------------------------------------------------------------


def test_a_study_on_the_simulator_reports_and_exports_its_measures_and_counts_the_missing(tmp_path: Path) -> None:
    study = load_study(_study_file(tmp_path))
    out = tmp_path / "out"
    runs = run_session(study, "P01", 1, out, SessionOptions(picture=False))
    assert [(run.condition, run.summary.status) for run in runs] == [("ask", "success"), ("silent", "success")]
    write_report(study, out, tmp_path / "report")
    with (tmp_path / "report" / "trials.csv").open(encoding="utf-8", newline="") as handle:
        rows = {row["condition"]: row for row in csv.DictReader(handle)}
    records = read_log(out / "asking" / "P01" / "session-1" / "1-ask" / "log.jsonl")
    asked = next(r["cue_id"] for r in records if r["type"] == "cue" and r.get("text") == "Please take it.")
    spoken = next(r["sim_time_s"] for r in records if r["type"] == "cue_started" and r["cue_id"] == asked)
    reached = next(
        r["sim_time_s"] for r in records if r.get("event") == "person_step_done" and r["subject"] == "reach_handover"
    )
    assert reached > spoken
    assert float(rows["ask"]["reach_latency_s"]) == pytest.approx(reached - spoken, abs=5e-4)
    # Nothing asked the person to take anything: no value, not 0, and counted as missing.
    assert rows["silent"]["reach_latency_s"] == ""
    assert float(rows["silent"]["hello_to_note_s"]) == pytest.approx(1.0, abs=0.051)  # the wait, to one tick
    page = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    lines = [line for line in page.split("## Measures")[1].splitlines() if line.startswith("|")]
    cells = {line.split("|")[1].strip(): [cell.strip() for cell in line.split("|")[2:-1]] for line in lines}
    assert cells["measure"] == ["ask", "silent"]
    assert cells["reach_latency_s"][0].endswith("missing 0") and cells["reach_latency_s"][1].endswith("missing 1")
    assert cells["reach_latency_s"][0].startswith(f"{float(rows['ask']['reach_latency_s']):.3f}")
    assert "- `reach_latency_s`: from cue utterance, text 'Please take it.'" in page
