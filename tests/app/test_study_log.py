"""The study log is never lost: never overwritten, one time origin, a summary even when the set-up fails, flushed
to the disk; and each run's outputs in a folder of its own."""

from __future__ import annotations

import itertools
import os
import signal
from collections.abc import Callable
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import pytest

from nicol.app.cli import main
from nicol.app.runner import ScenarioRun
from nicol.app.study_log import LogHeader, StudyLog, read_log
from nicol.config.errors import ConfigError, NicolError
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.robot import SimRobot

SHORT = "scenario: short\ntick_rate_hz: 20\ntree:\n  sequence: [{wait: 0.2}, {note: done}]\n"
SPEAKS = "scenario: speaks\ntick_rate_hz: 20\ntree:\n  sequence: [{say: Hello.}, {note: done}]\n"
STARTED = datetime(2026, 3, 4, 5, 6, 7, 890000, tzinfo=UTC)


def _write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _counting_clock(step_s: float = 0.025) -> itertools.count[float]:
    return itertools.count(100.0, step_s)


def test_an_existing_log_is_refused_before_anything_is_built(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "run.jsonl"
    log.write_text('{"type": "header", "participant": "P01"}\n', encoding="utf-8")
    built: list[bool] = []
    monkeypatch.setattr(SimRobot, "connect", lambda robot: built.append(True))
    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, SHORT)), "--log", str(log), "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--overwrite" in err and str(log) in " ".join(err.split())
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert log.read_text(encoding="utf-8") == '{"type": "header", "participant": "P01"}\n'
    assert built == [] and not out.exists()


