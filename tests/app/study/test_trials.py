"""Trial folders: the design's order, nothing ever overwritten, --redo and Ctrl-C keep the attempt as aborted."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from nicol.app.runner import ScenarioRun
from nicol.app.study.spec import load_study
from nicol.app.study.trials import SessionOptions, run_session, trial_states
from nicol.app.study_log import read_log
from nicol.config.errors import ConfigError

SCENARIO = """\
scenario: tiny
blackboard: {fail_it: false}
tree:
  sequence:
    - wait: 0.1
    - if:
        condition: {check: {value: $fail_it, op: "==", against: true}}
        then: {fail: asked to fail}
"""
STUDY = """\
study: pilot
conditions:
  - {name: pass, scenario: tiny.yaml}
  - {name: fail, scenario: tiny.yaml, blackboard: {fail_it: true}}
design: latin_square
trials_per_participant: 4
log_fields: {site: lab-2, experimenter: null}
"""
FIELDS = {"experimenter": "AB"}


@pytest.fixture
def study_path(tmp_path: Path) -> Path:
    (tmp_path / "tiny.yaml").write_text(SCENARIO, encoding="utf-8")
    path = tmp_path / "pilot.yaml"
    path.write_text(STUDY, encoding="utf-8")
    return path


def _options(**changes: Any) -> SessionOptions:
    return SessionOptions(fields=FIELDS, picture=False, **changes)


def test_a_session_runs_each_trial_into_its_folder_with_the_study_in_every_header(
    study_path: Path, tmp_path: Path
) -> None:
    study = load_study(study_path)
    out = tmp_path / "out"
    runs = run_session(study, "P02", 3, out, _options())
    assert [(run.number, run.condition, run.summary.status) for run in runs] == [
        (1, "fail", "failure"),
        (2, "pass", "success"),
        (3, "fail", "failure"),
        (4, "pass", "success"),
    ]
    session = out / "pilot" / "P02" / "session-3"
    assert sorted(path.name for path in session.iterdir()) == ["1-fail", "2-pass", "3-fail", "4-pass"]
    header = read_log(session / "1-fail" / "log.jsonl")[0]
    assert header["participant"] == "P02" and header["session"] == "3" and header["condition"] == "fail"
    assert header["study"]["name"] == "pilot" and header["study"]["trial"] == 1 and header["study"]["trials"] == 4
    assert header["site"] == "lab-2" and header["experimenter"] == "AB"
    assert header["blackboard_overrides"] == {"fail_it": True}
    assert [state.state for state in trial_states(out, study, "P02", 3)] == ["done"] * 4
    assert run_session(study, "P02", 3, out, _options()) == []  # nothing left to do, nothing rewritten


def test_redo_keeps_the_first_attempt_as_aborted_and_never_overwrites(study_path: Path, tmp_path: Path) -> None:
    study = load_study(study_path)
    out = tmp_path / "out"
    run_session(study, "P01", 1, out, _options())
    session = out / "pilot" / "P01" / "session-1"
    first = (session / "2-fail" / "log.jsonl").read_bytes()
    runs = run_session(study, "P01", 1, out, _options(redo=2))
    assert [run.number for run in runs] == [2]
    assert (session / "2-fail.aborted-1" / "log.jsonl").read_bytes() == first
    assert (session / "2-fail" / "log.jsonl").read_bytes() != first
    run_session(study, "P01", 1, out, _options(redo=2))
    assert (session / "2-fail.aborted-2").is_dir() and (
        session / "2-fail.aborted-1" / "log.jsonl"
    ).read_bytes() == first
    states = trial_states(out, study, "P01", 1)
    assert states[1].state == "done" and len(states[1].aborted) == 2
    with pytest.raises(ConfigError, match=r"--redo: pilot has trials 1\.\.4, not 5"):
        run_session(study, "P01", 1, out, _options(redo=5))


class _CtrlCAtTick(ScenarioRun):
    """Ctrl-C pressed during the third tick of a trial."""

    def tick(self) -> Any:
        if self.ticks == 2:
            raise KeyboardInterrupt
        return super().tick()


def test_ctrl_c_marks_the_trial_aborted_stops_the_session_and_the_next_run_resumes_there(
    study_path: Path, tmp_path: Path
) -> None:
    study = load_study(study_path)
    out = tmp_path / "out"
    calls: list[int] = []

    def make_run(*args: Any, **kwargs: Any) -> ScenarioRun:
        calls.append(1)
        return (_CtrlCAtTick if len(calls) == 2 else ScenarioRun)(*args, **kwargs)

    runs = run_session(study, "P01", 1, out, _options(), make_run=make_run)
    assert [(run.number, run.summary.status) for run in runs] == [(1, "success"), (2, "stopped")]
    session = out / "pilot" / "P01" / "session-1"
    assert runs[1].set_aside_to == session / "2-fail.aborted-1"
    assert read_log(session / "2-fail.aborted-1" / "log.jsonl")[-1]["status"] == "stopped"
    assert [state.state for state in trial_states(out, study, "P01", 1)] == ["done", "aborted", "to do", "to do"]
    again = run_session(study, "P01", 1, out, _options())
    assert [run.number for run in again] == [2, 3, 4]
    assert [state.state for state in trial_states(out, study, "P01", 1)] == ["done"] * 4


def test_a_missing_log_field_is_refused_before_anything_runs(study_path: Path, tmp_path: Path) -> None:
    study = load_study(study_path)
    with pytest.raises(ConfigError, match="--field experimenter=VALUE"):
        run_session(study, "P01", 1, tmp_path / "out", SessionOptions(picture=False))
    assert not (tmp_path / "out").exists()


def test_a_long_summary_and_a_cut_off_log_are_read_for_what_they_are(tmp_path: Path) -> None:
    from nicol.app.study.trials import last_summary

    log = tmp_path / "log.jsonl"
    incidents = [{"kind": "clipped", "detail": "x" * 100}] * 3000  # about 400 kB on one line
    log.write_text(
        '{"type": "header"}\n' + json.dumps({"type": "summary", "status": "success", "incidents": incidents}) + "\n"
    )
    summary = last_summary(log)
    assert summary is not None and summary["status"] == "success"
    log.write_text('{"type": "header"}\n{"type": "status", "tick": 3}\n{"type": "summ')
    assert last_summary(log) is None


def test_with_the_console_every_trial_serves_it_in_turn_and_lets_the_port_go(study_path: Path, tmp_path: Path) -> None:
    import socket

    from nicol.app.console.session import ConsoleOptions

    with socket.socket() as probe:  # a free port, given back at once
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    served: list[int] = []

    def make_run(*args: Any, **kwargs: Any) -> ScenarioRun:
        run = ScenarioRun(*args, **kwargs)
        original = run.run

        def run_and_see(*run_args: Any, **run_kwargs: Any) -> Any:
            with socket.socket() as other, pytest.raises(OSError):  # the trial's console holds the port
                other.bind(("127.0.0.1", port))
            served.append(run.ticks)
            return original(*run_args, **run_kwargs)

        run.run = run_and_see  # type: ignore[method-assign]
        return run

    options = _options(console=ConsoleOptions(enabled=True, port=port, pace=0.0))
    runs = run_session(load_study(study_path), "P01", 1, tmp_path / "out", options, make_run=make_run)
    assert [run.summary.status for run in runs] == ["success", "failure", "success", "failure"]
    assert len(served) == 4
    with socket.socket() as again:  # every trial's console let the port go
        again.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        again.bind(("127.0.0.1", port))


def test_a_bad_pace_for_a_study_is_one_line_before_anything_runs(
    study_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.app.cli import main

    out = tmp_path / "out"
    code = main(
        [
            "study",
            "run",
            str(study_path),
            "--participant",
            "P01",
            "--field",
            "experimenter=AB",
            "--out",
            str(out),
            "--pace",
            "-1",
        ]
    )
    assert code == 2 and not out.exists()
    assert "--pace" in capsys.readouterr().err.strip()


# A second process runs P01's session and stops in the middle of trial 1 (its folder live, its log unfinished)
# until it is told to go on: it says so on stdout and waits on stdin, so nothing here sleeps.
_SESSION_IN_ANOTHER_PROCESS = """\
import sys
from pathlib import Path
from nicol.app.runner import ScenarioRun
from nicol.app.study.spec import load_study
from nicol.app.study.trials import SessionOptions, run_session

