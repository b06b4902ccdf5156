"""Where a study's trials live and what state each is in, and running a participant's session trial by trial.

    <out>/<study>/<participant>/session-<n>/<k>-<condition>/log.jsonl     (k from 1; speech WAVs, pictures beside)
    <out>/<study>/<participant>/session-<n>/<k>-<condition>.aborted-<m>/  (an attempt set aside, never removed)

The state is read off the folders, never kept apart from them: a trial is `done` when its folder's log ends with
a summary whose status is success, failure or timeout (the tree's own outcome), `running` when its folder has no
such summary yet and the process holding the participant's session lock made it (`study status` asks), `aborted`
when only set-aside attempts exist or the folder was cut off, `to do` otherwise. A run that ends any other way
(Ctrl-C, SIGTERM, an e-stop, an error, a set-up that failed) is set aside at once as `.aborted-<m>`, so the next
`study run` does that trial again; `--redo K` sets a done trial aside the same way and runs it again. Nothing is
ever overwritten or deleted. A participant's sessions run one at a time (`lock.py`), so a folder is only set aside
by the one process that may run its trial.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nicol.app.console.session import ConsoleOptions, ConsoleSession
from nicol.app.run_signals import stop_on_signals
from nicol.app.run_status import TREE_OUTCOMES
from nicol.app.run_summary import RunSummary
from nicol.app.runner import ScenarioRun
from nicol.app.study.design import trial_order
from nicol.app.study.lock import Holder, participant_lock
from nicol.app.study.spec import NAME_PATTERN, Study, check_participant
from nicol.app.study_log import StudyFields, StudyTrial
from nicol.config.errors import ConfigError

LOG_NAME = "log.jsonl"
PICTURE_NAME = "end.png"
PICTURE_CAMERA = "overview"
MAX_SESSION = 10_000
MAX_SUMMARY_BYTES = 64 * 1024 * 1024
_ABORTED = re.compile(r"^(\d+)-(.+)\.aborted-(\d+)$")


def session_dir(out: Path, study: Study, participant: str, session: int) -> Path:
    return out / study.name / check_participant(participant) / f"session-{session}"


def trial_dir(out: Path, study: Study, participant: str, session: int, number: int, condition: str) -> Path:
    return session_dir(out, study, participant, session) / f"{number}-{condition}"


def last_summary(log: Path) -> dict[str, Any] | None:
    """The summary a log ends with, or None (no log, a run cut off before it, an unreadable last line).

    Read from the end, in a window that grows until it holds the whole last line (a summary listing many
    incidents can be long), never more than `MAX_SUMMARY_BYTES`.
    """
    try:
        with log.open("rb") as handle:
            handle.seek(0, os.SEEK_END)
            size = handle.tell()
            window = 65536
            while True:
                start = max(0, size - window)
                handle.seek(start)
                lines = [line for line in handle.read().splitlines() if line.strip()]
                if start == 0 or len(lines) > 1 or window >= MAX_SUMMARY_BYTES:
                    break
                window *= 4
    except OSError:
        return None
    if not lines:
        return None
    try:
        record = json.loads(lines[-1].decode("utf-8", "replace"))
    except ValueError:
        return None
    return record if isinstance(record, dict) and record.get("type") == "summary" else None


@dataclass(frozen=True)
class TrialState:
    number: int
    condition: str
    state: str  # done, running, aborted, to do
    status: str | None  # the summary's status of the kept attempt (done), or of the last aborted one
    folder: Path | None  # the done (or running) attempt's folder
    aborted: tuple[Path, ...] = ()
    holder: Holder | None = None  # the process running it (running)


def trial_states(
    out: Path, study: Study, participant: str, session: int, *, holder: Holder | None = None
) -> list[TrialState]:
    """Each trial's state; `holder`: the process holding the participant's lock now (`session_holder`), whose
    trial folder without a summary is running, not cut off (a folder made before it took the lock is a crash's)."""
    folder = session_dir(out, study, participant, session)
    states: list[TrialState] = []
    for number, condition in enumerate(trial_order(study, participant), start=1):
        kept = folder / f"{number}-{condition}"
        aborted = tuple(sorted(folder.glob(f"{number}-{condition}.aborted-*"), key=_attempt_number))
        summary = last_summary(kept / LOG_NAME) if kept.is_dir() else None
        status = None if summary is None else str(summary.get("status"))
        if status in TREE_OUTCOMES:
            states.append(TrialState(number, condition, "done", status, kept, aborted))
        elif holder is not None and _made_since(kept, holder):
            states.append(TrialState(number, condition, "running", None, kept, aborted, holder))
        elif aborted or kept.exists():
            last = last_summary(aborted[-1] / LOG_NAME) if aborted else summary
            states.append(
                TrialState(
                    number, condition, "aborted", None if last is None else str(last.get("status")), None, aborted
                )
            )
        else:
            states.append(TrialState(number, condition, "to do", None, None, aborted))
    return states


def _made_since(folder: Path, holder: Holder) -> bool:
    """Whether the trial's folder was made (or written) after the holder took the lock: its live trial."""
    try:
        return folder.is_dir() and folder.stat().st_mtime >= holder.started_utc.timestamp()
    except OSError:
        return False


def _attempt_number(path: Path) -> int:
    found = _ABORTED.match(path.name)
    return int(found.group(3)) if found else 0


def set_aside(folder: Path) -> Path:
    """Rename a trial's folder to `<name>.aborted-<m>` (the next free m): kept, never overwritten."""
    number = 1
    while True:
        target = folder.with_name(f"{folder.name}.aborted-{number}")
        if not target.exists():
            try:
                folder.rename(target)
            except OSError as error:
                raise ConfigError(
                    f"cannot set the attempt aside: {error.strerror or error}", source=str(folder)
                ) from None
            return target
        number += 1


class TrialFolderTakenError(ConfigError):
    """A trial's folder made by someone else between the check and the trial's start: left as it is."""


def participants_in(out: Path, study: Study) -> list[tuple[str, int]]:
    """(participant, session) pairs with a folder under `out`, and the study's declared participants' session 1."""
    found: set[tuple[str, int]] = set()
    root = out / study.name
    if root.is_dir():
        for person in root.iterdir():
            if not (person.is_dir() and re.fullmatch(NAME_PATTERN, person.name)):
                continue
            for session in person.iterdir():
                matched = re.fullmatch(r"session-(\d+)", session.name)
                if session.is_dir() and matched:
                    found.add((person.name, int(matched.group(1))))
    for person_id in study.spec.participants or []:
        if not any(person == person_id for person, _ in found):
            found.add((person_id, 1))
    return sorted(found)


@dataclass
class TrialRun:
    number: int
    condition: str
    folder: Path
    summary: RunSummary
    set_aside_to: Path | None = None


@dataclass
class SessionOptions:
    backend: str = "sim"
    robot_config: Path | None = None
    fields: dict[str, str] | None = None
    redo: int | None = None
    picture: bool = True
    console: ConsoleOptions = field(default_factory=ConsoleOptions)  # served for each trial in turn when enabled


def run_session(
    study: Study,
    participant: str,
    session: int,
    out: Path,
    options: SessionOptions,
    *,
    on_trial: Callable[[int, str, Path], None] | None = None,
    make_run: Callable[..., ScenarioRun] = ScenarioRun,
) -> list[TrialRun]:
    """Run the session's trials that are not done (or trial `redo` again), in the design's order.

    Stops at the first trial that does not end with the tree's own outcome (Ctrl-C, a signal, an e-stop, an
    error): that attempt is set aside as aborted and the rest wait for the next `study run`.
    """
    check_participant(participant)
    if not 1 <= session <= MAX_SESSION:
        raise ConfigError(f"the session is a number 1..{MAX_SESSION}, got {session}", field="--session")
    fields = study.log_fields(options.fields or {})
    trials = len(trial_order(study, participant))  # a participant the design cannot place: refused, nothing written
    if options.redo is not None and not 1 <= options.redo <= trials:
        raise ConfigError(f"{study.name} has trials 1..{trials}, not {options.redo}", field="--redo")
    # Read and changed under the participant's lock only: a folder without a summary is then an attempt cut off
    # (a crash, a power loss), never the live trial of another `study run`.
    with participant_lock(session_dir(out, study, participant, session).parent):
        states = trial_states(out, study, participant, session)
        if options.redo is not None:
            chosen = [states[options.redo - 1]]
        else:
            chosen = [state for state in states if state.state != "done"]
        runs: list[TrialRun] = []
        for state in chosen:
            folder = trial_dir(out, study, participant, session, state.number, state.condition)
            if folder.exists():  # a done trial redone, or an attempt cut off too hard to be set aside (power loss)
                set_aside(folder)
            if on_trial is not None:
                on_trial(state.number, state.condition, folder)
            try:
                trial = _run_trial(
                    study, participant, session, state.number, state.condition, folder, fields, options, make_run
                )
            except TrialFolderTakenError:  # made by someone else since: theirs, never set aside
                raise
            except BaseException:
                if folder.exists():
                    set_aside(folder)
                raise
            runs.append(trial)
            if trial.summary.status not in TREE_OUTCOMES:
                trial.set_aside_to = set_aside(folder)
                break
        return runs


def _run_trial(
    study: Study,
    participant: str,
    session: int,
    number: int,
    condition_name: str,
    folder: Path,
    fields: dict[str, Any],
    options: SessionOptions,
    make_run: Callable[..., ScenarioRun],
) -> TrialRun:
    condition = study.condition(condition_name)
    trial = StudyTrial(study.name, str(study.path), study.sha256, study.spec.design, number, study.trials)
    scenario_run = make_run(
        condition.scenario_path,
        backend=options.backend,
        blackboard=condition.blackboard,
        skills=condition.skills,
        robot_config=options.robot_config,
        output_dir=folder,
        log_path=folder / LOG_NAME,
        study=StudyFields(participant, str(session), condition.name),
        trial=trial,
        log_fields=fields,
    )
    live = ConsoleSession(options.console, options.backend)  # a port in use is one line before the folder is made
    try:
        try:
            folder.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise TrialFolderTakenError(
                "the trial's folder appeared while the trial started: something besides this study run writes there",
                source=str(folder),
            ) from None
        with stop_on_signals(scenario_run), scenario_run:
            live.start(scenario_run)
            scenario_run.run(on_tick=live.hook())
            live.close(scenario_run)
            if options.picture:
                _save_picture(scenario_run, folder / PICTURE_NAME)
    except KeyboardInterrupt:  # Ctrl-C in the set-up (the run itself stops on it): the summary says why
        pass
    finally:
        live.close()
    return TrialRun(number, condition.name, folder, scenario_run.summary())


def _save_picture(scenario_run: ScenarioRun, path: Path) -> None:
    camera = scenario_run.robot.cameras.get(PICTURE_CAMERA)
    if camera is None:
        return
    from PIL import Image

    Image.fromarray(camera.capture()).save(path)