def test_overwrite_replaces_an_existing_log(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    log.write_text("an earlier run\n", encoding="utf-8")
    assert (
        main(["run", str(_write(tmp_path, SHORT)), "--log", str(log), "--out-dir", str(tmp_path / "o"), "--overwrite"])
        == 0
    )
    records = read_log(log)
    assert records[0]["type"] == "header" and records[-1]["type"] == "summary"


def _header() -> LogHeader:
    return LogHeader(
        started_utc=STARTED,
        scenario="short",
        scenario_file="scenario.yaml",
        scenario_file_absolute="/scenarios/scenario.yaml",
        scenario_sha256="0" * 64,
        version="0.1.0",
        seed=0,
        backend="sim",
        participant=None,
        session=None,
        condition=None,
        tick_rate_hz=20.0,
        output_dir=None,
        blackboard_overrides={},
        skills={},
    )


def test_the_log_is_created_exclusively_so_a_racing_run_cannot_overwrite_it(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    first = StudyLog(log, lambda: 0.0, _header())
    with pytest.raises(ConfigError, match="already exists"):
        StudyLog(log, lambda: 0.0, _header())
    first.close()
    link = tmp_path / "link.jsonl"
    link.symlink_to(tmp_path / "elsewhere.jsonl")  # a dangling link would be followed by a plain open("w")
    with pytest.raises(ConfigError, match="already exists"):
        StudyLog(link, lambda: 0.0, _header())
    assert not (tmp_path / "elsewhere.jsonl").exists()


def test_the_log_exists_only_with_its_header_even_when_ctrl_c_is_pressed_as_it_is_created(tmp_path: Path) -> None:
    """Ctrl-C pressed right as the file was created used to leave it empty: no header, and the next run refused."""
    log = tmp_path / "run.jsonl"
    real_open = Path.open

    def open_as_ctrl_c_is_pressed(path: Path, *args: Any, **kwargs: Any) -> Any:
        opened = real_open(path, *args, **kwargs)
        signal.raise_signal(signal.SIGINT)
        return opened

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Path, "open", open_as_ctrl_c_is_pressed)
        with pytest.raises(KeyboardInterrupt):
            StudyLog(log, lambda: 0.0, _header())
    assert [record["type"] for record in read_log(log)] == ["header"]


def test_the_header_has_the_start_in_utc_and_every_wall_time_counts_from_it(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    ticks = _counting_clock()
    local = STARTED.astimezone(timezone(timedelta(hours=2)))  # a local clock is written in UTC
    with ScenarioRun(_write(tmp_path, SHORT), log_path=log, wall_clock=lambda: next(ticks), utc_clock=lambda: local):
        pass
    header, *events, summary = read_log(log)
    assert header["started_utc"] == "2026-03-04T05:06:07.890000+00:00"
    assert datetime.fromisoformat(header["started_utc"]) == STARTED
    walls = [event["wall_time_s"] for event in events]
    assert walls == sorted(walls) and walls[0] > 0
    assert summary["type"] == "summary" and summary["wall_time_s"] > walls[-1]
    # one clock read per record after the origin: the summary is the last reading of the same clock
    assert summary["wall_time_s"] == pytest.approx(walls[-1] + 0.025)
    assert 0 < summary["setup_wall_time_s"] < walls[-1]


def test_a_connect_that_fails_still_leaves_a_header_and_a_summary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_port(robot: SimRobot) -> None:
        raise NicolError("cannot open DYNAMIXEL bus /dev/ttyUSB9: no such port\n(second line)")

    monkeypatch.setattr(SimRobot, "connect", no_port)
    log = tmp_path / "run.jsonl"
    with pytest.raises(NicolError, match="ttyUSB9"):
        ScenarioRun(_write(tmp_path, SHORT), log_path=log).start()
    header, *_, summary = read_log(log)
    assert header["type"] == "header" and header["scenario"] == "short"
    assert summary["type"] == "summary" and summary["status"] == "setup_failed" and summary["ticks"] == 0
    assert summary["reason"] == "cannot open DYNAMIXEL bus /dev/ttyUSB9: no such port"
    assert [incident["kind"] for incident in summary["incidents"]] == ["setup_failed"]


def test_a_tree_set_up_that_fails_is_summarised_and_the_robot_disconnected(
    tmp_path: Path, failing_tree_setup: Callable[[Exception], None], sim_disconnects: list[tuple[Any, ...]]
) -> None:
    failing_tree_setup(NicolError("node 'locate': cannot load the vision model weights/colour.pt"))
    log = tmp_path / "run.jsonl"
    with pytest.raises(NicolError, match="vision model"):
        ScenarioRun(_write(tmp_path, SHORT), log_path=log).start()
    summary = read_log(log)[-1]
    assert summary["status"] == "setup_failed" and "cannot load the vision model" in summary["reason"]
    assert len(sim_disconnects) == 1


def test_the_cli_shows_one_line_for_a_bad_robot_config_and_the_log_says_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "robot.yaml"
    config.write_text("arms: [1\n", encoding="utf-8")
    log = tmp_path / "run.jsonl"
    args = ["run", str(_write(tmp_path, SHORT)), "--backend", "real", "--robot-config", str(config)]
    assert main([*args, "--log", str(log)]) == 2
    err = capsys.readouterr().err
    assert "robot.yaml:2" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    header, *_, summary = read_log(log)
    assert header["backend"] == "real" and summary["status"] == "setup_failed" and "robot.yaml:2" in summary["reason"]


def test_the_summary_is_synced_to_the_disk(tmp_path: Path, record_calls: Callable[[Any, str], list[Any]]) -> None:
    synced = record_calls(os, "fsync")
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, SHORT), log_path=log) as run:
        run.run()
        assert synced == []  # events are flushed; the one sync is at the summary
    assert len(synced) == 1 and read_log(log)[-1]["type"] == "summary"


class _FullDisk:
    """A log file whose writes fail from the n-th on, as on a full disk."""

    def __init__(self, inner: object, fail_from: int) -> None:
        self.inner = inner
        self.writes = 0
        self.fail_from = fail_from

    def write(self, text: str) -> int:
        self.writes += 1
        if self.writes >= self.fail_from:
            raise OSError(28, "No space left on device")
        return self.inner.write(text)  # type: ignore[attr-defined, no-any-return]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