class PausedInTheFirstTrial(ScenarioRun):
    paused = False

    def tick(self):
        if self.ticks == 1 and not PausedInTheFirstTrial.paused:
            PausedInTheFirstTrial.paused = True
            print("live", flush=True)
            sys.stdin.readline()
        return super().tick()

options = SessionOptions(fields={"experimenter": "AB"}, picture=False)
runs = run_session(load_study(Path(sys.argv[1])), "P01", 1, Path(sys.argv[2]), options, make_run=PausedInTheFirstTrial)
print(" ".join(run.summary.status for run in runs), flush=True)
"""


def test_a_second_run_for_the_participant_is_refused_naming_the_holder_and_leaves_its_live_trial_alone(
    study_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import socket
    import subprocess
    import sys

    from nicol.app.cli import main

    out = tmp_path / "out"
    session = out / "pilot" / "P01" / "session-1"
    other = subprocess.Popen(
        [sys.executable, "-c", _SESSION_IN_ANOTHER_PROCESS, str(study_path), str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert other.stdout is not None and other.stdout.readline() == "live\n"
        live_log = (session / "1-pass" / "log.jsonl").read_bytes()
        code = main(
            ["study", "run", str(study_path), "--participant", "P01", "--field", "experimenter=AB", "--out", str(out)]
        )
        error = capsys.readouterr().err.strip()
        assert code == 2 and len(error.splitlines()) == 1
        assert str(out / "pilot" / "P01" / "session.lock") in error
        assert f"pid {other.pid} on host {socket.gethostname()} since " in error and "in a session already" in error
        assert sorted(path.name for path in session.iterdir()) == ["1-pass"]  # the live folder kept its name
        assert (session / "1-pass" / "log.jsonl").read_bytes().startswith(live_log)
        assert main(["study", "status", str(study_path), "--from", str(out)]) == 0
        shown = capsys.readouterr().out
        assert "aborted" not in shown
        assert f"trial 1 (pass): running (pid {other.pid} on {socket.gethostname()} since " in shown
        assert (out / "pilot" / "P01" / "session.lock").read_text().startswith(f'{{"pid": {other.pid},')  # still its
    finally:
        finished, _ = other.communicate("go on\n", timeout=120)
    assert other.returncode == 0 and finished.split() == ["success", "failure", "success", "failure"]
    assert sorted(path.name for path in session.iterdir()) == ["1-pass", "2-fail", "3-pass", "4-fail"]
    assert [state.state for state in trial_states(out, load_study(study_path), "P01", 1)] == ["done"] * 4


def test_a_lock_file_left_by_a_crash_blocks_nothing_and_its_cut_off_trial_is_set_aside(
    study_path: Path, tmp_path: Path
) -> None:
    study = load_study(study_path)
    out = tmp_path / "out"
    session = out / "pilot" / "P01" / "session-1"
    (session / "1-pass").mkdir(parents=True)
    (session / "1-pass" / "log.jsonl").write_text('{"type": "header"}\n{"type": "status", "tick": 3}\n')
    lock = out / "pilot" / "P01" / "session.lock"
    lock.write_text('{"pid": 4194304, "host": "crashed", "started_utc": "2020-01-01T00:00:00+00:00"}')
    runs = run_session(study, "P01", 1, out, _options())
    assert [run.summary.status for run in runs] == ["success", "failure", "success", "failure"]
    assert (session / "1-pass.aborted-1" / "log.jsonl").read_text().endswith('"tick": 3}\n')
    assert lock.read_text() == ""  # let go: no holder named any more


def test_a_trial_folder_made_by_someone_else_meanwhile_is_refused_and_never_set_aside(
    study_path: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"

    def make_run(*args: Any, **kwargs: Any) -> ScenarioRun:
        kwargs["output_dir"].mkdir(parents=True)
        (kwargs["output_dir"] / "theirs.txt").write_text("not this run's")
        return ScenarioRun(*args, **kwargs)

    with pytest.raises(ConfigError, match=r"1-pass: the trial's folder appeared while the trial started"):
        run_session(load_study(study_path), "P01", 1, out, _options(), make_run=make_run)
    session = out / "pilot" / "P01" / "session-1"
    assert sorted(path.name for path in session.iterdir()) == ["1-pass"]
    assert (session / "1-pass" / "theirs.txt").read_text() == "not this run's"


def _status(study_path: Path, out: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    from nicol.app.cli import main

    capsys.readouterr()
    code = main(["study", "status", str(study_path), "--from", str(out)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _cut_off_trial(out: Path, lock_holder: dict[str, object]) -> None:
    """Trial 1 of P01's session 1 with a log and no summary, and the lock file naming `lock_holder`."""
    session = out / "pilot" / "P01" / "session-1"
    (session / "1-pass").mkdir(parents=True)
    (session / "1-pass" / "log.jsonl").write_text('{"type": "header"}\n{"type": "status", "tick": 3}\n')
    (out / "pilot" / "P01" / "session.lock").write_text(json.dumps(lock_holder))


