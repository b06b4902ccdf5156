"""The report's figures, from the cue timing records of a log."""

from __future__ import annotations

import math

from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import PathCollection

from nicol.app.log_export import cue_timings
from nicol.app.study.report import (
    ConditionFigures,
    durations_figure,
    gaze_to_speech_lags,
    latencies_figure,
    trial_figures,
)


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


def test_one_trial_has_a_mean_and_no_standard_deviation() -> None:
    from nicol.app.study.report import spread_text

    assert spread_text([31.5]) == "31.500 ± — (n=1)"
    assert spread_text([31.0, 33.0]) == "32.000 ± 1.414 (n=2)"  # the sample SD (n - 1)
    assert spread_text([]) == "-"


def _conditions() -> dict[str, ConditionFigures]:
    return {
        "gaze-on": ConditionFigures("gaze-on", values={"duration_s": [31.5, 31.5, 33.6], "handover_latency_s": [2.0]}),
        "gaze-off": ConditionFigures("gaze-off", values={"duration_s": [29.5]}),
    }


def _legend_entries(axes: Axes) -> list[str]:
    legend = axes.get_legend() or (axes.figure.legends[0] if axes.figure.legends else None)
    assert legend is not None
    return [text.get_text() for text in legend.get_texts()]


def _unexplained_markers(axes: Axes, entries: list[str]) -> list[Artist]:
    """Markers and bars drawn without a legend entry: a scatter, a line with markers, an error bar's caps and bars
    count as explained when their container (the error bar) has an entry."""
    explained: set[int] = set()
    for container in axes.containers:
        if container.get_label() in entries:
            explained.update(id(child) for child in container.get_children())
    drawn = [*axes.collections, *[line for line in axes.lines if line.get_marker() not in (None, "None", "")]]
    return [a for a in drawn if id(a) not in explained and a.get_label() not in entries]


def test_the_durations_plot_has_a_title_a_zero_based_axis_a_legend_for_every_marker_and_n_per_condition() -> None:
    figure = durations_figure(_conditions())
    (axes,) = figure.axes
    assert axes.get_title()
    assert axes.get_ylim()[0] == 0 and axes.get_ylim()[1] > 33.6
    entries = _legend_entries(axes)
    assert any("trial" in entry for entry in entries) and any("mean" in entry and "SD" in entry for entry in entries)
    assert _unexplained_markers(axes, entries) == []
    assert [label.get_text() for label in axes.get_xticklabels()] == ["gaze-on\n(n=3)", "gaze-off\n(n=1)"]


def _points(axes: Axes) -> list[tuple[float, float]]:
    """The scattered dots (an error bar's lines are a collection too, without dots)."""
    dots = [collection for collection in axes.collections if isinstance(collection, PathCollection)]
    return [(float(x), float(y)) for collection in dots for x, y in collection.get_offsets()]


def test_points_of_one_condition_are_jittered_apart_the_same_way_every_time() -> None:
    points = _points(durations_figure(_conditions()).axes[0])
    on = [(x, y) for x, y in points if abs(x) < 0.5]
    assert len(on) == 3 and len({x for x, _ in on}) == 3  # the two 31.5 s trials are two dots, side by side
    assert all(abs(x) <= 0.25 for x, _ in on)  # still over their condition's tick
    assert points == _points(durations_figure(_conditions()).axes[0])


def test_the_latency_panels_have_titles_zero_based_axes_a_legend_and_n_per_condition() -> None:
    figure = latencies_figure(_conditions())
    for axes in figure.axes:
        assert axes.get_title() and axes.get_ylim()[0] == 0
        assert _unexplained_markers(axes, _legend_entries(axes)) == []
    ticks = [label.get_text() for label in figure.axes[0].get_xticklabels()]
    assert ticks == ["gaze-on\n(n=1)", "gaze-off\n(n=0)"]
