"""`run --console` and `--pace` from the command line: mistakes are one line and exit 2 before anything is built;
a console run serves its page, prints where, and leaves nothing listening. `Pacer` on an injected clock."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.app.console.live import Pacer
from nicol.app.console.session import needed_token

from .conftest import DECISION_SCENARIO


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--pace", "-1"], "--pace"),
        (["--pace", "nan"], "--pace"),
        (["--backend", "emulated", "--pace", "2"], "applies to the simulator only"),
        (["--console", "--console-port", "70000"], "--console-port"),
        (["--console", "--console-token", " "], "--console-token"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(
    options: list[str], expected: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["run", str(DECISION_SCENARIO), "--out-dir", str(tmp_path), *options]) == 2
    assert expected in _one_line_error(capsys)


def test_a_port_in_use_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        assert (
            main(["run", str(DECISION_SCENARIO), "--console", "--console-port", str(port), "--out-dir", str(tmp_path)])
            == 2
        )
    assert f"127.0.0.1:{port}: in use" in _one_line_error(capsys)


def test_a_console_run_prints_its_address_and_lets_the_port_go(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = main(
        [
            "run",
            str(DECISION_SCENARIO),
            "--console",
            "--console-port",
            "0",
            "--pace",
            "0",
            "--log",
            str(tmp_path / "log.jsonl"),
            "--out-dir",
            str(tmp_path / "out"),
        ]
    )
    out = capsys.readouterr().out
    assert code == 1  # nobody answered: the default, no, takes the failing branch
    line = next(line for line in out.splitlines() if line.startswith("operator console: "))
    port = int(line.rsplit(":", 1)[1].strip("/"))
    with socket.socket() as probe:
        assert probe.connect_ex(("127.0.0.1", port)) != 0  # nothing listens any more


def test_off_loopback_a_token_is_generated() -> None:
    assert needed_token("127.0.0.1", None) is None
    assert needed_token("localhost", "given") == "given"
    assert needed_token("192.0.2.7", None, generate=lambda: "fresh") == "fresh"
    assert needed_token("192.0.2.7", "given") == "given"


class FakeWall:
    def __init__(self) -> None:
        self.now_s = 100.0
        self.slept: list[float] = []

    def sleep(self, seconds: float) -> None:
        self.slept.append(round(seconds, 6))
        self.now_s += seconds


def test_the_pacer_keeps_sim_time_to_wall_time() -> None:
    wall = FakeWall()
    pacer = Pacer(2.0, wall_clock=lambda: wall.now_s, sleep=wall.sleep)
    pacer.wait(0.0)
    pacer.wait(0.1)  # 0.1 s of sim time at 2x: 0.05 s of wall time
    wall.now_s += 0.01  # a tick that took 10 ms
    pacer.wait(0.2)
    assert wall.slept == [0.05, 0.04]
    wall.now_s += 5.0  # far behind (a pause, a slow tick): no rush to catch up
    pacer.wait(0.3)
    pacer.wait(0.4)
    assert wall.slept[-1] == 0.05
    assert Pacer(0.0, wall_clock=lambda: wall.now_s, sleep=wall.sleep).wait(9.0) is None
