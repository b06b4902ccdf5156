"""Exports of crafted logs: cue timings joined by id, ELAN times from started_utc with a video's offset."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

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
