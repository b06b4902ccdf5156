"""`ask_operator` is checked when the file is loaded, at the mistake's line; its output counts as written."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.cli import main

HEADER = "scenario: ask\ntree:\n  sequence:\n"


def _check(tmp_path: Path, body: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    path = tmp_path / "scenario.yaml"
    path.write_text(HEADER + body, encoding="utf-8")
    code = main(["check", str(path)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("node", "expected"),
    [
        ('{question: "Go?", options: ["yes", "no"], default: "maybe"}', "default"),
        ('{question: "Go?", options: ["yes", "yes"]}', "options repeat 'yes'"),
        ('{question: "Go?", options: []}', "options"),
        ('{question: "Go?", options: ["yes"], timeout_s: -1}', "timeout_s"),
        ('{question: "Go ${where", options: ["yes"]}', "question"),
        ('{question: "Go?", options: ["yes"], output: "not a key"}', "output"),
    ],
)
def test_mistakes_are_refused_at_their_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], node: str, expected: str
) -> None:
    code, err = _check(tmp_path, f"    - ask_operator: {node}\n", capsys)
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "scenario.yaml:4:" in err and expected in err


def test_its_output_is_a_written_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    body = (
        '    - ask_operator: {question: "Go?", options: ["yes", "no"], output: go, default: "no"}\n'
        '    - check: {value: $go, op: "==", against: "yes"}\n'
    )
    assert _check(tmp_path, body, capsys)[0] == 0
    body_read_first = '    - check: {value: $go, op: "==", against: "yes"}\n' + body
    code, err = _check(tmp_path, body_read_first, capsys)
    assert code == 2 and "go" in err
