"""`nicol-app log plot LOG --out t.png`: one timeline row per modality, the operator's decisions, the robot's
waits, the notes and the tree's status, with matplotlib.

The rows are the ELAN export's tiers (`log_export.ELAN_TIERS`: the same annotations; a tier without any is left
out), on the robot's clock by default (a simulator runs faster than real time; `clock="wall"` for the wall clock a
video shows). Every bar has its label above it, in as many lanes as keep the labels apart and inside the figure;
the tree's bar is coloured by how the run ended, which the legend says.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nicol.app.log_export import ELAN_TIERS, Annotation, ExportError, elan_annotations
from nicol.app.study_log import read_records

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PLOT_SUFFIXES = (".png", ".svg", ".pdf")
TIER_COLOURS = {
    "utterances": "tab:blue",
    "gaze": "tab:green",
    "expressions": "tab:orange",
    "motions": "tab:red",
    "person": "tab:purple",
    "operator": "tab:brown",
    "decisions": "tab:pink",
    "waits": "tab:olive",
    "notes": "tab:cyan",
}
OUTCOME_COLOURS = {"success": "#2ca02c", "failure": "#d62728"}
OTHER_OUTCOME_COLOUR = "#7f7f7f"  # stopped, cut off
FIGURE_WIDTH_IN = 12.0
LEFT_IN, RIGHT_IN, TOP_IN, BOTTOM_IN = 1.0, 0.2, 0.75, 0.6  # room for the row names, title and legend, time axis
BAR_IN, LANE_IN, ROW_GAP_IN = 0.2, 0.17, 0.12
LABEL_FONT_PT = 7
LABEL_GAP_IN = 0.06  # between two labels in one lane
MIN_BAR_IN = 0.03  # an instant (a timeout that ended at once, a note) still shows as a bar this wide
MAX_LABEL_CHARS = 40  # a label longer than this and than its bar is cut short (the ELAN export has it all)


def plot_log(log: Path, out: Path, *, clock: str = "sim", overwrite: bool = False) -> int:
    """Draw the timeline; returns the number of bars drawn."""
    if out.suffix.lower() not in PLOT_SUFFIXES:
        raise ExportError(f"write a {', '.join(PLOT_SUFFIXES)} file", source=str(out), field="--out")
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise ExportError("already exists; choose another --out or pass --overwrite", source=str(out))
    records = read_records(log)
    annotations = elan_annotations(log, records, clock=clock)
    figure = timeline_figure(records, annotations, clock=clock)
    import matplotlib.pyplot as plt

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(out, dpi=120)
    except OSError as error:
        raise ExportError(f"cannot write: {error.strerror or error}", source=str(out)) from None
    finally:
        plt.close(figure)
    return len(annotations)


def run_outcome(records: Sequence[dict[str, Any]]) -> str:
    summary = records[-1] if records and records[-1].get("type") == "summary" else None
    return str(summary.get("status")) if summary is not None else "cut off"


def timeline_figure(records: Sequence[dict[str, Any]], annotations: Sequence[Annotation], *, clock: str) -> Figure:
    """The timeline as a figure: its height grows with the label lanes a row needs, its width is a page's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    tiers = [tier for tier in ELAN_TIERS if any(item.tier == tier for item in annotations)]
    end_s = max((item.end_ms / 1000 for item in annotations), default=1.0)
    span_s = (0.0, max(end_s * 1.01, 1.0))
    axes_width_in = FIGURE_WIDTH_IN - LEFT_IN - RIGHT_IN
    figure = plt.figure(figsize=(FIGURE_WIDTH_IN, 2.0))
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    s_per_in = (span_s[1] - span_s[0]) / axes_width_in

    def width_s(text: str) -> float:
        drawn = figure.text(0, 0, text, fontsize=LABEL_FONT_PT)
        width_in = float(drawn.get_window_extent(renderer).width) / figure.dpi
        drawn.remove()
        return width_in * s_per_in

    rows = [_lay_out(tier, annotations, span_s, width_s, s_per_in) for tier in tiers]
    rows_in = sum(BAR_IN + LANE_IN * row.lanes + ROW_GAP_IN for row in rows)
    height_in = TOP_IN + max(rows_in, 0.5) + BOTTOM_IN
    figure.set_size_inches(FIGURE_WIDTH_IN, height_in)
    axes = figure.add_axes(
        (
            LEFT_IN / FIGURE_WIDTH_IN,
            BOTTOM_IN / height_in,
            axes_width_in / FIGURE_WIDTH_IN,
            max(rows_in, 0.5) / height_in,
        )
    )
    outcome = run_outcome(records)
    base_in = max(rows_in, 0.5)
    ticks: list[float] = []
    for row in rows:  # top to bottom, in inches from the axes' bottom (the y axis is in inches)
        base_in -= ROW_GAP_IN / 2 + LANE_IN * row.lanes + BAR_IN
        colour = OUTCOME_COLOURS.get(outcome, OTHER_OUTCOME_COLOUR) if row.tier == "tree" else TIER_COLOURS[row.tier]
        _draw_row(axes, row, base_in, colour)
        ticks.append(base_in + BAR_IN / 2)
        base_in -= ROW_GAP_IN / 2
    axes.set_ylim(0, max(rows_in, 0.5))
    axes.set_xlim(*span_s)
    axes.set_yticks(ticks, [row.tier for row in rows])
    axes.tick_params(axis="y", length=0)
    axes.set_xlabel("robot clock [s]" if clock == "sim" else "wall clock since started_utc [s]")
    axes.grid(axis="x", alpha=0.3)
    header = records[0] if records else {}
    who = " ".join(str(header.get(key)) for key in ("participant", "session", "condition") if header.get(key))
    figure.suptitle(
        f"{header.get('scenario', '')} {who}".strip() + f": {outcome}",
        x=LEFT_IN / FIGURE_WIDTH_IN,
        y=1 - 0.12 / height_in,
        ha="left",
        va="top",
        fontsize=11,
    )
    tree_colour = OUTCOME_COLOURS.get(outcome, OTHER_OUTCOME_COLOUR)
    figure.legend(
        handles=[Patch(facecolor=tree_colour, label=f"run: {outcome}")],
        loc="upper right",
        bbox_to_anchor=(1 - RIGHT_IN / FIGURE_WIDTH_IN, 1 - 0.06 / height_in),
        fontsize=8,
        title="tree bar",
        title_fontsize=8,
        frameon=False,
    )
    return figure


