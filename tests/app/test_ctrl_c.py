"""Ctrl-C at any moment of `nicol-app run`'s start: one line (`stopped by Ctrl-C`), exit 130, never a traceback; a log
that exists has its header and a `stopped` summary, and no empty run folder is left under out/run.

Each test drives real processes and signals them at a moment it waits for (the log file appearing, or a pause point
of `NICOL_TEST_PAUSE_AT`), several tries at once, since where a signal lands within that moment varies.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

import nicol.app
from nicol.app.entry import ctrl_c_presses, first_ctrl_c_stops
from nicol.app.pause_points import PAUSE_ENV
from nicol.app.run_status import EXIT_CTRL_C
from nicol.app.study_log import read_log

LONG_WAIT = "scenario: long wait\ntick_rate_hz: 20\nmax_sim_time_s: 100000\ntree: {wait: 36000}\n"
STARTUP_TIMEOUT_S = 120.0  # the child imports the command line and the simulator first (slow on a busy machine)
POLL_S = 0.001  # how long one look at the file system waits before the next
ONE_LINE = "stopped by Ctrl-C\n"


@dataclass
class Child:
    process: subprocess.Popen[bytes]
    folder: Path  # its working folder: out/run/ is under it
    log: Path
    stdout: bytes = b""

    def wait_for_output(self, text: str) -> None:
        """Read the child's stdout until `text` appears (a pause point's line), within the start-up timeout."""
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        assert self.process.stdout is not None
        while text.encode() not in self.stdout:
            remaining_s = deadline - time.monotonic()
            assert remaining_s > 0, f"never printed {text!r}: {self.stdout!r}"
            readable, _, _ = select.select([self.process.stdout], [], [], remaining_s)
            if readable:
                chunk = os.read(self.process.stdout.fileno(), 4096)
                assert chunk, f"ended before printing {text!r}: {self.finish()}"
                self.stdout += chunk

    def wait_for_log(self) -> None:
        """Poll the file system until the log exists (no fixed wait: a bounded look every millisecond)."""
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not os.path.lexists(self.log):
            assert self.process.poll() is None, self.finish()
            assert time.monotonic() < deadline, "the log never appeared"
            select.select([], [], [], POLL_S)

    def go_on(self) -> None:
        """Let the child on past the pause point it waits at."""
        assert self.process.stdin is not None
        os.write(self.process.stdin.fileno(), b"\n")

    def signal(self, number: int = signal.SIGINT, times: int = 1) -> None:
        for _ in range(times):
            self.process.send_signal(number)

    def finish(self) -> tuple[int, str, str]:
        """Wait for the child to end: its exit code, stdout and stderr."""
        try:
            out, err = self.process.communicate(timeout=STARTUP_TIMEOUT_S)
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.communicate()
        return self.process.returncode, (self.stdout + out).decode(), err.decode()


def _child_env(pause_at: str | None) -> dict[str, str]:
    """The child imports the same `nicol` as this test process (a tree of links, or the installed one)."""
    env = dict(os.environ)
    env.pop(PAUSE_ENV, None)
    package = Path(nicol.app.__file__).parent.parent
    if package.name == "nicol":
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(package.parent), env.get("PYTHONPATH")]))
    if pause_at is not None:
        env[PAUSE_ENV] = pause_at
    return env


def _start(folder: Path, pause_at: str | None = None) -> Child:
    """`nicol-app run` of a long scenario with a study log, in `folder` (so its run folders go under folder/out/run)."""
    folder.mkdir()
    scenario = folder / "scenario.yaml"
    scenario.write_text(LONG_WAIT, encoding="utf-8")
    log = folder / "run.jsonl"
    command = [sys.executable, "-m", "nicol.app.entry", "run", str(scenario), "--log", str(log)]
    process = subprocess.Popen(
        command,
        cwd=folder,
        env=_child_env(pause_at),
        stdin=subprocess.DEVNULL if pause_at is None else subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    return Child(process, folder, log)


def _tries(
    tmp_path: Path, count: int, one_try: Callable[[Path], tuple[Child, tuple[int, str, str]]]
) -> list[tuple[Child, tuple[int, str, str]]]:
    """`count` tries of `one_try(folder)` at once, each in a folder of its own."""
    with ThreadPoolExecutor(max_workers=count) as pool:
        return list(pool.map(one_try, [tmp_path / f"try-{number}" for number in range(count)]))


def _empty_run_folders(folder: Path) -> list[Path]:
    runs = folder / "out" / "run"
    return [run for run in runs.iterdir() if run.is_dir() and not any(run.iterdir())] if runs.is_dir() else []


def _assert_stopped_by_ctrl_c(child: Child, ended: tuple[int, str, str], *, log_expected: bool = True) -> None:
    code, _out, err = ended
    assert code == EXIT_CTRL_C, err
    assert err == ONE_LINE  # no traceback, no "Exception ignored in BulletClient.__del__"
    if log_expected or child.log.exists():
        header, *_, summary = read_log(child.log)
        assert header["type"] == "header" and header["scenario"] == "long wait"
        assert summary["type"] == "summary" and summary["status"] == "stopped"
        assert summary["reason"] == "stopped by Ctrl-C" and summary["ticks"] == 0
    assert _empty_run_folders(child.folder) == []


def test_the_first_ctrl_c_stops_and_the_ones_after_it_are_counted_and_ignored() -> None:
    cleaned_up: list[str] = []
    with first_ctrl_c_stops():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)  # pressed again during the clean-up
        signal.raise_signal(signal.SIGINT)
        cleaned_up.append("disconnected, summary written")
        assert ctrl_c_presses() == 3
    assert cleaned_up == ["disconnected, summary written"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_ignored_ctrl_c_stays_ignored() -> None:
    """A command started in the background by a script, with SIGINT ignored, is not made to stop on it."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with first_ctrl_c_stops():
            signal.raise_signal(signal.SIGINT)
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize(("presses", "tries"), [(1, 3), (2, 3)])
def test_ctrl_c_as_the_log_appears_leaves_it_with_its_header_and_a_stopped_summary(
    tmp_path: Path, presses: int, tries: int
) -> None:
    """Pressed once, or twice within a millisecond, as the log appears: it used to be left empty (no header, no
    summary, the next run on its path refused) or to print `Exception ignored in BulletClient.__del__`."""

    def one_try(folder: Path) -> tuple[Child, tuple[int, str, str]]:
        child = _start(folder)
        child.wait_for_log()
        child.signal(times=presses)
        return child, child.finish()

    for child, ended in _tries(tmp_path, tries, one_try):
        _assert_stopped_by_ctrl_c(child, ended)


