"""SIGTERM and SIGHUP stop a run as Ctrl-C does (arms held, summary written, robot disconnected); an engaged
e-stop ends the run at once and nothing speaks or retries after it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import nicol.app
from nicol.app.run_signals import stop_on_signals
from nicol.app.run_summary import Incident
from nicol.app.runner import ScenarioRun
from nicol.app.study_log import read_log
from nicol.hardware.interfaces import RobotEvent

LONG_WAIT = "scenario: long wait\ntick_rate_hz: 20\nmax_sim_time_s: 100000\ntree: {wait: 36000}\n"
STARTUP_TIMEOUT_S = 90.0  # the child imports the simulator and builds the world first
EXIT_TIMEOUT_S = 60.0


def _write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _records(log: Path) -> list[dict[str, object]]:
    """The complete lines written so far (a line being written is left for the next poll)."""
    if not log.exists():
        return []
    text = log.read_text(encoding="utf-8")
    return [json.loads(line) for line in text.splitlines(keepends=True) if line.endswith("\n")]


def _started(log: Path) -> bool:
    return any(record.get("status") == "started" for record in _records(log))


def _child_env() -> dict[str, str]:
    """The child imports the same `nicol` as this test process (a tree of links, or the installed one)."""
    env = dict(os.environ)
    package = Path(nicol.app.__file__).parent.parent
    if package.name == "nicol":
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(package.parent), env.get("PYTHONPATH")]))
    return env


@pytest.mark.parametrize("signal_name", ["SIGTERM", "SIGHUP"])
def test_a_signal_to_nicol_app_run_stops_it_with_a_summary(tmp_path: Path, signal_name: str) -> None:
    log = tmp_path / "run.jsonl"
    command = [
        sys.executable,
        "-m",
        "nicol.app.cli",
        "run",
        str(_write(tmp_path, LONG_WAIT)),
        "--log",
        str(log),
        "--out-dir",
        str(tmp_path / "out"),
    ]
    child = subprocess.Popen(command, env=_child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not _started(log):
            assert child.poll() is None, child.communicate()
            assert time.monotonic() < deadline, "the run never logged its start"
            time.sleep(0.05)  # polling a file written by another process; no fixed wait for an outcome
        child.send_signal(getattr(signal, signal_name))
        out, err = child.communicate(timeout=EXIT_TIMEOUT_S)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 1, err
    summary = read_log(log)[-1]
    assert summary["type"] == "summary" and summary["status"] == "stopped"
    assert summary["reason"] == f"stopped by {signal_name}"
    assert [incident["kind"] for incident in summary["incidents"]] == ["stopped"]
    assert f"stopped by {signal_name}" in out and "Traceback" not in err


def test_a_signal_inside_a_tick_stops_after_that_tick_and_the_old_handlers_come_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGHUP)
    run = ScenarioRun(_write(tmp_path, LONG_WAIT), log_path=tmp_path / "run.jsonl")
    with stop_on_signals(run), run:
        assert signal.getsignal(signal.SIGHUP) not in before  # else the signal below would end the test process
        arm = run.robot.arms["right"]
        handle = arm.move_to([1.2, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        tick_tree = run.tree.tick

        def tick_and_get_signalled() -> None:
            if run.ticks == 2:
                os.kill(os.getpid(), signal.SIGHUP)  # lands while the tree ticks
            tick_tree()

        monkeypatch.setattr(run.tree, "tick", tick_and_get_signalled)
        summary = run.run()
        held = arm.read_positions()
        run.robot.clock.advance(0.5)
        assert np.allclose(arm.read_positions(), held, atol=2e-3)
    assert summary.status == "stopped" and summary.reason == "stopped by SIGHUP" and summary.ticks == 3
    assert handle.status.value == "cancelled"
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGHUP)) == before
    assert read_log(tmp_path / "run.jsonl")[-1]["reason"] == "stopped by SIGHUP"


def test_a_signal_between_ticks_stops_before_the_next_tick(tmp_path: Path) -> None:
    def signal_after_tick_4(run: ScenarioRun) -> None:
        if run.ticks == 4:
            os.kill(os.getpid(), signal.SIGTERM)

    run = ScenarioRun(_write(tmp_path, LONG_WAIT))
    with stop_on_signals(run), run:
        summary = run.run(on_tick=signal_after_tick_4)
    assert summary.status == "stopped" and summary.reason == "stopped by SIGTERM" and summary.ticks == 4


RETRIES_AND_SPEAKS = """\
scenario: keeps trying
tick_rate_hz: 20
max_sim_time_s: 60
tree:
  retry:
    attempts: 50
    child:
      sequence:
        - say: Let me try again.
        - wait: 0.1
        - fail: it did not work
"""


def test_an_engaged_e_stop_ends_the_run_and_nothing_speaks_or_retries_after_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, RETRIES_AND_SPEAKS), log_path=log) as run:
        assert run.tick_until(lambda r: len(r.cues("utterance")) == 2)
        ticks, said = run.ticks, len(run.cues("utterance"))
        monkeypatch.setattr(run.robot, "estop_reason", lambda: "the operator pressed the e-stop")
        summary = run.run()
        assert run.tick().name == "FAILURE" and run.ticks == ticks  # the tree never ticks again
    assert summary.status == "estop" and summary.exit_code == 1
    assert summary.reason == "e-stop: the operator pressed the e-stop"
    assert len(run.cues("utterance")) == said and summary.ticks == ticks
    assert [incident.kind for incident in summary.incidents] == ["estop"]
    logged = [record for record in read_log(log) if record["type"] == "incident"]
    assert [(record["incident"], record["detail"]) for record in logged] == [("estop", summary.reason)]


def test_an_e_stop_the_backend_reported_is_one_incident(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with ScenarioRun(_write(tmp_path, LONG_WAIT)) as run:
        run.tick()
        now_s = run.sim_time_s
        run.robot.publish(RobotEvent(now_s, "estop", "right_arm bus", "button pressed"))
        monkeypatch.setattr(run.robot, "estop_reason", lambda: "button pressed")
        summary = run.run()
    assert summary.status == "estop" and summary.ticks == 1
    assert summary.incidents == (Incident(round(now_s, 6), "estop", "right_arm bus", "button pressed"),)
