"""The report's figures, from the cue timing records of a log."""

from __future__ import annotations

import math

from nicol.app.study.report import trial_figures


def _cue(
    cue_id: int, cue: str, asked: float, started: float, ended: float, **fields: object
) -> list[dict[str, object]]:
    return [
        {"type": "cue", "sim_time_s": asked, "wall_time_s": asked, "cue_id": cue_id, "cue": cue, **fields},
        {"type": "cue_started", "sim_time_s": started, "wall_time_s": started, "cue_id": cue_id},
        {"type": "cue_ended", "sim_time_s": ended, "wall_time_s": ended, "cue_id": cue_id, "outcome": "reached"},
    ]


def test_handover_latency_gaze_to_speech_lag_and_onsets_come_from_the_cue_records() -> None:
    records = [
        {"type": "header"},
        *_cue(1, "gaze", 0.0, 0.05, 0.7, target="person_face"),
        *_cue(2, "utterance", 0.9, 1.0, 2.0, text="hi"),
        *_cue(3, "gaze", 2.0, 2.05, 2.5, target="[0.5, -0.3]"),
        *_cue(4, "utterance", 2.6, 2.7, 3.0, text="no lag: the last gaze was not at the person"),
        *_cue(5, "motion", 4.0, 4.1, 6.0, motion="handover", arm="right"),
        {"type": "human", "sim_time_s": 3.0, "wall_time_s": 3.0, "event": "person_took"},  # before the offer
        {"type": "human", "sim_time_s": 7.35, "wall_time_s": 7.35, "event": "person_took"},
        {"type": "summary", "status": "success", "sim_time_s": 9.5},
    ]
    figures = trial_figures(records)
    assert figures["duration_s"] == 9.5
    assert math.isclose(figures["handover_latency_s"] or 0, 7.35 - 4.1)
    assert math.isclose(figures["gaze_to_speech_lag_s"] or 0, 1.0 - 0.7)
    assert math.isclose(figures["utterance_onset_s"] or 0, 0.1) and math.isclose(figures["motion_onset_s"] or 0, 0.1)


def test_a_trial_without_a_handover_or_gaze_at_the_person_has_no_such_figure() -> None:
    records = [
        {"type": "header"},
        *_cue(1, "utterance", 0.0, 0.05, 1.0, text="hi"),
        {"type": "summary", "status": "failure", "sim_time_s": 2.0},
    ]
    figures = trial_figures(records)
    assert figures["handover_latency_s"] is None and figures["gaze_to_speech_lag_s"] is None
