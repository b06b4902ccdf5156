"""`nicol-app study check | run | status | report`, `nicol-app log export | plot` and `nicol-app replay`.

Exit codes: 0 done (every trial asked for ran to the tree's own outcome; a replay identical), 1 stopped or aborted
(a signal, an e-stop; a replay that diverged), 2 invalid input (one line: file:line:col or the option), 130 Ctrl-C.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from nicol.app.console.options import CONSOLE_PORT, ConsoleFlag, ConsoleHost, ConsolePort, ConsoleToken, Pace
from nicol.app.console.session import ConsoleOptions, chosen_pace
from nicol.app.run_status import EXIT_CTRL_C
from nicol.config.errors import ConfigError

if TYPE_CHECKING:
    from nicol.app.study.lock import Holder
    from nicol.app.study.spec import Study

DEFAULT_STUDIES = Path("studies")
_console = Console(highlight=False, soft_wrap=True, emoji=False)
_stderr = Console(stderr=True, highlight=False, soft_wrap=True, emoji=False)

study_app = typer.Typer(no_args_is_help=True)
log_app = typer.Typer(no_args_is_help=True)

StudyArgument = Annotated[Path, typer.Argument(help="study YAML file")]
FromOption = Annotated[Path, typer.Option("--from", help="where the study's trials are (study run --out)")]


def _fields(given: list[str]) -> dict[str, str]:
    fields: dict[str, str] = {}
    for item in given:
        name, equals, value = item.partition("=")
        if not equals or not name.strip():
            raise ConfigError(f"expected NAME=VALUE, got {item!r}", field="--field")
        fields[name.strip()] = value
    return fields


def _warn(study: Study) -> None:
    """The study file's doubtful but possible lines (a measure's words no `say` of the trees says), on stderr."""
    for issue in study.warnings:
        _stderr.print(f"warning: {issue}", markup=False)


@study_app.command("run")
def study_run(
    study_file: StudyArgument,
    participant: Annotated[str, typer.Option("--participant", help="participant id (a folder name, e.g. P07)")],
    session: Annotated[int, typer.Option("--session", help="session number")] = 1,
    backend: Annotated[str, typer.Option("--backend", help="sim (default), emulated or real")] = "sim",
    out: Annotated[Path, typer.Option("--out", help="where trials go: <out>/<study>/<participant>/...")] = (
        DEFAULT_STUDIES
    ),
    redo: Annotated[
        int | None, typer.Option("--redo", help="run trial K again (the earlier attempt is kept as aborted)")
    ] = None,
    field: Annotated[list[str] | None, typer.Option("--field", help="a log field's value: NAME=VALUE")] = None,
    robot_config: Annotated[Path | None, typer.Option("--robot-config", help="robot YAML (real backend)")] = None,
    console: ConsoleFlag = False,
    console_port: ConsolePort = CONSOLE_PORT,
    console_host: ConsoleHost = "127.0.0.1",
    console_token: ConsoleToken = None,
    pace: Pace = None,
) -> None:
    """Run a participant's trials in the order the study's design gives them (those not done yet, or --redo K).

    `--console` serves the operator console for each trial in turn, at the same address (docs/console.md).

    Ctrl-C stops the robot, marks the trial aborted (its folder kept as <k>-<condition>.aborted-<m>) and ends
    the session without asking anything; the next `study run` starts with that trial again.
    """
    from nicol.app.backends import backend_named
    from nicol.app.study.spec import check_participant, load_study
    from nicol.app.study.trials import SessionOptions, run_session

    check_participant(participant)
    chosen = backend_named(backend)
    study = load_study(study_file, backend=backend, capabilities=chosen.capabilities)
    _warn(study)
    live = ConsoleOptions(console, console_host, console_port, console_token, pace)
    chosen_pace(live, backend)  # a bad pace is one line before anything runs
    options = SessionOptions(
        backend=backend, robot_config=robot_config, fields=_fields(field or []), redo=redo, console=live
    )

    def announce(number: int, condition: str, folder: Path) -> None:
        _console.print(f"trial {number}/{study.trials}: {condition} -> {folder}", markup=False)

    runs = run_session(study, participant, session, out, options, on_trial=announce)
    if not runs:
        _console.print(f"{participant} session {session}: every trial of {study.name} is done", markup=False)
    for trial in runs:
        summary = trial.summary
        line = f"trial {trial.number} ({trial.condition}): {summary.status}"
        if summary.reason:
            line += f" ({summary.reason})"
        if trial.set_aside_to is not None:
            line += f"; kept as aborted in {trial.set_aside_to}"
        _console.print(line, markup=False)
    aborted = any(trial.set_aside_to is not None for trial in runs)
    stopped_by_ctrl_c = any(trial.summary.exit_code == EXIT_CTRL_C for trial in runs)
    raise typer.Exit(EXIT_CTRL_C if stopped_by_ctrl_c else 1 if aborted else 0)


@study_app.command("check")
def study_check(
    study_file: StudyArgument,
    backend: Annotated[str, typer.Option("--backend", help="sim (default), emulated or real")] = "sim",
    strict: Annotated[bool, typer.Option("--strict", help="a warning is an error (exit 2)")] = False,
) -> None:
    """Check a study without running it: the file, each condition's scenario with the condition's overrides (keys
    the scenario has, values every node reading them can take, skill settings), and the study's measures. What
    may be a mistake but does not stop a run (a measure's words no tree says, a person waiting for words the tree
    never says) is a warning line: exit 0, or 2 with --strict."""
    from nicol.app.backends import backend_named
    from nicol.app.scenario_commands import STRICT_WARNINGS_EXIT
    from nicol.app.study.spec import load_study
    from nicol.behaviors.context import format_value

    chosen = backend_named(backend)
    study = load_study(study_file, backend=backend, capabilities=chosen.capabilities)
    _warn(study)
    warned = len(study.warnings)
    if warned and strict:
        counted = f"{warned} warning{'s' if warned != 1 else ''}"
        _stderr.print(f"{study_file}: refused: {counted} and --strict", markup=False)
        raise typer.Exit(STRICT_WARNINGS_EXIT)
    for condition in study.conditions:
        count = sum(1 for _ in condition.scenario.nodes())
        given = {**condition.blackboard, **condition.skills}
        changed = ", ".join(f"{key}={format_value(value)}" for key, value in given.items())
        shown = f"{condition.name}: {condition.scenario.name} ({count} nodes)" + (f", {changed}" if changed else "")
        _console.print(shown, markup=False)
    measures = len(study.spec.measures)
    _console.print(
        f"{study_file}: ok ({len(study.conditions)} conditions, {study.trials} trials per participant, "
        f"{measures} measure{'' if measures == 1 else 's'}, backend {backend})",
        markup=False,
    )


@study_app.command("status")
def study_status(study_file: StudyArgument, source: FromOption = DEFAULT_STUDIES) -> None:
    """Each participant's session, trial by trial: done (and how it ended), running (by which process), aborted,
    or to do. Exit 1 when no trial of the study is under --from (they may have been written elsewhere)."""
    from nicol.app.study.lock import session_holder
    from nicol.app.study.spec import load_study
    from nicol.app.study.trials import participants_in, session_dir, trial_states

    study = load_study(study_file)
    table = Table(title=Text(f"{study.name}: {study.trials} trials, design {study.spec.design}"))
    table.add_column("participant")
    table.add_column("session")
    for number in range(1, study.trials + 1):
        table.add_column(str(number))
    found = participants_in(source, study)
    running: list[str] = []
    for participant, session in found:
        cells = []
        holder = session_holder(session_dir(source, study, participant, session).parent)
        for state in trial_states(source, study, participant, session, holder=holder):
            shown = f"done ({state.status})" if state.state == "done" else state.state
            cells.append(Text(f"{state.condition}: {shown}"))
            if state.holder is not None:
                trial = f"trial {state.number} ({state.condition})"
                running.append(f"{participant} session {session} {trial}: {_running_words(state.holder)}")
        table.add_row(Text(participant), Text(str(session)), *cells)
    if found:
        _console.print(table)
    for line in running:
        _console.print(line, markup=False)
    if not any(session_dir(source, study, person, session).is_dir() for person, session in found):
        _stderr.print(
            f"no trials of {study.name} under {source / study.name}; give --from DIR if they were written "
            "elsewhere (the folder given to `study run --out`)",
            markup=False,
        )
        raise typer.Exit(1)


def _running_words(holder: Holder) -> str:
    """`running (pid 1234 on lab-pc since 2025-01-31T10:00:00+00:00)`; another host's process cannot be asked."""
    who = f"pid {holder.pid} on {holder.host} since {holder.started_utc.isoformat()}"
    return f"running ({who})" if holder.here else f"running? ({who}; another host's, not asked whether it still is)"