def test_status_shows_the_trial_a_live_session_runs_as_running_with_its_process(
    study_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import os
    import socket

    out = tmp_path / "out"
    started = "2020-01-01T00:00:00+00:00"  # before the trial's folder was made: this holder made it
    _cut_off_trial(out, {"pid": os.getpid(), "host": socket.gethostname(), "started_utc": started})
    code, shown, _ = _status(study_path, out, capsys)
    assert code == 0
    assert "aborted" not in shown
    assert (
        f"P01 session 1 trial 1 (pass): running (pid {os.getpid()} on {socket.gethostname()} since {started})" in shown
    )


def test_status_calls_a_trial_aborted_when_the_lock_names_a_process_gone_or_a_later_one(
    study_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import os
    import socket

    out = tmp_path / "out"
    _cut_off_trial(out, {"pid": 4194304, "host": socket.gethostname(), "started_utc": "2020-01-01T00:00:00+00:00"})
    code, shown, _ = _status(study_path, out, capsys)
    assert code == 0 and "aborted" in shown and "running" not in shown
    later = {"pid": os.getpid(), "host": socket.gethostname(), "started_utc": "2999-01-01T00:00:00+00:00"}
    (out / "pilot" / "P01" / "session.lock").write_text(json.dumps(later))  # the folder is older: a crash's
    code, shown, _ = _status(study_path, out, capsys)
    assert code == 0 and "aborted" in shown and "running" not in shown


def test_status_without_trials_where_it_looked_says_where_and_how_to_point_it_elsewhere(
    study_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.app.cli import main

    monkeypatch.chdir(tmp_path)
    runs = run_session(load_study(study_path), "P01", 1, tmp_path / "pilot", _options())
    assert len(runs) == 4
    capsys.readouterr()
    assert main(["study", "status", str(study_path)]) == 1
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert error.startswith(f"no trials of pilot under {Path('studies') / 'pilot'}; give --from DIR")
    assert "study run --out" in error
    code, shown, _ = _status(study_path, tmp_path / "pilot", capsys)
    assert code == 0 and shown.count("done") == 4 and "to do" not in shown


def test_report_takes_its_folder_as_report_dir_and_the_old_out_with_a_note(
    study_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.app.cli import main

    out = tmp_path / "trials"
    run_session(load_study(study_path), "P01", 1, out, _options())
    capsys.readouterr()
    report = ["study", "report", str(study_path), "--from", str(out)]
    assert main([*report, "--report-dir", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "report.md").is_file() and not capsys.readouterr().err
    assert main([*report, "--out", str(tmp_path / "old")]) == 0
    note = capsys.readouterr().err.strip()
    assert (tmp_path / "old" / "report.md").is_file()
    assert len(note.splitlines()) == 1 and "--report-dir" in note
    assert main(report) == 2
    assert "--report-dir" in capsys.readouterr().err
