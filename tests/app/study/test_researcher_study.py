"""The researcher's study of issue 26, written from the docs: `studies/announce_handover.yaml` and its scenario.

It passes `check` only when it will run as written: the shipped files pass `check --strict` and `study check`,
run one participant's two trials (one per condition) to success, and report, replay and export; and each mistake
a researcher could make in them that would make the run go wrong is refused, at the line of the mistake.
"""

from __future__ import annotations

import csv
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.app.study_log import read_log

REPO = Path(__file__).resolve().parents[3]
SCENARIO = REPO / "scenarios" / "announce_handover.yaml"
STUDY = REPO / "studies" / "announce_handover.yaml"
P01_TRIALS = ["1-announce", "2-silent"]  # the Williams order of the first participant
ANNOUNCEMENT = "I will pick up the cup."


def _texts(log: Path) -> list[str]:
    return [record["text"] for record in read_log(log) if record.get("type") == "cue" and record["cue"] == "utterance"]


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One participant's session: the announce trial, then the silent one."""
    folder = tmp_path_factory.mktemp("studies")
    argv = ["study", "run", str(STUDY), "--participant", "P01", "--out", str(folder), "--field", "experimenter=T"]
    assert main(argv) == 0
    return folder


def _log(out: Path, name: str) -> Path:
    return out / "announce_handover" / "P01" / "session-1" / name / "log.jsonl"


