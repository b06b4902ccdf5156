"""Exports of crafted logs: cue timings joined by id, ELAN times from started_utc with a video's offset."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest

from nicol.app.log_export import cue_timings, elan_annotations, export_csv, export_elan
from nicol.config.errors import ConfigError

RECORDS = [
    {"type": "header", "started_utc": "2026-05-04T10:00:05+00:00", "scenario": "s", "participant": "P01"},
    {"type": "status", "tick": 0, "sim_time_s": 0.0, "wall_time_s": 0.5, "node": "root", "status": "started"},
    {
        "type": "cue",
        "tick": 2,
        "sim_time_s": 0.1,
        "wall_time_s": 1.0,
        "node": "say",
        "cue_id": 7,
        "cue": "utterance",
        "text": "Hello",
    },
    {"type": "cue_started", "tick": 3, "sim_time_s": 0.15, "wall_time_s": 1.25, "node": "say", "cue_id": 7},
    {"type": "human", "tick": 4, "sim_time_s": 0.2, "wall_time_s": 1.5, "event": "person_took", "subject": "cup"},
    {
        "type": "cue_ended",
        "tick": 40,
        "sim_time_s": 2.0,
        "wall_time_s": 3.0,
        "node": "say",
        "cue_id": 7,
        "outcome": "reached",
        "reason": "",
    },
    {"type": "operator", "tick": 41, "sim_time_s": 2.05, "wall_time_s": 3.1, "action": "pause"},
    {"type": "summary", "status": "success", "sim_time_s": 2.1, "wall_time_s": 3.2},
]


def _log(tmp_path: Path) -> Path:
    path = tmp_path / "log.jsonl"
    path.write_text("".join(json.dumps(record) + "\n" for record in RECORDS), encoding="utf-8")
    return path


def test_a_cue_is_joined_with_its_start_and_end_by_id() -> None:
    (cue,) = cue_timings(RECORDS)
    assert (cue.cue_id, cue.value, cue.asked_sim_s, cue.started_sim_s, cue.ended_sim_s) == (7, "Hello", 0.1, 0.15, 2.0)
    assert (cue.asked_wall_s, cue.started_wall_s, cue.ended_wall_s, cue.outcome) == (1.0, 1.25, 3.0, "reached")


def test_elan_times_count_from_started_utc_or_from_the_videos_start(tmp_path: Path) -> None:
    log = _log(tmp_path)
    by_tier = {item.tier: item for item in elan_annotations(log, RECORDS)}
    assert (by_tier["utterances"].start_ms, by_tier["utterances"].end_ms) == (1250, 3000)
    assert by_tier["person"].start_ms == 1500 and by_tier["operator"].value == "pause"
    shifted = {item.tier: item for item in elan_annotations(log, RECORDS, offset_s=5.0)}
    assert shifted["utterances"].start_ms == 6250
    on_sim = {item.tier: item for item in elan_annotations(log, RECORDS, clock="sim")}
    assert (on_sim["utterances"].start_ms, on_sim["utterances"].end_ms) == (150, 2000)
    import pympi

    out = tmp_path / "s.eaf"
    export_elan(log, out, video_start_utc=datetime(2026, 5, 4, 10, 0, 0, tzinfo=UTC))  # the video began 5 s earlier
    assert pympi.Elan.Eaf(str(out)).get_annotation_data_for_tier("utterances") == [(6250, 8000, "Hello")]
    with pytest.raises(ConfigError, match="already exists"):
        export_elan(log, out)


def test_the_csv_row_of_a_cue_carries_its_timing_and_an_existing_file_is_kept(tmp_path: Path) -> None:
    out = tmp_path / "e.csv"
    assert export_csv([_log(tmp_path)], out) == len(RECORDS)
    lines = out.read_text(encoding="utf-8").splitlines()
    cue = next(line for line in lines if ",Hello," in line)
    assert ",cue,2," in cue and "2026-05-04T10:00:06+00:00" in cue and ",0.15,1.25,2.0,3.0," in cue
    with pytest.raises(ConfigError, match="already exists"):
        export_csv([_log(tmp_path)], out)
    assert len(out.read_text(encoding="utf-8").splitlines()) == len(lines)


DECIDED = [
    {"type": "header", "started_utc": "2026-05-04T10:00:05+00:00", "scenario": "s"},
    {"type": "status", "tick": 0, "sim_time_s": 0.0, "wall_time_s": 0.0, "node": "root", "status": "started"},
    {
        "type": "decision",
        "sim_time_s": 1.6,
        "wall_time_s": 1.6,
        "node": "wants it?",
        "state": "open",
        "question": "Did they say yes?",
        "options": ["yes", "no"],
        "default": "yes",
        "timeout_s": 10.0,
    },
    {
        "type": "decision",
        "sim_time_s": 11.6,
        "wall_time_s": 11.6,
        "node": "wants it?",
        "state": "answered",
        "question": "Did they say yes?",
        "option": "yes",
        "source": "default",
    },
    {"type": "note", "sim_time_s": 11.6, "wall_time_s": 11.6, "node": "note", "message": "answered yes"},
    {
        "type": "wait",
        "sim_time_s": 11.6,
        "wall_time_s": 11.6,
        "node": "wait 15.0",
        "state": "started",
        "duration_s": 15.0,
        "waits_for": "time",
    },
    {
        "type": "wait",
        "sim_time_s": 26.6,
        "wall_time_s": 26.6,
        "node": "wait 15.0",
        "state": "ended",
        "outcome": "elapsed",
    },
    {
        "type": "decision",
        "sim_time_s": 26.6,
        "wall_time_s": 26.6,
        "node": "again?",
        "state": "open",
        "question": "Again?",
        "options": ["yes", "no"],
        "default": "no",
        "timeout_s": 5.0,
    },
    {
        "type": "decision",
        "sim_time_s": 27.0,
        "wall_time_s": 27.0,
        "node": "again?",
        "state": "answered",
        "question": "Again?",
        "option": "yes",
        "source": "operator",
    },
    {"type": "status", "tick": 9, "sim_time_s": 27.1, "wall_time_s": 27.1, "node": "root", "status": "FAILURE"},
    {"type": "summary", "status": "failure", "sim_time_s": 27.1, "wall_time_s": 27.1},
]


def test_decisions_waits_and_notes_are_annotations_of_their_own_in_the_elan_file(tmp_path: Path) -> None:
    import pympi

    log = tmp_path / "log.jsonl"
    log.write_text("".join(json.dumps(record) + "\n" for record in DECIDED), encoding="utf-8")
    out = tmp_path / "s.eaf"
    export_elan(log, out)
    eaf = pympi.Elan.Eaf(str(out))
    assert {"decisions", "waits", "notes"} <= set(eaf.get_tier_names())
    decisions = sorted(eaf.get_annotation_data_for_tier("decisions"))
    assert decisions == [
        (1600, 11600, "Did they say yes? → yes (nobody answered in 10 s: default)"),
        (26600, 27000, "Again? → yes (operator)"),
    ]
    assert eaf.get_annotation_data_for_tier("waits") == [(11600, 26600, "wait 15 s")]
    (note,) = eaf.get_annotation_data_for_tier("notes")
    assert note[0] == 11600 and note[2] == "answered yes"
    (tree,) = eaf.get_annotation_data_for_tier("tree")
    assert tree[2].endswith(": failure")


def test_a_timeout_shows_what_it_waited_for_and_how_it_ended() -> None:
    records = [
        DECIDED[0],
        {"type": "wait", "sim_time_s": 1.0, "wall_time_s": 1.0, "node": "timeout", "state": "started"}
        | {"duration_s": 15.0, "waits_for": "wait_for_take 'right'"},
        {"type": "wait", "sim_time_s": 16.0, "wall_time_s": 16.0, "node": "timeout", "state": "ended"}
        | {"outcome": "timed out"},
        {"type": "decision", "sim_time_s": 17.0, "wall_time_s": 17.0, "node": "d", "state": "open"}
        | {"question": "Go?", "timeout_s": 10.0},  # the log was cut off before an answer
        {"type": "status", "sim_time_s": 19.0, "wall_time_s": 19.0, "node": "root", "status": "RUNNING"},
    ]
    by_tier = {item.tier: item for item in elan_annotations(Path("log.jsonl"), records)}
    assert (by_tier["waits"].start_ms, by_tier["waits"].end_ms) == (1000, 16000)
    assert by_tier["waits"].value == "up to 15 s for wait_for_take 'right' → timed out"
    assert (by_tier["decisions"].start_ms, by_tier["decisions"].end_ms) == (17000, 19000)
    assert by_tier["decisions"].value == "Go? → no answer (log ends)"


SPEAKS_TWICE = """\
scenario: speaks twice
tick_rate_hz: 20
blackboard: {person_name: Ada}
tree:
  sequence:
    - say: "Hello ${person_name}."
    - say: Please take the cup.