def test_a_log_that_cannot_be_written_stops_the_run_safely_and_says_so(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    path = _write(
        tmp_path, "scenario: long\ntick_rate_hz: 20\ntree:\n  sequence: [{wait: 0.1}, {note: hi}, {wait: 30}]\n"
    )
    with ScenarioRun(path, log_path=log) as run:
        handle = run.robot.arms["right"].move_to([1.2, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        run.tick()
        assert run._log is not None
        run._log._file = _FullDisk(run._log._file, fail_from=1)  # type: ignore[assignment]
        summary = run.run(max_ticks=50)  # the failing write raises nowhere into the tick loop
    assert summary.status == "log_failed" and "No space left on device" in summary.reason
    assert summary.ticks == 3 and handle.status.value == "cancelled"  # stopped on the tick of the first lost record
    assert run.log_failure is not None and "No space left on device" in run.log_failure


def test_each_run_without_out_dir_gets_a_fresh_folder(tmp_path: Path) -> None:
    path = _write(tmp_path, SPEAKS)
    folders = []
    for _ in range(2):
        with ScenarioRun(path, output_root=tmp_path / "out" / "run", utc_clock=lambda: STARTED) as run:
            run.run()
            folders.append(run.output_dir)
    assert folders == [tmp_path / "out/run/speaks-20260304T050607Z", tmp_path / "out/run/speaks-20260304T050607Z-2"]
    for folder in folders:
        assert folder is not None and sorted(p.name for p in folder.iterdir()) == ["say_001.wav"]


def test_a_fresh_folder_left_empty_by_a_run_that_ended_early_is_removed(tmp_path: Path) -> None:
    """Runs stopped in their set-up used to leave an empty folder each under out/run/ (68 of them)."""
    root = tmp_path / "out" / "run"
    with ScenarioRun(_write(tmp_path, SHORT), output_root=root) as stopped:
        stopped.request_stop("stopped by SIGTERM")
        assert stopped.run().status == "stopped" and stopped.output_dir is not None and stopped.output_dir.is_dir()
    assert list(root.iterdir()) == []
    with ScenarioRun(_write(tmp_path, SPEAKS), output_root=root) as spoke:
        spoke.tick_until(lambda run: len(run.cues("utterance")) == 1)
        spoke.stop("stopped by the operator")
    assert spoke.output_dir is not None and [p.name for p in spoke.output_dir.iterdir()] == ["say_001.wav"]
    named = tmp_path / "named"
    with ScenarioRun(_write(tmp_path, SHORT), output_dir=named) as asked_for:
        asked_for.stop("stopped by the operator")
    assert named.is_dir()  # a folder the user named stays, empty or not


def test_a_log_that_cannot_be_made_leaves_no_fresh_folder(tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("", encoding="utf-8")
    root = tmp_path / "out" / "run"
    run = ScenarioRun(_write(tmp_path, SHORT), output_root=root, log_path=tmp_path / "a-file" / "run.jsonl")
    with pytest.raises(ConfigError, match="cannot write the study log"):
        run.start()
    assert list(root.iterdir()) == []


def test_the_cli_default_out_dir_never_mixes_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, "scenario: two words\ntick_rate_hz: 20\ntree: {say: Hello.}\n")
    assert main(["run", str(path)]) == 0
    assert main(["run", str(path), "--log", "run.jsonl"]) == 0
    folders = sorted((tmp_path / "out" / "run").iterdir())
    assert len(folders) == 2 and all(folder.name.startswith("two-words-20") for folder in folders)
    assert all([p.name for p in folder.iterdir()] == ["say_001.wav"] for folder in folders)
    assert read_log(tmp_path / "run.jsonl")[0]["output_dir"] == str(Path("out/run") / folders[1].name)
    assert f"{Path('out/run') / folders[1].name}/*.wav" in capsys.readouterr().out


def test_an_out_dir_holding_an_earlier_runs_wavs_is_refused_unless_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "say_009.wav").write_bytes(b"RIFF")
    (out / "notes.txt").write_text("mine")
    path = _write(tmp_path, SPEAKS)
    assert main(["run", str(path), "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out-dir" in err and "earlier run" in err and len(err.strip().splitlines()) == 1
    assert (out / "say_009.wav").exists()
    assert main(["run", str(path), "--out-dir", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "say_001.wav"]  # the stale WAV is gone
    with pytest.raises(ConfigError, match="not a folder"):
        ScenarioRun(path, output_dir=out / "notes.txt").start()


TWO_OBJECTS = """scenario: two_objects
tick_rate_hz: 20
world:
  objects:
    - {name: cup, shape: cylinder, position_xy_m: [0.45, 0.12], radius_m: 0.03, height_m: 0.14,
       top_colour_rgb: [0.9, 0.8, 0.1], bottom_colour_rgb: [0.1, 0.7, 0.2]}
    - {name: block, shape: box, position_xy_m: [0.6, -0.4], yaw_rad: 0.5, size_m: [0.04, 0.06, 0.1]}
tree:
  sequence: [{wait: 0.1}, {note: done}]
"""


def test_the_world_record_after_the_header_gives_each_declared_objects_true_pose(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, TWO_OBJECTS), log_path=log) as run:
        assert run._robot is not None
        truth = run._robot.object_states()
        run.run()
    header, world, *_ = read_log(log)
    assert header["type"] == "header" and world["type"] == "world"
    assert world["sim_time_s"] == 0.0 and world["wall_time_s"] >= 0.0
    cup, block = world["objects"]
    assert cup == {
        "name": "cup",
        "shape": "cylinder",
        "size": {"radius_m": 0.03, "height_m": 0.14},
        "colours": {"top_rgb": [0.9, 0.8, 0.1], "bottom_rgb": [0.1, 0.7, 0.2]},
        "mass_kg": 0.1,
        "position_m": pytest.approx(list(truth["cup"].position_m), abs=1e-6),
        "yaw_rad": 0.0,
        "pose_source": "backend",
        "upright": True,
        "on_table": True,
        "held_by": None,
    }
    assert cup["position_m"] == pytest.approx([0.45, 0.12, TABLE_TOP_Z_M + 0.07], abs=2e-3)  # standing on the table
    assert block["name"] == "block" and block["shape"] == "box" and block["size"] == {"size_m": [0.04, 0.06, 0.1]}
    assert block["colours"] == {"top_rgb": [0.85, 0.1, 0.1], "bottom_rgb": [0.1, 0.25, 0.85]}  # the defaults
    assert block["position_m"] == pytest.approx([0.6, -0.4, TABLE_TOP_Z_M + 0.05], abs=2e-3)
    assert block["yaw_rad"] == 0.5 and block["pose_source"] == "backend"


def test_a_backend_that_knows_no_objects_logs_the_declarations_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(SimRobot, "object_states", lambda robot: {})  # as the real robot: no object tracking
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, TWO_OBJECTS), log_path=log):
        pass
    world = read_log(log)[1]
    assert [item["name"] for item in world["objects"]] == ["cup", "block"]
    assert [item["position_m"] for item in world["objects"]] == [[0.45, 0.12, None], [0.6, -0.4, None]]
    assert {item["pose_source"] for item in world["objects"]} == {"declared"}
    assert world["objects"][1]["yaw_rad"] == 0.5 and world["objects"][0]["upright"] is None


def test_a_scenario_without_objects_logs_the_default_grasp_object(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, SHORT), log_path=log):
        pass
    world = read_log(log)[1]
    assert [item["name"] for item in world["objects"]] == ["grasp_object"]
    assert world["objects"][0]["pose_source"] == "backend"


def test_the_emulated_robot_knows_no_objects_so_its_world_record_holds_the_declarations(tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, TWO_OBJECTS), backend="emulated", log_path=log):
        pass
    header, world, *_ = read_log(log)
    assert header["backend"] == "emulated" and world["type"] == "world"
    assert [(item["name"], item["pose_source"], item["position_m"]) for item in world["objects"]] == [
        ("cup", "declared", [0.45, 0.12, None]),
        ("block", "declared", [0.6, -0.4, None]),
    ]


def test_the_header_holds_the_fields_of_its_one_model_in_order(tmp_path: Path) -> None:
    from nicol.app.study.spec import RESERVED_HEADER_FIELDS
    from nicol.app.study_log import HEADER_FIELDS, RECORD_FIELDS, StudyTrial

    trial = StudyTrial("gaze", "study.yaml", "ab" * 32, "fixed", 2, 4)
    log = tmp_path / "run.jsonl"
    with ScenarioRun(_write(tmp_path, SHORT), log_path=log, trial=trial, log_fields={"site": "Hamburg"}) as run:
        run.run()
    header = read_log(log)[0]
    assert list(header) == [*HEADER_FIELDS, "site"]
    assert header["study"] == {"name": "gaze", "file": "study.yaml", "sha256": "ab" * 32, "design": "fixed"} | {
        "trial": 2,
        "trials": 4,
    }
    assert set(HEADER_FIELDS) | set(RECORD_FIELDS) == RESERVED_HEADER_FIELDS
    plain = tmp_path / "plain.jsonl"
    with ScenarioRun(_write(tmp_path, SHORT), log_path=plain) as run:
        run.run()
    assert list(read_log(plain)[0]) == [name for name in HEADER_FIELDS if name != "study"]