def test_ctrl_c_while_the_simulator_connects_stops_the_run_with_one_line(tmp_path: Path) -> None:
    def one_try(folder: Path) -> tuple[Child, tuple[int, str, str]]:
        child = _start(folder, pause_at="connecting")
        child.wait_for_output("paused at connecting")
        child.go_on()
        child.signal()  # lands somewhere in building the world: the pybullet client, the bodies, the objects
        return child, child.finish()

    for child, ended in _tries(tmp_path, 3, one_try):
        _assert_stopped_by_ctrl_c(child, ended)


def test_ctrl_c_during_the_imports_is_one_line_and_exit_130(tmp_path: Path) -> None:
    def one_try(folder: Path) -> tuple[Child, tuple[int, str, str]]:
        child = _start(folder, pause_at="imports")
        child.wait_for_output("paused at imports")
        child.signal(times=2)
        return child, child.finish()

    for child, ended in _tries(tmp_path, 5, one_try):
        _assert_stopped_by_ctrl_c(child, ended, log_expected=False)
        assert not child.log.exists() and not (child.folder / "out").exists()


def test_ctrl_c_again_while_the_first_is_handled_does_not_cut_the_clean_up(tmp_path: Path) -> None:
    """The first Ctrl-C at the log's creation; two more while the run stops and disconnects: they are ignored, the
    summary is written, and the command still ends with one line."""

    def one_try(folder: Path) -> tuple[Child, tuple[int, str, str]]:
        child = _start(folder, pause_at="log_created,closing")
        child.wait_for_output("paused at log_created")
        child.signal()
        child.wait_for_output("paused at closing")
        child.signal(times=2)
        child.go_on()
        return child, child.finish()

    for child, ended in _tries(tmp_path, 2, one_try):
        _assert_stopped_by_ctrl_c(child, ended)


@pytest.mark.parametrize("signal_name", ["SIGTERM", "SIGHUP"])
def test_a_stop_signal_during_the_set_up_stops_the_run_before_its_first_tick(tmp_path: Path, signal_name: str) -> None:
    child = _start(tmp_path / "try", pause_at="connecting")
    child.wait_for_output("paused at connecting")
    child.signal(getattr(signal, signal_name))
    child.go_on()
    code, out, err = child.finish()
    assert code == 1 and "Traceback" not in err and "Exception ignored" not in err, err
    header, *_, summary = read_log(child.log)
    assert header["type"] == "header" and summary["status"] == "stopped" and summary["ticks"] == 0
    assert summary["reason"] == f"stopped by {signal_name}" and f"stopped by {signal_name}" in out
    assert _empty_run_folders(child.folder) == []
