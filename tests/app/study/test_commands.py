"""The shipped study end to end on the simulator: two participants, status, report, replay, export.

One module-wide run of `studies/gaze_handover.yaml` for P01 and P02 (four handovers) feeds every test here.
"""

from __future__ import annotations

import csv
import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.app.study.report import GAZE_SPEECH_WINDOW_S
from nicol.app.study_log import read_log
from nicol.hardware.interfaces import PERSON_EVENT_KINDS

REPO = Path(__file__).resolve().parents[3]
STUDY = REPO / "studies" / "gaze_handover.yaml"
ORDERS = {"P01": ["1-gaze-on", "2-gaze-off"], "P02": ["1-gaze-off", "2-gaze-on"]}


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("studies")
    for participant in ORDERS:
        code = main(
            [
                "study",
                "run",
                str(STUDY),
                "--participant",
                participant,
                "--out",
                str(folder),
                "--field",
                "experimenter=T",
            ]
        )
        assert code == 0
    return folder


def _trial(out: Path, participant: str, name: str) -> Path:
    return out / "gaze_handover" / participant / "session-1" / name


def _log(out: Path, participant: str = "P01", name: str = "1-gaze-on") -> Path:
    return _trial(out, participant, name) / "log.jsonl"


def test_two_participants_run_in_counterbalanced_order_with_a_log_speech_and_a_picture(out: Path) -> None:
    for participant, names in ORDERS.items():
        session = out / "gaze_handover" / participant / "session-1"
        assert sorted(path.name for path in session.iterdir()) == sorted(names)
        for name in names:
            folder = session / name
            assert (folder / "end.png").is_file() and list(folder.glob("say_*.wav"))
            records = read_log(folder / "log.jsonl")
            assert records[0]["condition"] == name.split("-", 1)[1] and records[0]["experimenter"] == "T"
            assert records[-1]["type"] == "summary" and records[-1]["status"] == "success"
            gaze_at_person = [r for r in records if r["type"] == "cue" and r.get("target") == "person_face"]
            assert bool(gaze_at_person) == name.endswith("gaze-on")


def test_status_shows_every_trial_done(out: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert main(["study", "status", str(STUDY), "--from", str(out)]) == 0
    text = capsys.readouterr().out
    assert "P01" in text and "P02" in text and text.count("done (success)") == 4


def test_the_report_has_each_condition_with_success_durations_and_latencies(out: Path, tmp_path: Path) -> None:
    assert main(["study", "report", str(STUDY), "--from", str(out), "--report-dir", str(tmp_path / "report")]) == 0
    page = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip(): line for line in page.splitlines() if line.startswith("| gaze-")}
    assert set(rows) == {"gaze-on", "gaze-off"}
    for row in rows.values():
        cells = [cell.strip() for cell in row.split("|")[1:-1]]
        assert cells[1] == "2" and cells[2].startswith("2/2") and "(n=2)" in cells[5] and "(n=2)" in cells[6]
    assert "(n=2)" in rows["gaze-on"].split("|")[8] and rows["gaze-off"].split("|")[8].strip() == "-"
    for name in ("durations.png", "latencies.png", "trials.csv", "conditions.csv"):
        assert (tmp_path / "report" / name).stat().st_size > 0
    assert "| take_latency_s |" in page and "- `take_latency_s`: from cue utterance, text 'Please take it.'" in page
    assert main(["study", "report", str(STUDY), "--from", str(out), "--report-dir", str(tmp_path / "report")]) == 2


def test_the_study_measure_and_the_gaze_to_speech_lag_per_trial_come_from_its_log(out: Path, tmp_path: Path) -> None:
    assert main(["study", "report", str(STUDY), "--from", str(out), "--report-dir", str(tmp_path / "report")]) == 0
    with (tmp_path / "report" / "trials.csv").open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4
    for row in rows:
        records = read_log(_log(out, row["participant"], f"{row['trial']}-{row['condition']}"))
        assert {r["event"] for r in records if r["type"] == "human"} <= PERSON_EVENT_KINDS
        cues = {r["cue_id"]: r for r in records if r["type"] == "cue"}
        started = {r["cue_id"]: r["sim_time_s"] for r in records if r["type"] == "cue_started"}
        ask = next(started[i] for i, cue in cues.items() if cue.get("text") == "Please take it.")
        took = next(r["sim_time_s"] for r in records if r.get("event") == "person_took")
        assert float(row["take_latency_s"]) == pytest.approx(took - ask, abs=5e-4)
        if row["condition"] == "gaze-off":
            assert row["gaze_to_speech_lag_s"] == ""
            continue
        # Two gazes at the person: the greeting's is followed by "Hello!" within the window; the offer's head
        # arrives before a long arm motion, so "Please take it." goes with the handover, not with that gaze.
        reached = [
            r["sim_time_s"]
            for r in records
            if r["type"] == "cue_ended" and cues[r["cue_id"]].get("target") == "person_face"
        ]
        hello = next(started[i] for i, cue in cues.items() if str(cue.get("text")).startswith("Hello"))
        assert len(reached) == 2 and ask - reached[1] > GAZE_SPEECH_WINDOW_S
        assert float(row["gaze_to_speech_lag_s"]) == pytest.approx(hello - reached[0], abs=5e-4)