@study_app.command("report")
def study_report(
    study_file: StudyArgument,
    report_dir: Annotated[
        Path | None, typer.Option("--report-dir", help="the report's folder (report.md, trials.csv, plots)")
    ] = None,
    source: FromOption = DEFAULT_STUDIES,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an earlier report in --report-dir")] = False,
    old_out: Annotated[Path | None, typer.Option("--out", hidden=True, help="the old name of --report-dir")] = None,
) -> None:
    """Per condition: trials, success rate, durations, cue latencies and the study's measures (mean ± SD), as
    Markdown, a CSV of every trial and plots. The trials are read from --from (where `study run --out` wrote)."""
    from nicol.app.study.report import write_report
    from nicol.app.study.spec import load_study

    if old_out is not None:
        if report_dir is not None:
            raise ConfigError("give the report's folder once, as --report-dir", field="--out")
        _stderr.print(
            "note: `study report --out` is now `--report-dir` (`--out` names the trials' folder of `study run`)",
            markup=False,
        )
        report_dir = old_out
    if report_dir is None:
        raise ConfigError("give the report's folder: --report-dir DIR", field="--report-dir")
    study = load_study(study_file)
    _warn(study)
    page = write_report(study, source, report_dir, overwrite=overwrite)
    _console.print(f"report: {page}", markup=False)


