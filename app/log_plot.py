"""`nicol-app log plot LOG --out t.png`: one timeline row per modality and the tree's status, with matplotlib.

The rows are the ELAN export's tiers (`log_export.ELAN_TIERS`: the same annotations), on the robot's clock by
default (a simulator runs faster than real time; `clock="wall"` for the wall clock a video shows).
"""

from __future__ import annotations

from pathlib import Path

from nicol.app.log_export import ELAN_TIERS, ExportError, elan_annotations
from nicol.app.study_log import read_records

PLOT_SUFFIXES = (".png", ".svg", ".pdf")
TIER_COLOURS = {
    "utterances": "tab:blue",
    "gaze": "tab:green",
    "expressions": "tab:orange",
    "motions": "tab:red",
    "person": "tab:purple",
    "operator": "tab:brown",
    "tree": "tab:gray",
}


def plot_log(log: Path, out: Path, *, clock: str = "sim", overwrite: bool = False) -> int:
    """Draw the timeline; returns the number of bars drawn."""
    if out.suffix.lower() not in PLOT_SUFFIXES:
        raise ExportError(f"write a {', '.join(PLOT_SUFFIXES)} file", source=str(out), field="--out")
    if (out.exists() or out.is_symlink()) and not overwrite:
        raise ExportError("already exists; choose another --out or pass --overwrite", source=str(out))
    records = read_records(log)
    annotations = elan_annotations(log, records, clock=clock)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(12, 0.5 * len(ELAN_TIERS) + 1.5))
    for row, tier in enumerate(reversed(ELAN_TIERS)):
        bars = [
            (item.start_ms / 1000, (item.end_ms - item.start_ms) / 1000) for item in annotations if item.tier == tier
        ]
        if bars:
            axes.broken_barh(bars, (row - 0.35, 0.7), facecolors=TIER_COLOURS.get(tier, "tab:gray"), alpha=0.8)
        for item in annotations:
            if item.tier == tier and tier in ("utterances", "expressions", "gaze"):
                axes.text(item.start_ms / 1000, row + 0.38, item.value[:24], fontsize=6, va="bottom")
    axes.set_yticks(range(len(ELAN_TIERS)), list(reversed(ELAN_TIERS)))
    axes.set_xlabel("robot clock [s]" if clock == "sim" else "wall clock since started_utc [s]")
    header = records[0]
    who = " ".join(str(header.get(key)) for key in ("participant", "session", "condition") if header.get(key))
    axes.set_title(f"{header.get('scenario', '')} {who}".strip())
    axes.grid(axis="x", alpha=0.3)
    figure.tight_layout()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(out, dpi=120)
    except OSError as error:
        raise ExportError(f"cannot write: {error.strerror or error}", source=str(out)) from None
    finally:
        plt.close(figure)
    return len(annotations)
