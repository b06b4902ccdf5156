"""`nicol-app study report`: per condition, the trials done, how many succeeded, how long they took and the cue
latencies, with mean and standard deviation; a Markdown page, a CSV of the per-trial figures and plots.

Every figure is measured from the logs on the robot's clock (`sim_time_s`: the simulator's, or the real robot's
control clock), from the cue timing records (`log_export.cue_timings`):

- handover latency: from the start of the handover motion cue to the person taking the object (`person_took`);
- gaze-to-speech lag: from the head reaching the person (a gaze cue at a person target ending `reached`) to the
  start of the utterance that goes with it (`gaze_to_speech_lags`);
- onset latency per modality: from a cue being asked to the robot reporting it started;
- duration: the run's robot time, from the first tick to its end;
- the study's own measures (`measures.py`), one column each, after these.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nicol.app.log_export import CueTiming, ExportError, cue_timings
from nicol.app.run_status import RunStatus
from nicol.app.study.measures import BUILT_IN_FIGURES, TRIAL_COLUMNS, MeasureSpec, measure_value
from nicol.app.study.spec import Study
from nicol.app.study.trials import LOG_NAME, participants_in, trial_states
from nicol.app.study_log import read_records

PERSON_TARGETS = ("person_face", "person_hand", "person_left_hand")
METRICS = BUILT_IN_FIGURES
# An utterance goes with a gaze at the person when it starts while the head turns to them or at most this long after
# the head reached them (and before the next gaze cue): speakers look at the addressee just before speaking.
GAZE_SPEECH_WINDOW_S = 1.0
REPORT_FILES = ("report.md", "trials.csv", "durations.png", "latencies.png")


@dataclass
class TrialFigures:
    participant: str
    session: int
    trial: int
    condition: str
    status: str
    values: dict[str, float | None] = field(default_factory=dict)


def _mean(values: Sequence[float]) -> float | None:
    return statistics.fmean(values) if values else None


def gaze_to_speech_lags(cues: Sequence[CueTiming]) -> list[float]:
    """Each gaze at the person that reached them, paired with the utterance that goes with it: the first to start
    from the gaze cue's start to `GAZE_SPEECH_WINDOW_S` after the head reached the person, before the next gaze cue
    is asked; each utterance goes with one gaze at most. The lag is the utterance's start less the head's arrival
    (negative: speech began while the head still turned). A gaze with no such utterance has no lag: the next words
    after a motion belong to the motion, not to the gaze."""
    ordered = sorted(cues, key=lambda item: (item.asked_sim_s, item.cue_id))
    gaze_asked = [cue.asked_sim_s for cue in ordered if cue.cue == "gaze"]
    utterances = sorted(
        (cue for cue in ordered if cue.cue == "utterance" and cue.started_sim_s is not None),
        key=lambda item: (item.started_sim_s or 0.0, item.cue_id),
    )
    paired: set[int] = set()
    lags: list[float] = []
    for gaze in ordered:
        reached = gaze.ended_sim_s
        at_person = gaze.cue == "gaze" and gaze.value.split(" ")[0] in PERSON_TARGETS and gaze.outcome == "reached"
        if not at_person or reached is None:
            continue
        begin = gaze.started_sim_s if gaze.started_sim_s is not None else gaze.asked_sim_s
        later_gazes = [asked for asked in gaze_asked if asked > gaze.asked_sim_s]
        until = min([reached + GAZE_SPEECH_WINDOW_S, *later_gazes])
        for utterance in utterances:
            start = utterance.started_sim_s
            if start is not None and utterance.cue_id not in paired and begin <= start <= until:
                paired.add(utterance.cue_id)
                lags.append(round(start - reached, 6))
                break
    return lags


def trial_figures(records: Sequence[dict[str, Any]], measures: Sequence[MeasureSpec] = ()) -> dict[str, float | None]:
    """The figures of one trial's log, the built-in ones and the study's `measures` (None where the trial has
    none: no handover, no gaze at the person, a measure's event that did not happen)."""
    summary = records[-1] if records[-1].get("type") == "summary" else {}
    cues = cue_timings(records)
    figures: dict[str, float | None] = {"duration_s": summary.get("sim_time_s")}
    took = [float(r["sim_time_s"]) for r in records if r.get("type") == "human" and r.get("event") == "person_took"]
    handovers = [cue for cue in cues if cue.cue == "motion" and cue.value.startswith("handover")]
    latency = None
    if handovers and took:
        start = handovers[-1].started_sim_s if handovers[-1].started_sim_s is not None else handovers[-1].asked_sim_s
        after = [moment for moment in took if moment >= start]
        latency = after[0] - start if after else None
    figures["handover_latency_s"] = latency
    figures["gaze_to_speech_lag_s"] = _mean(gaze_to_speech_lags(cues))
    for modality in ("utterance", "gaze", "expression", "motion"):
        onsets = [
            cue.started_sim_s - cue.asked_sim_s for cue in cues if cue.cue == modality and cue.started_sim_s is not None
        ]
        figures[f"{modality}_onset_s"] = _mean(onsets)
    for measure in measures:
        figures[measure.name] = measure_value(records, measure)
    return figures


@dataclass
class ConditionFigures:
    condition: str
    trials: int = 0
    successes: int = 0
    aborted: int = 0
    to_do: int = 0
    values: dict[str, list[float]] = field(default_factory=dict)


def collect(study: Study, source: Path) -> tuple[list[TrialFigures], dict[str, ConditionFigures]]:
    trials: list[TrialFigures] = []
    conditions = {condition.name: ConditionFigures(condition.name) for condition in study.conditions}
    for participant, session in participants_in(source, study):
        for state in trial_states(source, study, participant, session):
            figures = conditions[state.condition]
            if state.state != "done" or state.folder is None:
                if state.state == "aborted":
                    figures.aborted += 1
                else:
                    figures.to_do += 1
                continue
            records = read_records(state.folder / LOG_NAME)
            values = trial_figures(records, study.spec.measures)
            trials.append(TrialFigures(participant, session, state.number, state.condition, str(state.status), values))
            figures.trials += 1
            figures.successes += state.status == RunStatus.SUCCESS
            for name, value in values.items():
                if value is not None and math.isfinite(value):
                    figures.values.setdefault(name, []).append(float(value))
    return trials, conditions


def _spread(values: Sequence[float]) -> str:
    if not values:
        return "-"
    mean = statistics.fmean(values)
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{mean:.3f} ± {sd:.3f} (n={len(values)})"


def write_report(study: Study, source: Path, out: Path, *, overwrite: bool = False) -> Path:
    """Write `report.md`, `trials.csv` and the plots into `out`; returns the Markdown page's path."""
    existing = [name for name in REPORT_FILES if (out / name).exists()]
    if existing and not overwrite:
        raise ExportError(
            f"already holds a report ({existing[0]}); choose another --out or pass --overwrite", source=str(out)
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ExportError(f"cannot make the folder: {error.strerror or error}", source=str(out)) from None
    trials, conditions = collect(study, source)
    lines = [
        f"# {study.name}",
        "",
        study.spec.description.strip() or "",
        "",
        f"Design: {study.spec.design}, {study.trials} trials per participant; trials read from `{source}`.",
        "",
        "All times on the robot's clock [s], mean ± SD (n trials with the figure).",
        "",
        "| condition | trials done | success | aborted | to do | " + " | ".join(METRICS) + " |",
        "|---" * (5 + len(METRICS)) + "|",
    ]
    for figures in conditions.values():
        rate = f"{figures.successes}/{figures.trials}" + (
            f" ({100 * figures.successes / figures.trials:.0f} %)" if figures.trials else ""
        )
        cells = [_spread(figures.values.get(name, [])) for name in METRICS]
        lines.append(
            f"| {figures.condition} | {figures.trials} | {rate} | {figures.aborted} | {figures.to_do} | "
            + " | ".join(cells)
            + " |"
        )
    lines += [
        "",
        "## Trials",
        "",
        "| participant | session | trial | condition | status | duration_s | "
        "handover_latency_s | gaze_to_speech_lag_s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for trial in trials:
        shown = [
            _number(trial.values.get(name)) for name in ("duration_s", "handover_latency_s", "gaze_to_speech_lag_s")
        ]
        lines.append(
            f"| {trial.participant} | {trial.session} | {trial.trial} | {trial.condition} | {trial.status} | "
            + " | ".join(shown)
            + " |"
        )
    lines += _measure_lines(study, conditions)
    lines += ["", "![durations](durations.png)", "", "![latencies](latencies.png)", ""]
    try:
        (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
        with (out / "trials.csv").open("w", encoding="utf-8", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            columns = [*METRICS, *(measure.name for measure in study.spec.measures)]
            writer.writerow([*TRIAL_COLUMNS, *columns])
            for trial in trials:
                writer.writerow(
                    [
                        trial.participant,
                        trial.session,
                        trial.trial,
                        trial.condition,
                        trial.status,
                        *(_number(trial.values.get(name), "") for name in columns),
                    ]
                )
        _plots(conditions, out)
    except OSError as error:
        raise ExportError(f"cannot write the report: {error.strerror or error}", source=str(out)) from None
    return out / "report.md"


def _measure_lines(study: Study, conditions: dict[str, ConditionFigures]) -> list[str]:
    """The study's own measures per condition, like the built-in figures, with the trials that lack each."""
    measures = study.spec.measures
    if not measures:
        return []
    lines = [
        "",
        "## Measures",
        "",
        "The study file's own, on the robot's clock [s]: mean ± SD (n trials with the figure); missing: trials done "
        "in which an event of the measure did not happen.",
        "",
        "| measure | " + " | ".join(conditions) + " |",
        "|---" * (1 + len(conditions)) + "|",
    ]
    for measure in measures:
        cells = []
        for figures in conditions.values():
            values = figures.values.get(measure.name, [])
            cells.append(f"{_spread(values)}, missing {figures.trials - len(values)}")
        lines.append(f"| {measure.name} | " + " | ".join(cells) + " |")
    lines.append("")
    for measure in measures:
        about = f": {measure.description.strip()}" if measure.description.strip() else ""
        lines.append(f"- `{measure.name}`: from {measure.from_.describe()} to {measure.to.describe()}{about}")
    return lines


def _number(value: float | None, absent: str = "-") -> str:
    return absent if value is None else f"{value:.3f}"


def _plots(conditions: dict[str, ConditionFigures], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(conditions)
    figure, axes = plt.subplots(figsize=(max(4, 1.6 * len(names)), 3.5))
    data = [conditions[name].values.get("duration_s", []) for name in names]
    _strip(axes, data, names)
    axes.set_ylabel("trial duration [s, robot clock]")
    figure.tight_layout()
    figure.savefig(out / "durations.png", dpi=110)
    plt.close(figure)
    latencies = ("handover_latency_s", "gaze_to_speech_lag_s")
    figure, panels = plt.subplots(1, len(latencies), figsize=(max(6, 3 * len(names)), 3.5))
    for panel, metric in zip(panels, latencies, strict=True):
        _strip(panel, [conditions[name].values.get(metric, []) for name in names], names)
        panel.set_title(metric.removesuffix("_s").replace("_", " ") + " [s]", fontsize=9)
    figure.tight_layout()
    figure.savefig(out / "latencies.png", dpi=110)
    plt.close(figure)


def _strip(axes: Any, data: list[list[float]], names: list[str]) -> None:
    """Each trial as a dot, the mean as a bar with ± SD: readable for the few trials of a pilot too."""
    for index, values in enumerate(data):
        if not values:
            continue
        axes.scatter([index] * len(values), values, s=14, alpha=0.7)
        mean = statistics.fmean(values)
        sd = statistics.stdev(values) if len(values) > 1 else 0.0
        axes.errorbar([index + 0.15], [mean], yerr=[sd], fmt="o", color="black", capsize=4)
    axes.set_xticks(range(len(names)), names)
    axes.set_xlim(-0.5, len(names) - 0.5)