def test_a_report_of_one_trial_per_condition_gives_means_without_a_standard_deviation(
    out: Path, tmp_path: Path
) -> None:
    import csv

    only = tmp_path / "P01-only"
    shutil.copytree(out / "gaze_handover" / "P01", only / "gaze_handover" / "P01")
    assert main(["study", "report", str(STUDY), "--from", str(only), "--report-dir", str(tmp_path / "report")]) == 0
    page = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "± 0.000" not in page and page.count("± — (n=1)") >= 4  # duration and latency of both conditions
    with (tmp_path / "report" / "conditions.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    durations = [row for row in rows if row["metric"] == "duration_s"]
    assert [row["condition"] for row in durations] == ["gaze-on", "gaze-off"]
    assert all(row["n"] == "1" and row["sd"] == "" and float(row["mean"]) > 0 for row in durations)


def test_every_trial_replays_identical(out: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for participant, names in ORDERS.items():
        for name in names:
            capsys.readouterr()
            assert main(["replay", str(_log(out, participant, name))]) == 0
            assert ": identical (" in capsys.readouterr().out


def _tampered(source: Path, target: Path, change: object) -> Path:
    records = read_log(source)
    assert callable(change)
    change(records)
    target.write_text("".join(json.dumps(record) + "\n" for record in records), encoding="utf-8")
    return target


def test_a_changed_decision_is_reported_at_its_tick_and_node(
    out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def change(records: list[dict[str, object]]) -> None:
        status = [r for r in records if r["type"] == "status" and r["status"] == "SUCCESS"][5]
        status["status"] = "FAILURE"
        seen.update(tick=status["tick"], node=status["node"])

    seen: dict[str, object] = {}
    log = _tampered(_log(out), tmp_path / "log.jsonl", change)
    capsys.readouterr()
    assert main(["replay", str(log)]) == 1
    line = capsys.readouterr().out.strip()
    assert f"diverged at tick {seen['tick']}, node {seen['node']!r}" in line and "FAILURE" in line and "SUCCESS" in line


def test_the_logged_perception_answer_is_fed_not_seen_again(
    out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def change(records: list[dict[str, object]]) -> None:
        perception = next(r for r in records if r["type"] == "perception")
        perception["position_m"] = [0.5, -0.3]

    log = _tampered(_log(out), tmp_path / "log.jsonl", change)
    capsys.readouterr()
    assert main(["replay", str(log)]) == 1
    line = capsys.readouterr().out
    assert "look_at '$object_position'" in line and "[0.5, -0.3]" in line  # the replayed gaze went where the log said


def test_a_changed_scenario_is_refused_unless_against_asks_for_its_decisions(
    out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "handover.yaml"
    text = (REPO / "scenarios" / "handover.yaml").read_text(encoding="utf-8")
    scenario.write_text(text + "# a comment\n", encoding="utf-8")
    capsys.readouterr()
    assert main(["replay", str(_log(out)), "--scenario", str(scenario)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has changed since the log was written" in err and "--against" in err
    assert main(["replay", str(_log(out)), "--against", str(scenario)]) == 0
    assert "the changed tree decides the same" in capsys.readouterr().out
    scenario.write_text(text.replace("say: Thank you!", "say: Thanks a lot!"), encoding="utf-8")
    assert main(["replay", str(_log(out)), "--against", str(scenario)]) == 1
    assert "say 'Thanks a lot!'" in capsys.readouterr().out


def test_a_real_robot_log_replays_its_decisions_with_the_person_fed(
    out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def change(records: list[dict[str, object]]) -> None:
        records[0]["backend"] = "real"

    log = _tampered(_log(out), tmp_path / "log.jsonl", change)
    capsys.readouterr()
    assert main(["replay", str(log)]) == 0
    text = capsys.readouterr().out
    assert ": identical (" in text and "the order of decisions is compared" in text


def test_the_elan_export_is_a_valid_eaf_with_one_tier_per_modality(out: Path, tmp_path: Path) -> None:
    import pympi

    eaf_path = tmp_path / "trial.eaf"
    assert main(["log", "export", str(_log(out)), "--to", "elan", "--out", str(eaf_path)]) == 0
    eaf = pympi.Elan.Eaf(str(eaf_path))
    assert set(eaf.get_tier_names()) == {
        "utterances",
        "gaze",
        "expressions",
        "motions",
        "person",
        "operator",
        "decisions",
        "waits",
        "notes",
        "tree",
    }
    records = read_log(_log(out))
    said = [r for r in records if r["type"] == "cue" and r["cue"] == "utterance"]
    utterances = sorted(eaf.get_annotation_data_for_tier("utterances"))
    assert [value for _, _, value in utterances] == [r["text"] for r in said]
    started = {r["cue_id"]: r for r in records if r["type"] == "cue_started"}
    assert utterances[0][0] == round(started[said[0]["cue_id"]]["wall_time_s"] * 1000)  # ms from started_utc
    _check_eaf_structure(eaf_path)
    assert main(["log", "export", str(_log(out)), "--to", "elan", "--out", str(eaf_path)]) == 2  # never overwritten


def _check_eaf_structure(path: Path) -> None:
    """The EAF 3.0 schema's structure and its keys: time slots, annotation ids and linguistic types resolve."""
    root = ET.parse(path).getroot()
    assert root.tag == "ANNOTATION_DOCUMENT" and root.get("FORMAT") and root.get("VERSION")
    order = [child.tag for child in root]
    assert order[0] == "HEADER" and order[1] == "TIME_ORDER"
    assert order.index("LINGUISTIC_TYPE") > max(i for i, tag in enumerate(order) if tag == "TIER")
    header = root.find("HEADER")
    assert header is not None and header.get("TIME_UNITS") == "milliseconds"
    slots = {slot.get("TIME_SLOT_ID"): int(slot.get("TIME_VALUE", "-1")) for slot in root.iter("TIME_SLOT")}
    types = {item.get("LINGUISTIC_TYPE_ID") for item in root.iter("LINGUISTIC_TYPE")}
    ids = [item.get("ANNOTATION_ID") for item in root.iter("ALIGNABLE_ANNOTATION")]
    assert len(ids) == len(set(ids)) > 10
    for tier in root.iter("TIER"):
        assert tier.get("TIER_ID") and tier.get("LINGUISTIC_TYPE_REF") in types
    for item in root.iter("ALIGNABLE_ANNOTATION"):
        start, end = slots[item.get("TIME_SLOT_REF1")], slots[item.get("TIME_SLOT_REF2")]
        assert 0 <= start < end
        assert item.find("ANNOTATION_VALUE") is not None


def test_the_csv_export_has_one_row_per_record_with_stable_columns(out: Path, tmp_path: Path) -> None:
    import csv

    from nicol.app.log_export import CSV_COLUMNS

    logs = [_log(out), _log(out, "P02", "2-gaze-on")]
    target = tmp_path / "events.csv"
    assert main(["log", "export", *map(str, logs), "--to", "csv", "--out", str(target)]) == 0
    with target.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == sum(len(read_log(log)) for log in logs)
    cue = next(row for row in rows if row["type"] == "cue" and row["cue"] == "utterance")
    assert float(cue["started_sim_s"]) >= float(cue["sim_time_s"]) and float(cue["ended_sim_s"]) > float(
        cue["started_sim_s"]
    )
    assert {row["participant"] for row in rows} == {"P01", "P02"} and rows[5]["trial"] in ("1", "2")


def test_the_timeline_plot_is_written(out: Path, tmp_path: Path) -> None:
    target = tmp_path / "t.png"
    assert main(["log", "plot", str(_log(out)), "--out", str(target)]) == 0
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["log", "plot", str(_log(out)), "--out", str(tmp_path / "t.txt")]) == 2


def test_a_study_run_again_has_nothing_left_and_redo_keeps_the_first(out: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    first = _log(copy, "P02", "1-gaze-off").read_bytes()
    assert (
        main(["study", "run", str(STUDY), "--participant", "P02", "--out", str(copy), "--field", "experimenter=T"]) == 0
    )
    assert _log(copy, "P02", "1-gaze-off").read_bytes() == first
    assert (
        main(
            [
                "study",
                "run",
                str(STUDY),
                "--participant",
                "P02",
                "--out",
                str(copy),
                "--field",
                "experimenter=T",
                "--redo",
                "1",
            ]
        )
        == 0
    )
    assert (_trial(copy, "P02", "1-gaze-off.aborted-1") / "log.jsonl").read_bytes() == first
    assert _log(copy, "P02", "1-gaze-off").read_bytes() != first
