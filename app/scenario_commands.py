"""`nicol-app run | check | show | schema | nodes`: scenarios from the command line.

Exit codes: 0 the tree succeeded (or the file is valid), 1 the tree failed or was stopped (SIGTERM, SIGHUP, the
operator, an e-stop), 2 invalid input or configuration (with `file:line:col: message`), 130 stopped by Ctrl-C.
"""

from __future__ import annotations

import atexit
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from PIL import Image
from rich.console import Console
from rich.live import Live
from rich.table import Table
from rich.text import Text

from nicol.app.backends import backend_named, backend_names
from nicol.app.console.options import CONSOLE_PORT, ConsoleFlag, ConsoleHost, ConsolePort, ConsoleToken, Pace
from nicol.app.console.session import ConsoleOptions, ConsoleSession
from nicol.app.run_output import RUN_OUTPUT_FILES
from nicol.app.run_signals import stop_on_signals
from nicol.app.run_summary import Incident, RunSummary
from nicol.app.runner import ScenarioRun
from nicol.app.study_log import StudyFields
from nicol.app.tree_display import StatusChanges, check_drawing_suffix, live_tree, write_drawing
from nicol.behaviors.reference import node_reference, scenario_schema
from nicol.behaviors.registry import default_registry
from nicol.behaviors.scenario import Scenario, load_scenario, override_problems
from nicol.config.errors import ConfigError
from nicol.config.loader import ConfigFileError, ConfigIssue, load_yaml_data

_console = Console(highlight=False, soft_wrap=True, emoji=False)
_stderr = Console(stderr=True, highlight=False, soft_wrap=True, emoji=False)
RUN_OUTPUT_ROOT = Path("out/run")  # each run without --out-dir makes a folder of its own under it
SHOWN_INCIDENTS = 10
BackendOption = Annotated[str, typer.Option("--backend", help="sim (default), emulated or real")]
SNAPSHOT_CAMERA = "overview"
STRICT_WARNINGS_EXIT = 2  # `check --strict`: a warning refuses the file, as invalid input does


def run(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    backend: BackendOption = "sim",
    seed: Annotated[int | None, typer.Option("--seed", help="random seed (default: the file's)")] = None,
    show: Annotated[bool, typer.Option("--show", help="draw the live tree in the terminal")] = False,
    log: Annotated[
        Path | None, typer.Option("--log", help="write a study log (JSON lines); an existing file is refused")
    ] = None,
    participant: Annotated[str | None, typer.Option("--participant", help="study log: participant id")] = None,
    session: Annotated[str | None, typer.Option("--session", help="study log: session id")] = None,
    condition: Annotated[str | None, typer.Option("--condition", help="study log: experimental condition")] = None,
    set_values: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="a starting blackboard value, KEY=VALUE (the value read as YAML: 15, true, [0.5, -0.3], text); "
            "repeatable, checked against every node that reads the key",
        ),
    ] = None,
    robot_config: Annotated[Path | None, typer.Option("--robot-config", help="robot YAML (real backend)")] = None,
    out_dir: Annotated[
        Path | None,
        typer.Option(
            "--out-dir",
            help=f"where speech WAVs go (default: a new folder {RUN_OUTPUT_ROOT}/<scenario>-<UTC time> for each "
            "run); a folder holding an earlier run's WAVs is refused",
        ),
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite", help="replace an existing --log file and the WAVs an earlier run left in --out-dir"
        ),
    ] = False,
    snapshot: Annotated[
        Path | None, typer.Option("--snapshot", help="PNG of the scene at the end (a camera named overview)")
    ] = None,
    console: ConsoleFlag = False,
    console_port: ConsolePort = CONSOLE_PORT,
    console_host: ConsoleHost = "127.0.0.1",
    console_token: ConsoleToken = None,
    pace: Pace = None,
) -> None:
    """Run a scenario to its end and print a summary.

    Ctrl-C, SIGTERM and SIGHUP stop the arms at once, write the summary and disconnect. Exit 0: success;
    1: failed or stopped; 2: invalid input, or the set-up failed (the study log still ends with its summary);
    130: stopped by Ctrl-C (also during the set-up: one line, the log ends with a `stopped` summary).
    """
    study = StudyFields(participant, session, condition)
    overrides = checked_overrides(scenario, backend, set_values or [])
    live = ConsoleSession(
        ConsoleOptions(console, console_host, console_port, console_token, pace),
        backend,
        say=lambda line: _console.print(line, markup=False),
    )
    try:
        _run_scenario(
            live, scenario, backend, seed, show, log, study, robot_config, out_dir, overwrite, snapshot, overrides
        )
    finally:
        live.close()