def test_the_shipped_study_and_its_scenario_pass_every_check(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(SCENARIO), "--strict"]) == 0
    assert main(["study", "check", str(STUDY), "--strict"]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.out + captured.err
    assert "announce: announce_handover (50 nodes), announce=true" in captured.out
    assert "silent: announce_handover (50 nodes), announce=false" in captured.out


def test_one_trial_of_each_condition_runs_to_success(out: Path) -> None:
    for name in P01_TRIALS:
        records = read_log(_log(out, name))
        assert records[-1]["type"] == "summary"
        assert records[-1]["status"] == "success", records[-1]
        assert records[-1]["incidents"] == []
        assert records[0]["condition"] == name.split("-", 1)[1]
        took = [r for r in records if r.get("type") == "human" and r["event"] == "person_took"]
        assert [r["subject"] for r in took] == ["cup"]
        decision = [r for r in records if r.get("type") == "decision" and r["state"] == "answered"]
        assert [(r["option"], r["source"]) for r in decision] == [("yes", "default")]  # the mug moved aside
        motions = [(r["motion"], r.get("object")) for r in records if r.get("type") == "cue" and r["cue"] == "motion"]
        assert ("pick_up", "mug") in motions and ("pick_up", "cup") in motions
    announced = _texts(_log(out, "1-announce"))
    silent = _texts(_log(out, "2-silent"))
    assert ANNOUNCEMENT in announced and "I will move the mug out of the way." in announced
    assert not [text for text in silent if text.startswith("I will")]
    assert "Please take it." in announced and "Please take it." in silent


def _take_latency_s(log: Path) -> float:
    """The measure from the log's own records: "Please take it." starting to the person taking the cup."""
    records = read_log(log)
    asked = next(r["cue_id"] for r in records if r.get("type") == "cue" and r.get("text") == "Please take it.")
    started = next(r["sim_time_s"] for r in records if r.get("type") == "cue_started" and r["cue_id"] == asked)
    took = next(r["sim_time_s"] for r in records if r.get("type") == "human" and r["event"] == "person_took")
    return float(took - started)


def test_the_report_gives_the_measure_per_trial_and_condition(out: Path, tmp_path: Path) -> None:
    report = tmp_path / "report"
    assert main(["study", "report", str(STUDY), "--from", str(out), "--report-dir", str(report)]) == 0
    with (report / "trials.csv").open() as file:
        rows = {row["condition"]: row for row in csv.DictReader(file)}
    assert set(rows) == {"announce", "silent"}
    for name in P01_TRIALS:
        latency_s = float(rows[name.split("-", 1)[1]]["take_latency_s"])
        assert latency_s == pytest.approx(_take_latency_s(_log(out, name)), abs=5e-4)  # (to the ms)
        assert 0 < latency_s < 5
    assert "take_latency_s" in (report / "report.md").read_text()
    assert (report / "durations.png").stat().st_size > 0


def test_a_trial_replays_identical_from_another_working_folder(
    out: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    for name in P01_TRIALS:
        capsys.readouterr()
        assert main(["replay", str(_log(out, name))]) == 0
        assert ": identical (" in capsys.readouterr().out


def test_a_trial_exports_to_elan_with_the_decision_and_the_words(out: Path, tmp_path: Path) -> None:
    eaf = tmp_path / "P01-1.eaf"
    assert main(["log", "export", str(_log(out, "1-announce")), "--to", "elan", "--out", str(eaf)]) == 0
    tiers = {
        tier.get("TIER_ID"): [value.text for value in tier.iter("ANNOTATION_VALUE")]
        for tier in ET.parse(eaf).getroot().iter("TIER")
    }
    assert ANNOUNCEMENT in tiers["utterances"] and "Please take it." in tiers["utterances"]
    assert any("Move the mug out of the way first?" in str(value) for value in tiers["decisions"])
    assert tiers["tree"]


def test_nobody_taking_the_cup_puts_it_back(tmp_path: Path) -> None:
    """The fallback as written: a person who never reaches out; after the take's timeout NICOL puts the cup back."""
    text = SCENARIO.read_text()
    steps = re.search(r"    script:\n(      - .*\n)+", text)
    assert steps is not None
    scenario = tmp_path / "announce_handover.yaml"
    scenario.write_text(text.replace(steps.group(0), "    script: []   # nobody reaches out\n"))
    log = tmp_path / "log.jsonl"
    argv = ["run", str(scenario), "--set", "take_timeout_s=3", "--log", str(log), "--out-dir", str(tmp_path / "o")]
    assert main(argv) == 1
    records = read_log(log)
    assert records[-1]["failed_node"] == "fail 'nobody took the cup'"
    assert records[-1]["incidents"] == []
    places = [r for r in records if r.get("type") == "leaf_end" and r["node"] == "place"]
    placed = [(r["approach"]["object"], r["status"]) for r in places]
    assert placed == [("mug", "succeeded"), ("cup", "succeeded")]  # the mug aside, then the cup back
    waits = [r for r in records if r.get("type") == "wait" and r["node"] == "wait for the take"]
    assert [(r["state"], r.get("duration_s"), r.get("outcome")) for r in waits] == [
        ("started", 3.0, None),
        ("ended", None, "timed out"),
    ]


@dataclass(frozen=True)
class Mutation:
    """A mistake in one of the researcher's files: `old` replaced by `new`; the message must name the line that
    holds `marker` (default: `new`)."""

    name: str
    file: str  # "scenario" or "study"
    old: str
    new: str
    marker: str = ""
    warning: bool = False  # a person phrase nothing says: a warning, refused only with --strict


MUTATIONS = [
    Mutation("timeout as text", "scenario", "  take_timeout_s: 15 ", "  take_timeout_s: 15 s "),
    Mutation(
        "offer says other words than the person waits for",
        "scenario",
        "      - say: Please take it.",
        "      - say: Here you are, the cup.",
        marker="robot_says: please take it",
        warning=True,
    ),
    Mutation("mug too small to grasp", "scenario", "radius_m: 0.04, height_m: 0.07", "radius_m: 0.02, height_m: 0.07"),
    Mutation("override of the wrong type", "study", "blackboard: {announce: true}", 'blackboard: {announce: "yes"}'),
    Mutation("mistyped key in the study", "study", "blackboard: {announce: false}", "blackboard: {anounce: false}"),
    Mutation("unknown person event", "study", "to: {person: person_took}", "to: {person: person_takes}"),
    Mutation("decision default not an option", "scenario", '        default: "yes"', '        default: "maybe"'),
    Mutation("subtree from outside the folder", "scenario", "seed: 0\n", "seed: 0\ninclude: [../common.yaml]\n"),
]


def _copies(tmp_path: Path, mutation: Mutation | None = None) -> tuple[Path, Path]:
    """The scenario and the study copied side by side as shipped, with the mutation made in one of them."""
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "studies").mkdir()
    (tmp_path / "common.yaml").write_text("subtrees:\n  hello:\n    say: Hello!\n")  # there, but outside
    scenario, study = tmp_path / "scenarios" / SCENARIO.name, tmp_path / "studies" / STUDY.name
    for shipped, copy, kind in ((SCENARIO, scenario, "scenario"), (STUDY, study, "study")):
        text = shipped.read_text()
        if mutation is not None and kind == mutation.file:
            assert text.count(mutation.old) == 1, mutation.old
            text = text.replace(mutation.old, mutation.new)
        copy.write_text(text)
    return scenario, study


def _mutated(tmp_path: Path, mutation: Mutation) -> tuple[Path, Path, int]:
    """The copies with the mutation made; and the line its message must name."""
    scenario, study = _copies(tmp_path, mutation)
    mutated = scenario if mutation.file == "scenario" else study
    marker = mutation.marker or mutation.new.strip().splitlines()[-1]
    lines = [number for number, line in enumerate(mutated.read_text().splitlines(), 1) if marker.strip() in line]
    assert len(lines) == 1, marker
    return scenario, study, lines[0]


def _named_line(output: str, file: Path) -> int:
    """The line number of the one `file:line:col:` message about `file` in the output (one line, no traceback)."""
    assert "Traceback" not in output
    named = re.escape(f"{file.parent.name}/{file.name}")
    found = re.findall(rf"^(?:error: |warning: )?\S*{named}:(\d+):\d+: .+$", output, re.MULTILINE)
    assert len(found) == 1, output
    return int(found[0])


@pytest.mark.parametrize("mutation", MUTATIONS, ids=[mutation.name for mutation in MUTATIONS])
def test_a_mistake_that_would_make_the_run_go_wrong_is_refused_at_its_line(
    mutation: Mutation, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario, study, line = _mutated(tmp_path, mutation)
    mutated = scenario if mutation.file == "scenario" else study
    commands = [["study", "check", str(study), "--strict"]]
    if mutation.file == "scenario":
        commands.append(["check", str(scenario), "--strict"])
    for argv in commands:
        capsys.readouterr()
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        assert _named_line(captured.out + captured.err, mutated) == line, argv
    if mutation.warning:  # without --strict: warned, and the run would go on
        for argv in (["check", str(scenario)], ["study", "check", str(study)]):
            capsys.readouterr()
            assert main(argv) == 0, argv
            captured = capsys.readouterr()
            output = captured.out + captured.err
            assert f"scenarios/{scenario.name}:{line}:" in output and "matches nothing the tree says" in output


def test_the_shipped_files_pass_the_same_copy_unmutated(tmp_path: Path) -> None:
    """The mutations' control: the copies side by side, unchanged, pass both checks under --strict."""
    scenario, study = _copies(tmp_path)
    assert main(["check", str(scenario), "--strict"]) == 0
    assert main(["study", "check", str(study), "--strict"]) == 0