class _Row:
    """One tier's bars [s] and their labels: (x [s], lane, text), lane 0 nearest the bar."""

    def __init__(self, tier: str) -> None:
        self.tier = tier
        self.bars: list[tuple[float, float]] = []
        self.labels: list[tuple[float, int, str]] = []
        self.lanes = 1


def _lay_out(
    tier: str, annotations: Sequence[Annotation], span_s: tuple[float, float], width_s: Any, s_per_in: float
) -> _Row:
    """Each label at its bar's start (moved left where it would leave the axes), in the first lane where it keeps
    clear of the label before it."""
    row = _Row(tier)
    gap_s = LABEL_GAP_IN * s_per_in
    lane_ends: list[float] = []
    for item in sorted((item for item in annotations if item.tier == tier), key=lambda item: item.start_ms):
        start_s, end_s = item.start_ms / 1000, item.end_ms / 1000
        row.bars.append((start_s, max(end_s - start_s, MIN_BAR_IN * s_per_in)))
        text = " ".join(item.value.split())
        width = width_s(text)
        fits = max(MAX_LABEL_CHARS, int(len(text) * (end_s - start_s) / width)) if width > 0 else len(text)
        if len(text) > fits:  # longer than both its bar and MAX_LABEL_CHARS
            text = text[: fits - 1] + "…"
            width = width_s(text)
        x = max(span_s[0], min(start_s, span_s[1] - width - gap_s))
        lane = next((index for index, lane_end in enumerate(lane_ends) if lane_end + gap_s <= x), len(lane_ends))
        if lane == len(lane_ends):
            lane_ends.append(0.0)
        lane_ends[lane] = x + width
        row.labels.append((x, lane, text))
    row.lanes = max(1, len(lane_ends))
    return row


def _draw_row(axes: Axes, row: _Row, base_in: float, colour: str) -> None:
    bars = axes.broken_barh(row.bars, (base_in, BAR_IN), facecolors=colour, alpha=0.85)
    bars.set_gid(row.tier)
    for x, lane, text in row.labels:
        axes.text(
            x,
            base_in + BAR_IN + LANE_IN * (lane + 0.5),
            text,
            fontsize=LABEL_FONT_PT,
            va="center",
            ha="left",
            gid=f"label {row.tier}",
            clip_on=False,
        )
