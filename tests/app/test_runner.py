"""The runner on the simulator: tick by tick, deterministic, recorded in a study log, stopped safely."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nicol.app.runner import ScenarioRun
from nicol.app.study_log import StudyFields, read_log

PERSON_STEPS = """\
scenario: person steps in
tick_rate_hz: 20
world:
  person:
    script:
      - {action: reach_handover, at_s: 0.2}
      - {action: withdraw, after_s: 0.3}
tree:
  sequence:
    - wait: 0.4
    - person_seen: {}
    - note: the person is there
    - wait: 2.0
"""


def _write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_run_ticks_on_the_sim_clock_and_records_human_events(tmp_path: Path) -> None:
    with ScenarioRun(_write(tmp_path, PERSON_STEPS)) as run:
        assert run.tick().name == "RUNNING" and run.ticks == 1
        assert run.sim_time_s == pytest.approx(0.05)
        summary = run.run()
    assert summary.status == "success" and summary.exit_code == 0
    assert summary.sim_time_s == pytest.approx(2.5, abs=0.06)
    kinds = [event.fields["event"] for event in run.human_events()]
    assert kinds[:2] == ["person_step", "person_step_done"] and "person_step" in kinds[2:]
    assert summary.human_events == len(kinds)


def test_the_same_seed_gives_the_same_run_event_for_event(tmp_path: Path) -> None:
    path = _write(tmp_path, PERSON_STEPS)

    def record(seed: int) -> list[tuple[str, float, str]]:
        with ScenarioRun(path, seed=seed) as run:
            run.run()
            return [(event.kind, event.sim_time_s, str(sorted(event.fields.items()))) for event in run.events.events]

    assert record(4) == record(4)


def test_the_study_log_has_a_header_every_event_and_a_summary(tmp_path: Path) -> None:
    log = tmp_path / "logs" / "run.jsonl"
    ticks = iter(np.arange(0.0, 1000.0, 0.001))
    study = StudyFields(participant="P07", session="2", condition="gaze-on")
    with ScenarioRun(
        _write(tmp_path, PERSON_STEPS), log_path=log, study=study, wall_clock=lambda: float(next(ticks))
    ) as run:
        run.run()
    records = read_log(log)
    header, *events, footer = records
    assert header["type"] == "header" and header["participant"] == "P07" and header["condition"] == "gaze-on"
    assert header["backend"] == "sim" and header["seed"] == 0 and len(header["scenario_sha256"]) == 64
    assert {"status", "human", "note"} <= {event["type"] for event in events}
    assert all("sim_time_s" in event and "wall_time_s" in event for event in events)
    assert footer["type"] == "summary" and footer["status"] == "success"


def test_a_run_past_its_time_limit_is_stopped(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: slow\nmax_sim_time_s: 0.5\ntree: {wait: 30}\n")
    with ScenarioRun(path) as run:
        summary = run.run()
    assert summary.status == "timeout" and summary.exit_code == 1 and "max_sim_time_s" in summary.reason
    assert summary.sim_time_s == pytest.approx(0.5, abs=0.06)


def test_an_e_stop_holds_the_arms_and_ends_the_run(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: long\ntree: {wait: 30}\n")
    with ScenarioRun(path) as run:
        arm = run.robot.arms["right"]
        handle = arm.move_to([1.2, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        run.tick()
        run.stop("e-stop pressed")
        held = arm.read_positions()
        for _ in range(10):
            run.robot.clock.advance(0.05)
        assert handle.status.value == "cancelled"
        assert np.allclose(arm.read_positions(), held, atol=2e-3)
        assert run.summary().status == "stopped" and run.tick().name == "FAILURE"


def test_a_failing_tree_says_which_node_failed(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: f\ntree:\n  sequence: [{wait: 0.1}, {fail: the cup is gone}]\n")
    with ScenarioRun(path) as run:
        summary = run.run()
    assert summary.status == "failure" and summary.reason == "fail 'the cup is gone': the cup is gone"


def test_ctrl_c_stops_the_arms_at_once_and_ends_with_a_message(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: long\ntree: {wait: 30}\n")

    def press_ctrl_c(run: ScenarioRun) -> None:
        if run.ticks == 3:
            raise KeyboardInterrupt

    with ScenarioRun(path) as run:
        handle = run.robot.arms["left"].move_to([-1.2, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
        summary = run.run(on_tick=press_ctrl_c)
    assert summary.status == "stopped" and summary.reason == "stopped by Ctrl-C" and summary.ticks == 3
    assert handle.status.value == "cancelled"


def test_a_set_up_that_fails_leaves_the_robot_disconnected(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import py_trees

    from nicol.hardware.sim.robot import SimRobot

    disconnected: list[bool] = []
    real_disconnect = SimRobot.disconnect

    def recording_disconnect(robot: SimRobot) -> None:
        disconnected.append(True)
        real_disconnect(robot)

    def broken_setup(tree: object, **kwargs: object) -> None:
        raise RuntimeError("a node could not load its model")

    monkeypatch.setattr(SimRobot, "disconnect", recording_disconnect)
    monkeypatch.setattr(py_trees.trees.BehaviourTree, "setup", broken_setup)
    log = tmp_path / "run.jsonl"
    with pytest.raises(RuntimeError, match="could not load"):
        ScenarioRun(_write(tmp_path, PERSON_STEPS), log_path=log).start()
    assert disconnected == [True]


def test_an_unwritable_study_log_is_refused_before_the_robot_starts(tmp_path: Path) -> None:
    from nicol.hardware.errors import ConfigError

    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ConfigError, match="cannot write the study log"):
        ScenarioRun(_write(tmp_path, PERSON_STEPS), log_path=blocker / "run.jsonl").start()
