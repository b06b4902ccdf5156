"""The report's figures, from the cue timing records of a log."""

from __future__ import annotations

import math

from nicol.app.log_export import cue_timings
from nicol.app.study.report import gaze_to_speech_lags, trial_figures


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


def test_a_gaze_is_not_paired_with_words_said_after_a_motion_long_after_it() -> None:
    # The offer: the head reaches the person at 9.3 s, the arm moves for 1.7 s, then "Please take it." at 11.1 s.
    # Those words belong to the handover, not to the gaze: only the greeting's lag (1.0 - 0.75) counts.
    records = [
        {"type": "header"},
        *_cue(1, "gaze", 0.0, 0.05, 0.75, target="person_face"),
        *_cue(2, "utterance", 0.95, 1.0, 3.65, text="Hello!"),
        *_cue(3, "gaze", 8.5, 8.55, 9.3, target="person_face"),
        *_cue(4, "motion", 9.3, 9.35, 11.0, motion="handover", arm="right"),
        *_cue(5, "utterance", 11.05, 11.1, 12.4, text="Please take it."),
        {"type": "summary", "status": "success", "sim_time_s": 16.0},
    ]
    assert math.isclose(trial_figures(records)["gaze_to_speech_lag_s"] or 0, 0.25)


def test_words_begun_while_the_head_turns_have_a_negative_lag_and_a_later_gaze_ends_the_window() -> None:
    records = [
        {"type": "header"},
        *_cue(1, "gaze", 0.0, 0.05, 0.8, target="person_face"),
        *_cue(2, "utterance", 0.5, 0.6, 2.0, text="Hi there"),  # begun before the head arrived: -0.2
        *_cue(3, "gaze", 3.0, 3.05, 3.5, target="person_hand"),
        *_cue(4, "gaze", 3.6, 3.65, 4.0, target="[0.5, -0.3]"),  # the head leaves before anything is said
        *_cue(5, "utterance", 4.1, 4.2, 5.0, text="not the hand's: the head looked away"),
        {"type": "summary", "status": "success", "sim_time_s": 6.0},
    ]
    assert gaze_to_speech_lags(cue_timings(records)) == [-0.2]
