"""`log plot`: read from the figure's artists: every bar labelled, no label over another or off the figure, the
operator's decisions and the robot's waits as bars of their own, the run's outcome in the tree bar's colour."""

from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path
from typing import Any

import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.text import Text

from nicol.app.log_export import elan_annotations
from nicol.app.log_plot import OUTCOME_COLOURS, plot_log, timeline_figure

CUE = "Hello, I am NICOL. I will hand you the cup now, please wait a moment."


def _cue(cue_id: int, cue: str, start: float, end: float, **fields: Any) -> list[dict[str, Any]]:
    at = {"node": f"n{cue_id}", "cue_id": cue_id}
    return [
        {"type": "cue", "sim_time_s": start, "wall_time_s": start, "cue": cue, **at, **fields},
        {"type": "cue_started", "sim_time_s": start, "wall_time_s": start, **at},
        {"type": "cue_ended", "sim_time_s": end, "wall_time_s": end, "outcome": "reached", **at},
    ]


def _at(kind: str, time_s: float, **fields: Any) -> dict[str, Any]:
    return {"type": kind, "sim_time_s": time_s, "wall_time_s": time_s, **fields}


# A decision nobody answers for 10 s, a note, a 15 s wait, a decision the operator answers, and the run failing.
DECIDED = [
    {"type": "header", "started_utc": "2026-05-04T10:00:05+00:00", "scenario": "s"},
    _at("status", 0.0, node="root", status="started"),
    _at("decision", 1.6, node="d", state="open", question="Did they say yes?", default="yes", timeout_s=10.0),
    _at("decision", 11.6, node="d", state="answered", question="Did they say yes?", option="yes", source="default"),
    _at("note", 11.6, node="note", message="answered yes"),
    _at("wait", 11.6, node="wait 15.0", state="started", duration_s=15.0, waits_for="time"),
    _at("wait", 26.6, node="wait 15.0", state="ended", outcome="elapsed"),
    _at("decision", 26.6, node="e", state="open", question="Again?", default="no", timeout_s=5.0),
    _at("decision", 27.0, node="e", state="answered", question="Again?", option="yes", source="operator"),
    _at("status", 27.1, node="root", status="FAILURE"),
    _at("summary", 27.1, status="failure"),
]

CROWDED = [
    {"type": "header", "started_utc": "2026-05-04T10:00:05+00:00", "scenario": "handover", "participant": "P01"},
    {"type": "status", "sim_time_s": 0.0, "wall_time_s": 0.0, "node": "root", "status": "started"},
    *_cue(1, "utterance", 0.0, 2.0, text=CUE),
    *_cue(2, "utterance", 2.1, 3.0, text="Please take it."),
    *_cue(3, "gaze", 0.0, 0.4, target="person_face"),
    *_cue(4, "expression", 0.1, 0.5, expression="happiness"),
    *_cue(5, "expression", 0.3, 0.9, expression="neutral"),
    *_cue(6, "motion", 3.0, 9.0, motion="handover", arm="right", object="grasp_object"),
    {"type": "human", "sim_time_s": 9.1, "wall_time_s": 9.1, "event": "person_grabbed", "subject": "cup"},
    {"type": "human", "sim_time_s": 9.2, "wall_time_s": 9.2, "event": "person_took", "subject": "cup"},
    {"type": "operator", "sim_time_s": 9.25, "wall_time_s": 9.25, "action": "pause"},
    {"type": "status", "sim_time_s": 9.3, "wall_time_s": 9.3, "node": "root", "status": "SUCCESS"},
    {"type": "summary", "status": "success", "sim_time_s": 9.3, "wall_time_s": 9.3},
]


def _figure(records: list[dict[str, Any]]) -> Figure:
    return timeline_figure(records, elan_annotations(Path("log.jsonl"), records, clock="sim"), clock="sim")


def _texts(figure: Figure) -> list[Text]:
    """The texts drawn: not empty, and no label of a tick outside the axis' limits (matplotlib keeps those)."""
    outside: set[int] = set()
    for axes in figure.axes:
        for axis, (low, high) in ((axes.xaxis, axes.get_xlim()), (axes.yaxis, axes.get_ylim())):
            for tick in axis.get_major_ticks():
                if not low <= tick.get_loc() <= high:
                    outside.update((id(tick.label1), id(tick.label2)))
    found = [text for text in figure.findobj(Text) if text.get_visible() and text.get_text().strip()]
    return [text for text in found if id(text) not in outside]


@pytest.mark.parametrize("records", [CROWDED, DECIDED], ids=["crowded", "decided"])
def test_no_label_overlaps_another_or_leaves_the_figure(records: list[dict[str, Any]]) -> None:
    figure = _figure(records)
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    page = figure.bbox
    boxes = [(text.get_text(), text.get_window_extent(renderer)) for text in _texts(figure)]
    for name, box in boxes:
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, name
    for (first, one), (second, other) in combinations(boxes, 2):
        assert not one.overlaps(other), (first, second)


def test_every_bar_has_a_label_motions_person_and_operator_too() -> None:
    figure = _figure(CROWDED)
    (axes,) = figure.axes
    for tier in ("utterances", "motions", "person", "operator", "expressions"):
        (bars,) = [collection for collection in axes.collections if collection.get_gid() == tier]
        labels = [text for text in axes.texts if text.get_gid() == f"label {tier}"]
        assert len(labels) == len(bars.get_paths()) > 0, tier
    motion = next(text.get_text() for text in axes.texts if text.get_gid() == "label motions")
    assert motion.startswith("handover right")


def _span_s(figure: Figure, tier: str) -> list[tuple[float, float]]:
    (bars,) = [collection for collection in figure.axes[0].collections if collection.get_gid() == tier]
    return [(round(p.get_extents().x0, 3), round(p.get_extents().x1, 3)) for p in bars.get_paths()]


def test_the_operators_decision_and_the_robots_wait_are_bars_not_gaps() -> None:
    figure = _figure(DECIDED)
    assert _span_s(figure, "decisions") == [(1.6, 11.6), (26.6, 27.0)]
    assert _span_s(figure, "waits") == [(11.6, 26.6)]
    notes = [text.get_text() for text in figure.axes[0].texts if text.get_gid() == "label notes"]
    assert notes == ["answered yes"]
    rows = [label.get_text() for label in figure.axes[0].get_yticklabels()]
    assert {"decisions", "waits", "notes", "tree"} <= set(rows)


def test_the_tree_bar_is_coloured_by_the_outcome_with_a_legend() -> None:
    for records, outcome in ((CROWDED, "success"), (DECIDED, "failure")):
        figure = _figure(records)
        (tree,) = [collection for collection in figure.axes[0].collections if collection.get_gid() == "tree"]
        assert tuple(tree.get_facecolor()[0][:3]) == to_rgba(OUTCOME_COLOURS[outcome])[:3]
        legend = figure.legends[0] if figure.legends else figure.axes[0].get_legend()
        assert legend is not None and f"run: {outcome}" in [text.get_text() for text in legend.get_texts()]
    assert to_rgba(OUTCOME_COLOURS["success"]) != to_rgba(OUTCOME_COLOURS["failure"])


def test_the_plot_is_written_as_a_png(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    log.write_text("".join(json.dumps(record) + "\n" for record in DECIDED), encoding="utf-8")
    assert plot_log(log, tmp_path / "t.png") == len(elan_annotations(log, DECIDED))
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