"""


def _docs_analysis_example() -> str:
    """The Python example of docs/studies.md's Analysis section, as a reader would paste it."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "studies.md").read_text(encoding="utf-8")
    analysis = page[page.index("## Analysis") :]
    start = analysis.index("```python\n") + len("```python\n")
    return analysis[start : analysis.index("```\n", start)]


def test_the_docs_pandas_example_runs_on_a_real_export(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.app.cli import main
    from nicol.app.runner import ScenarioRun
    from nicol.app.study_log import StudyFields

    scenario = tmp_path / "speaks.yaml"
    scenario.write_text(SPEAKS_TWICE, encoding="utf-8")
    log = tmp_path / "log.jsonl"
    with ScenarioRun(scenario, log_path=log, output_dir=tmp_path / "out", study=StudyFields(condition="greet")) as run:
        assert run.run().status == "success"
    monkeypatch.chdir(tmp_path)
    assert main(["log", "export", str(log), "--to", "csv", "--out", "events.csv"]) == 0
    capsys.readouterr()
    namespace: dict[str, Any] = {}
    exec(compile(_docs_analysis_example(), "docs/studies.md", "exec"), namespace)
    onset_s = namespace["onset_s"]
    utterances = namespace["utterances"]
    assert list(utterances["value"]) == ["Hello Ada.", "Please take the cup."]
    assert len(onset_s) == 2 and all(0.0 <= value < 1.0 for value in onset_s)
    assert "greet" in capsys.readouterr().out  # the table per condition
