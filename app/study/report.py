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

Statistics are scipy.stats': the mean, the sample standard deviation (n - 1) and the 95 % confidence interval of
the mean (Student's t); a figure of fewer than two trials has a mean and no SD ("—" in the page, empty in the CSV).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from scipy import stats

from nicol.app.log_export import CueTiming, ExportError, cue_timings
from nicol.app.run_status import RunStatus
from nicol.app.study.measures import BUILT_IN_FIGURES, TRIAL_COLUMNS, MeasureSpec, measure_value
from nicol.app.study.spec import Study
from nicol.app.study.trials import LOG_NAME, participants_in, trial_states
from nicol.app.study_log import read_records

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PERSON_TARGETS = ("person_face", "person_hand", "person_left_hand")
METRICS = BUILT_IN_FIGURES
# An utterance goes with a gaze at the person when it starts while the head turns to them or at most this long after
# the head reached them (and before the next gaze cue): speakers look at the addressee just before speaking.
GAZE_SPEECH_WINDOW_S = 1.0
REPORT_FILES = ("report.md", "trials.csv", "conditions.csv", "durations.png", "latencies.png")
LATENCY_PLOTS = ("handover_latency_s", "gaze_to_speech_lag_s")
JITTER_SEED = 0  # the dots' sideways spread: the same picture from the same trials
JITTER_HALF_WIDTH = 0.12  # [tick spacing]
NO_SD = "—"


@dataclass
class TrialFigures:
    participant: str
    session: int
    trial: int
    condition: str
    status: str
    values: dict[str, float | None] = field(default_factory=dict)


def _mean(values: Sequence[float]) -> float | None:
    return float(stats.tmean(values)) if values else None


@dataclass(frozen=True)
class Spread:
    """One figure over a condition's trials: n, the mean, and where n >= 2 the sample SD and the mean's 95 % CI."""

    n: int
    mean: float
    sd: float | None
    ci95: tuple[float, float] | None


def spread(values: Sequence[float]) -> Spread | None:
    if not values:
        return None
    mean = float(stats.tmean(values))
    if len(values) < 2:
        return Spread(len(values), mean, None, None)
    if min(values) == max(values):  # (scipy warns of precision lost on identical values; their SD is 0)
        return Spread(len(values), mean, 0.0, (mean, mean))
    sd = float(stats.tstd(values))  # ddof=1
    low, high = stats.t.interval(0.95, len(values) - 1, loc=mean, scale=stats.sem(values))
    return Spread(len(values), mean, sd, (float(low), float(high)))


def spread_text(values: Sequence[float]) -> str:
    """`mean ± SD (n=...)`, with "—" for the SD of a single trial; "-" for none."""
    found = spread(values)
    if found is None:
        return "-"
    sd = NO_SD if found.sd is None else f"{found.sd:.3f}"
    return f"{found.mean:.3f} ± {sd} (n={found.n})"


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


def write_report(study: Study, source: Path, out: Path, *, overwrite: bool = False) -> Path:
    """Write `report.md`, `trials.csv` and the plots into `out`; returns the Markdown page's path."""
    existing = [name for name in REPORT_FILES if (out / name).exists()]
    if existing and not overwrite:
        raise ExportError(
            f"already holds a report ({existing[0]}); choose another --report-dir or pass --overwrite", source=str(out)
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
        "All times on the robot's clock [s], mean ± SD (n trials with the figure; SD is the sample SD, "
        f"{NO_SD} for a single trial). Per condition with the 95 % CI of the mean: `conditions.csv`.",
        "",
        "| condition | trials done | success | aborted | to do | " + " | ".join(METRICS) + " |",
        "|---" * (5 + len(METRICS)) + "|",
    ]
    for figures in conditions.values():
        rate = f"{figures.successes}/{figures.trials}" + (
            f" ({100 * figures.successes / figures.trials:.0f} %)" if figures.trials else ""
        )
        cells = [spread_text(figures.values.get(name, [])) for name in METRICS]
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
        _write_conditions_csv(conditions, out / "conditions.csv")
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
            cells.append(f"{spread_text(values)}, missing {figures.trials - len(values)}")
        lines.append(f"| {measure.name} | " + " | ".join(cells) + " |")
    lines.append("")
    for measure in measures:
        about = f": {measure.description.strip()}" if measure.description.strip() else ""
        lines.append(f"- `{measure.name}`: from {measure.from_.describe()} to {measure.to.describe()}{about}")
    return lines


def _number(value: float | None, absent: str = "-") -> str:
    return absent if value is None else f"{value:.3f}"


def _write_conditions_csv(conditions: dict[str, ConditionFigures], path: Path) -> None:
    """One row per condition and figure: n, mean, SD and the mean's 95 % CI (empty where n < 2)."""
    with path.open("w", encoding="utf-8", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["condition", "metric", "n", "mean", "sd", "ci95_low", "ci95_high"])
        for figures in conditions.values():
            for metric in METRICS:
                found = spread(figures.values.get(metric, []))
                if found is None:
                    writer.writerow([figures.condition, metric, 0, "", "", "", ""])
                    continue
                low, high = found.ci95 if found.ci95 is not None else (None, None)
                writer.writerow(
                    [
                        figures.condition,
                        metric,
                        found.n,
                        _number(found.mean, ""),
                        _number(found.sd, ""),
                        _number(low, ""),
                        _number(high, ""),
                    ]
                )


def _headless() -> None:
    import matplotlib

    matplotlib.use("Agg")


def durations_figure(conditions: dict[str, ConditionFigures]) -> Figure:
    """Each trial's duration per condition, from zero (differences of a few seconds in half a minute look their
    size), with the mean ± SD and n per condition."""
    _headless()
    import matplotlib.pyplot as plt

    names = list(conditions)
    figure, axes = plt.subplots(figsize=(max(4.5, 1.6 * len(names)), 3.8))
    _strip(axes, [conditions[name].values.get("duration_s", []) for name in names], names)
    axes.set_title("Trial duration per condition", fontsize=10)
    axes.set_ylabel("trial duration [s, robot clock]")
    axes.legend(loc="best", fontsize=8, framealpha=0.9)
    figure.tight_layout()
    return figure


def latencies_figure(conditions: dict[str, ConditionFigures]) -> Figure:
    """The handover latency and the gaze-to-speech lag per condition, one panel each, from zero."""
    _headless()
    import matplotlib.pyplot as plt

    names = list(conditions)
    figure, panels = plt.subplots(1, len(LATENCY_PLOTS), figsize=(max(7, 3 * len(names)), 3.8))
    titles = {"handover_latency_s": "Handover latency", "gaze_to_speech_lag_s": "Gaze-to-speech lag"}
    for panel, metric in zip(panels, LATENCY_PLOTS, strict=True):
        _strip(panel, [conditions[name].values.get(metric, []) for name in names], names)
        panel.set_title(titles[metric], fontsize=10)
        panel.set_ylabel(f"{titles[metric].lower()} [s, robot clock]")
        panel.legend(loc="best", fontsize=8, framealpha=0.9)
    figure.tight_layout()
    return figure


def _plots(conditions: dict[str, ConditionFigures], out: Path) -> None:
    _headless()
    import matplotlib.pyplot as plt

    for name, draw in (("durations.png", durations_figure), ("latencies.png", latencies_figure)):
        figure = draw(conditions)
        try:
            figure.savefig(out / name, dpi=110)
        finally:
            plt.close(figure)


def _strip(axes: Axes, data: list[list[float]], names: list[str]) -> None:
    """Each trial as a dot, spread evenly sideways in a seeded order (equal values stay apart, the same way on
    every run); beside them the mean as a black diamond with its SD as a bar (none for a single trial). The y axis
    starts at zero, so a gap looks its size."""
    import numpy as np

    jitter = np.random.default_rng(JITTER_SEED)
    xs: list[float] = []
    ys: list[float] = []
    means: list[tuple[float, float, float]] = []
    for index, values in enumerate(data):
        offsets = jitter.permutation(np.linspace(-JITTER_HALF_WIDTH, JITTER_HALF_WIDTH, len(values)))
        xs += [index + float(offset) for offset in (offsets if len(values) != 1 else [0.0])]
        ys += values
        found = spread(values)
        if found is not None:
            means.append((index + 0.3, found.mean, found.sd or 0.0))
    axes.scatter(xs, ys, s=16, alpha=0.7, color="tab:blue", label="one trial", zorder=3)
    if means:
        x, mean, sd = zip(*means, strict=True)
        axes.errorbar(x, mean, yerr=sd, fmt="D", color="black", markersize=5, capsize=4, label="mean ± SD (n ≥ 2)")
    axes.set_xticks(range(len(names)), [f"{name}\n(n={len(values)})" for name, values in zip(names, data, strict=True)])
    axes.set_xlim(-0.5, len(names) - 0.5)
    top = max([*ys, *[mean + sd for _, mean, sd in means]], default=1.0)
    axes.set_ylim(0, top * 1.08)
    axes.grid(axis="y", alpha=0.3)
