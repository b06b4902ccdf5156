"""Hostile and broken files through the real entry point: each is exit 2 and one line naming the file, quickly.

`check` reads a scenario and its includes, `config check` a robot file, both through the YAML loader; the files
here are made in the test's folder (the "password file" is a fake with recognisable lines).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.config import loader as config_loader

FAKE_PASSWORD_LINES = (
    "operator:x:1001:1001:Hostile Fixture Secret Line One:/home/operator:/bin/sh",
    "tokenkeeper:x:1002:1002:Hostile Fixture Secret Line Two:/var/lib/keeper:/bin/false",
    "auditor:x:1003:1003:Hostile Fixture Secret Line Three:/srv/audit: [unbalanced",
)
SECRET_MARKERS = ("Hostile Fixture", "operator", "tokenkeeper", "auditor", "/home/operator")


def _laughs(levels: int = 9) -> str:
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"a{n}: &a{n} [{', '.join([f'*a{n - 1}'] * 9)}]" for n in range(1, levels)]
    return "\n".join(lines) + "\n"


def _one_line_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    started = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - started < 2.0
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    return err


HOSTILE_YAML = {
    "alias-bomb": (_laughs(), "aliases"),
    "deep": ("scenario: x\ntree: " + "[" * 500 + "]" * 500 + "\n", "levels deep"),
    "python-tag": ("scenario: x\ntree: !!python/tuple [1, 2]\n", "tag !!python/tuple"),
    "python-object": ("scenario: x\ntree: !!python/object/apply:os.system {args: [id]}\n", "tag !!python/object"),
    "custom-tag": ("scenario: x\ntree: !custom {say: hi}\n", "tag !custom"),
}


@pytest.mark.parametrize("command", [["check"], ["config", "check"]])
@pytest.mark.parametrize("case", list(HOSTILE_YAML))
def test_hostile_yaml_is_one_line_with_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str], case: str
) -> None:
    text, words = HOSTILE_YAML[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text, encoding="utf-8")
    err = _one_line_error([*command, str(path)], capsys)
    assert f"{path}:" in err and words in err
    line = err.split(f"{path}:", 1)[1].split(":", 1)[0]
    assert line.isdigit()


@pytest.mark.parametrize("command", [["check"], ["config", "check"]])
def test_endless_and_blocking_files_are_refused_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str]
) -> None:
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    for path, kind in ((Path("/dev/zero"), "character device"), (fifo, "named pipe"), (tmp_path, "folder")):
        err = _one_line_error([*command, str(path)], capsys)
        assert f"{path}" in err and kind in err


def test_a_huge_robot_file_is_refused_by_its_size(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "robot.yaml"
    with path.open("wb") as sink:
        sink.truncate(config_loader.MAX_YAML_FILE_BYTES * 64)
    err = _one_line_error(["config", "check", str(path)], capsys)
    assert f"{path}" in err and "limit" in err


def test_an_included_file_that_is_not_a_scenario_is_never_printed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for name, lines in (("passwd", FAKE_PASSWORD_LINES), ("shadow", FAKE_PASSWORD_LINES[:2])):
        (tmp_path / name).write_text("\n".join(lines) + "\n", encoding="utf-8")
        scenario = tmp_path / f"uses-{name}.yaml"
        scenario.write_text(f"scenario: x\ninclude: [{name}]\ntree:\n  note: hi\n", encoding="utf-8")
        assert main(["check", str(scenario)]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and name in err
        assert not any(marker in err for marker in SECRET_MARKERS), err


def test_an_included_mapping_of_foreign_keys_is_never_printed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "secrets.yaml").write_text(
        "operator_token: Hostile Fixture Secret Token\ntokenkeeper: {password: Hostile Fixture Secret}\n"
    )
    scenario = tmp_path / "main.yaml"
    scenario.write_text("scenario: x\ninclude: [secrets.yaml]\ntree:\n  note: hi\n", encoding="utf-8")
    err = _one_line_error(["check", str(scenario)], capsys)
    assert "secrets.yaml:1:1: none of its 2 top-level keys" in err
    assert not any(marker in err for marker in SECRET_MARKERS), err


def test_a_non_utf8_include_names_the_byte_and_its_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "lib.yaml").write_bytes(b"subtrees:\n  hello: {note: caf\xe9}\n")
    scenario = tmp_path / "main.yaml"
    scenario.write_text("scenario: x\ninclude: [lib.yaml]\ntree:\n  note: hi\n", encoding="utf-8")
    err = _one_line_error(["check", str(scenario)], capsys)
    assert "lib.yaml:2:20: not UTF-8 text: byte 0xe9 at offset 29" in err


def test_the_installed_command_refuses_a_pipe_in_one_line(tmp_path: Path) -> None:
    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)
    import_root = Path(config_loader.__file__).parents[2]  # the folder that holds this `nicol`
    done = subprocess.run(
        [sys.executable, "-c", "import sys; from nicol.app.cli import main; sys.exit(main())", "check", str(fifo)],
        env={**os.environ, "PYTHONPATH": str(import_root)},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"error: {fifo}: is a named pipe, not a regular file"]


def test_an_error_naming_a_path_with_colon_words_prints_it_as_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "root:x:0:0.yaml"  # rich would turn :x: into an emoji
    assert main(["check", str(path)]) == 2
    assert "root:x:0:0.yaml" in capsys.readouterr().err