@log_app.command("export")
def log_export(
    logs: Annotated[list[Path], typer.Argument(help="study logs (JSON lines)")],
    to: Annotated[str, typer.Option("--to", help="csv (one row per record) or elan (.eaf, one log)")],
    out: Annotated[Path, typer.Option("--out", help="the file to write")],
    video_start: Annotated[
        str | None, typer.Option("--video-start", help="elan: the video's start (UTC ISO time) the tiers align to")
    ] = None,
    video: Annotated[Path | None, typer.Option("--video", help="elan: the video to link")] = None,
    clock: Annotated[str, typer.Option("--clock", help="elan: wall (default: a video's time) or sim")] = "wall",
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an existing --out")] = False,
) -> None:
    """Export study logs for analysis: CSV for pandas or R, ELAN to annotate beside the session's video."""
    from nicol.app.log_export import export_csv, export_elan

    if to == "csv":
        rows = export_csv(logs, out, overwrite=overwrite)
        _console.print(f"{out}: {rows} rows", markup=False)
        return
    if to != "elan":
        raise ConfigError(f"unknown format {to!r}: csv or elan", field="--to")
    if len(logs) != 1:
        raise ConfigError("an ELAN file holds one session: give one log", field="--to elan")
    if clock not in ("wall", "sim"):
        raise ConfigError(f"unknown clock {clock!r}: wall or sim", field="--clock")
    start = None
    if video_start is not None:
        try:
            start = datetime.fromisoformat(video_start)
        except ValueError:
            raise ConfigError(f"not an ISO time: {video_start!r}", field="--video-start") from None
    count = export_elan(logs[0], out, video_start_utc=start, video=video, clock=clock, overwrite=overwrite)
    _console.print(f"{out}: {count} annotations", markup=False)


@log_app.command("plot")
def log_plot(
    log: Annotated[Path, typer.Argument(help="a study log")],
    out: Annotated[Path, typer.Option("--out", help="the picture (.png, .svg, .pdf)")],
    clock: Annotated[str, typer.Option("--clock", help="sim (default: the robot's clock) or wall")] = "sim",
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace an existing --out")] = False,
) -> None:
    """A timeline per modality (speech, gaze, face, motion, person, operator) and the tree's status."""
    from nicol.app.log_plot import plot_log

    if clock not in ("wall", "sim"):
        raise ConfigError(f"unknown clock {clock!r}: wall or sim", field="--clock")
    bars = plot_log(log, out, clock=clock, overwrite=overwrite)
    _console.print(f"{out}: {bars} bars", markup=False)


def replay(
    log: Annotated[Path, typer.Argument(help="the study log of the trial")],
    against: Annotated[
        Path | None, typer.Option("--against", help="a changed scenario: its decisions on the logged inputs")
    ] = None,
    scenario: Annotated[
        Path | None, typer.Option("--scenario", help="where the logged scenario file is now (same SHA-256)")
    ] = None,
    backend: Annotated[
        str | None, typer.Option("--backend", help="sim (default) or emulated; never the real robot")
    ] = None,
) -> None:
    """Run a logged trial again on the simulator with its seed and logged inputs: identical, or the first
    divergence (tick, node, logged vs now). Refused when the scenario changed, unless --against asks for it."""
    from nicol.app.replay import replay_log

    result = replay_log(log, against=against, scenario=scenario, backend=backend)
    _console.print(result.line(), markup=False)
    for note in result.notes:
        _console.print(f"note: {note}", markup=False)
    raise typer.Exit(0 if result.identical else 1)


def register(app: typer.Typer) -> None:
    app.add_typer(study_app, name="study", help="Studies: run participants' trials in a balanced order, report.")
    app.add_typer(log_app, name="log", help="Study logs: export to CSV or ELAN, plot a timeline.")
    app.command("replay")(replay)