def _run_scenario(
    live: ConsoleSession,
    scenario: Path,
    backend: str,
    seed: int | None,
    show: bool,
    log: Path | None,
    study: StudyFields,
    robot_config: Path | None,
    out_dir: Path | None,
    overwrite: bool,
    snapshot: Path | None,
    overrides: dict[str, Any],
) -> None:
    scenario_run = ScenarioRun(
        scenario,
        backend=backend,
        seed=seed,
        blackboard=overrides,
        log_path=log,
        overwrite=overwrite,
        study=study,
        robot_config=robot_config,
        output_dir=out_dir,
        output_root=RUN_OUTPUT_ROOT if out_dir is None else None,
    )
    with stop_on_signals(scenario_run), scenario_run:
        _print_warnings(scenario_run.scenario.warnings)
        _console.print(f"running [bold]{scenario_run.scenario.name}[/] on {backend} (seed {scenario_run.seed})")
        watcher = _TreeWatcher() if show else None
        live.start(scenario_run)
        scenario_run.run(on_tick=live.hook(watcher))
        live.close(scenario_run)
        if snapshot is not None:
            _save_snapshot(scenario_run, snapshot)
    summary = scenario_run.summary()
    _print_summary(summary, log, scenario_run.output_dir if backend == "sim" else None, snapshot)
    if scenario_run.log_failure is not None:
        _stderr.print(f"warning: the study log is incomplete: {scenario_run.log_failure}", markup=False)
    raise typer.Exit(summary.exit_code)


def parse_set(item: str) -> tuple[str, Any]:
    """`KEY=VALUE` from `--set`: the value read as one YAML scalar or flow value (`15`, `true`, `[0.5, -0.3]`)."""
    key, equals, text = item.partition("=")
    key = key.strip()
    if not equals or not key:
        raise ConfigError(f"expected KEY=VALUE, got {item!r}", field="--set")
    if "\n" in text or "\r" in text:
        raise ConfigError(f"the value of {key} is one line", field="--set")
    try:
        document = load_yaml_data(f"value: {text}\n", source_name="--set")
    except ConfigError:
        raise ConfigError(
            f"{key}={text}: not one YAML value (a number, true/false, text, [a, b] or {{k: v}})", field="--set"
        ) from None
    data = document.data
    if not isinstance(data, dict) or set(data) != {"value"}:
        raise ConfigError(f"{key}={text}: not one YAML value", field="--set")
    return key, data["value"]


def checked_overrides(scenario: Path, backend: str, items: Sequence[str]) -> dict[str, Any]:
    """The `--set` values, each checked like a study condition's override: a key the scenario's `blackboard:`
    has (else the nearest one), a value every node reading the key can take."""
    overrides = dict(parse_set(item) for item in items)
    if not overrides:
        return overrides
    loaded = _load_checked(scenario, backend)
    problems = override_problems(loaded, overrides, None)
    if problems:
        raise ConfigError(
            "\n".join(f"--set {problem.key}: {problem.message}" for problem in problems), source=str(scenario)
        )
    return overrides


def _load_checked(scenario: Path, backend: str) -> Scenario:
    """The scenario loaded and checked for `backend`; a study file is answered with the command that checks it."""
    chosen = backend_named(backend)
    try:
        return load_scenario(scenario, backend=backend, capabilities=chosen.capabilities)
    except ConfigFileError:
        if _is_study_file(scenario):
            raise ConfigError(
                f"a study file, not a scenario: check it with `nicol-app study check {scenario}`", source=str(scenario)
            ) from None
        raise


def _is_study_file(path: Path) -> bool:
    try:
        data = load_yaml_data(path).data
    except ConfigError:
        return False
    return isinstance(data, dict) and {"study", "conditions"} <= set(data) and not {"scenario", "tree"} & set(data)


def _save_snapshot(scenario_run: ScenarioRun, out: Path) -> None:
    camera = scenario_run.robot.cameras.get(SNAPSHOT_CAMERA)
    if camera is None:
        raise ConfigError(
            f"the {scenario_run.backend.name} backend has no {SNAPSHOT_CAMERA} camera", field="--snapshot"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(camera.capture()).save(out)


class _TreeWatcher:
    """`run --show`: one line per status change (robot time, node, status, why it failed); on a terminal, the
    tree below them as well, redrawn in place and opened only where it runs, so it stays one screen high."""

    def __init__(self) -> None:
        self._changes: StatusChanges | None = None
        self._live: Live | None = None

    def __call__(self, scenario_run: ScenarioRun) -> None:
        root = scenario_run.root
        if self._changes is None:
            self._changes = StatusChanges(root)
            if _console.file.isatty():  # a terminal itself, not FORCE_COLOR's say-so: a piped log stays lines
                self._live = Live(console=_console, auto_refresh=False, vertical_overflow="crop")
                self._live.start()
                atexit.register(self._live.stop)  # a run ended by Ctrl-C is not called back once more
        tick_time_s = max(0.0, scenario_run.sim_time_s - scenario_run.period_s)  # the clock moved on after the tick
        lines = self._changes.lines(tick_time_s)
        for line in lines:
            _console.print(line, markup=False, highlight=False)
        if self._live is not None and (lines or scenario_run.done):
            self._live.update(live_tree(root, scenario_run.scenario.name), refresh=True)
            if scenario_run.done:
                self._live.stop()
                atexit.unregister(self._live.stop)


def _print_summary(summary: RunSummary, log: Path | None, out_dir: Path | None, snapshot: Path | None) -> None:
    """The run's summary as a table; what the run or the world wrote (reasons, details, paths) shown as plain text."""
    table = Table(title=Text(f"{summary.scenario}: {summary.status}"), show_header=False)
    rows = [("status", summary.status + (f" ({summary.reason})" if summary.reason else ""))]
    if summary.failed_node is not None:
        rows.append(("failed node", summary.failed_node))
    rows += [
        ("sim time", f"{summary.sim_time_s:.2f} s"),
        (
            "wall time",
            f"{summary.wall_time_s:.2f} s (set-up {summary.setup_wall_time_s:.2f} s, then "
            f"{summary.real_time_factor:.1f}x real time)",
        ),
        ("ticks", str(summary.ticks)),
        ("cues", ", ".join(f"{kind} {count}" for kind, count in summary.cues.items()) or "none"),
        ("human events", str(summary.human_events)),
        ("incidents", _incident_lines(summary.incidents)),
    ]
    if log is not None:
        rows.append(("study log", str(log)))
    if out_dir is not None and any(out_dir.glob(RUN_OUTPUT_FILES)):
        rows.append(("speech", f"{out_dir}/{RUN_OUTPUT_FILES}"))
    if snapshot is not None:
        rows.append(("picture", str(snapshot)))
    for name, value in rows:
        table.add_row(name, Text(value))
    _console.print(table)


def _incident_lines(incidents: Sequence[Incident]) -> str:
    """One line per incident, the first `SHOWN_INCIDENTS`; the study log and the summary record hold them all."""
    lines = [
        f"t = {incident.sim_time_s:.2f} s  {incident.kind}  {incident.subject}"
        + (f": {incident.detail}" if incident.detail else "")
        for incident in incidents[:SHOWN_INCIDENTS]
    ]
    if len(incidents) > SHOWN_INCIDENTS:
        lines.append(f"... and {len(incidents) - SHOWN_INCIDENTS} more (all in the summary record)")
    return "\n".join(lines) or "none"


def check(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    backend: BackendOption = "sim",
    strict: Annotated[bool, typer.Option("--strict", help="a warning is an error (exit 2)")] = False,
) -> None:
    """Validate a scenario without running it (a study file: `nicol-app study check`). What may be a mistake but
    does not stop a run (a person waiting for words the tree never says) is a warning line: exit 0, or 2 with
    --strict."""
    loaded = _load_checked(scenario, backend)
    count = sum(1 for _ in loaded.nodes())
    _print_warnings(loaded.warnings)
    warned = len(loaded.warnings)
    counted = f"{warned} warning{'s' if warned != 1 else ''}"
    if warned and strict:
        _stderr.print(f"{scenario}: refused: {counted} and --strict", markup=False)
        raise typer.Exit(STRICT_WARNINGS_EXIT)
    _console.print(f"{scenario}: ok ({count} nodes, backend {backend}{', ' + counted if warned else ''})")


def _print_warnings(warnings: Sequence[ConfigIssue]) -> None:
    for warning in warnings:
        _console.print(f"warning: {warning}", markup=False)


def show(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    out: Annotated[Path, typer.Option("--out", help="tree.svg, tree.png, tree.dot or tree.txt")],
) -> None:
    """Draw a scenario's tree without running it: labels as written, the scenario's name as the title."""
    check_drawing_suffix(out)
    write_drawing(load_scenario(scenario), out)
    _console.print(f"wrote {out}")


def schema(
    out: Annotated[Path | None, typer.Option("--out", help="write to a file instead of printing")] = None,
) -> None:
    """Print the JSON Schema of scenario files."""
    text = json.dumps(scenario_schema(default_registry()), indent=2) + "\n"
    if out is None:
        typer.echo(text, nl=False)
    else:
        out.write_text(text, encoding="utf-8")
        _console.print(f"wrote {out}")


def nodes(
    out: Annotated[Path | None, typer.Option("--out", help="write Markdown to a file instead of printing")] = None,
) -> None:
    """List every scenario node: parameters with types, units and defaults; blackboard keys read and written."""
    text = node_reference(default_registry())
    if out is None:
        typer.echo(text)
    else:
        out.write_text(text + "\n", encoding="utf-8")
        _console.print(f"wrote {out}")


def backends() -> None:
    """List the backends a scenario can run on."""
    for name in backend_names():
        found = backend_named(name)
        _console.print(f"{name}: {found.summary}")


def register(app: typer.Typer) -> None:
    app.command("run")(run)
    app.command("check")(check)
    app.command("show")(show)
    app.command("schema")(schema)
    app.command("nodes")(nodes)
    app.command("backends")(backends)
