"""Replay's pieces: reading a log, comparing decisions, refusing what it must; the shipped study's replays run
end to end in tests/app/study/test_commands.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.app.replay import FEEDERS, first_divergence, replay_log, steps_of
from nicol.app.study_log import read_records
from nicol.config.errors import ConfigError

SCENARIO = """\
scenario: short
tick_rate_hz: 20
world:
  person:
    script:
      - {action: reach_handover, at_s: 0.2}
tree:
  sequence:
    - wait: 0.3
    - person_seen: {}
    - note: seen
"""


def _records(*records: dict[str, object]) -> list[dict[str, object]]:
    return [{"type": "header", "backend": "sim"}, *records]


def test_steps_leave_out_the_clocks_and_compare_the_decisions_with_their_ticks() -> None:
    logged = steps_of(
        _records(
            {
                "type": "status",
                "tick": 3,
                "sim_time_s": 0.15,
                "wall_time_s": 9.0,
                "node": "a",
                "status": "SUCCESS",
                "message": "x",
            }
        ),
        with_ticks=True,
    )
    now = steps_of(
        _records(
            {
                "type": "status",
                "tick": 3,
                "sim_time_s": 0.15,
                "wall_time_s": 1.0,
                "node": "a",
                "status": "SUCCESS",
                "message": "y",
            }
        ),
        with_ticks=True,
    )
    assert first_divergence(logged, now) is None
    later = steps_of(_records({"type": "status", "tick": 4, "node": "a", "status": "SUCCESS"}), with_ticks=True)
    found = first_divergence(logged, later)
    assert found is not None and found.tick == 3 and found.node == "a"
    assert "logged a: status" in str(found) and "at tick 4" in str(found)
    assert first_divergence(logged, []) is not None and "nothing (the run ended)" in str(first_divergence(logged, []))
    unticked = steps_of(_records({"type": "status", "tick": 9, "node": "a", "status": "SUCCESS"}), with_ticks=False)
    assert (
        first_divergence(
            steps_of(_records({"type": "status", "tick": 3, "node": "a", "status": "SUCCESS"}), with_ticks=False),
            unticked,
        )
        is None
    )


def test_the_feeders_are_a_table_keyed_by_the_log_record_kind() -> None:
    assert set(FEEDERS) >= {"perception", "human"}


def test_a_log_that_is_not_one_is_refused_naming_the_line(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    log.write_text('{"type": "header"}\nnot json\n{"type": "summary"}\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"log.jsonl:2: not a JSON object"):
        read_records(log)
    log.write_text('{"type": "status"}\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="not a study log"):
        read_records(log)
    log.write_text('{"type": "header"}\n{"type": "status"}\n{"type": "sta', encoding="utf-8")
    assert len(read_records(log)) == 2  # a run cut off mid-line: the lines before it stand


def _logged_run(tmp_path: Path) -> Path:
    scenario = tmp_path / "short.yaml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    log = tmp_path / "log.jsonl"
    assert main(["run", str(scenario), "--log", str(log), "--out-dir", str(tmp_path / "out")]) == 0
    return log


def test_a_short_run_replays_identical_and_never_on_the_real_robot(tmp_path: Path) -> None:
    log = _logged_run(tmp_path)
    result = replay_log(log)
    assert result.identical and result.compared > 5 and result.status == "success"
    with pytest.raises(ConfigError, match="never drives the real robot"):
        replay_log(log, backend="real")


def test_a_missing_scenario_file_is_one_line_naming_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = _logged_run(tmp_path)
    (tmp_path / "short.yaml").unlink()
    capsys.readouterr()
    assert main(["replay", str(log)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scenario" in err


def test_a_missing_person_event_shows_as_the_first_divergence(tmp_path: Path) -> None:
    log = _logged_run(tmp_path)
    records = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    dropped = next(index for index, record in enumerate(records) if record["type"] == "human")
    tick = records[dropped]["tick"]
    del records[dropped]
    log.write_text("".join(json.dumps(record) + "\n" for record in records), encoding="utf-8")
    result = replay_log(log)
    assert not result.identical and result.divergence is not None and result.divergence.tick == tick


DECISION = """\
scenario: decide
tick_rate_hz: 20
tree:
  sequence:
    - wait: 0.2
    - name: ready?
      ask_operator: {question: "Ready?", options: ["yes", "no"], output: ready, timeout_s: 5, default: "no"}
    - selector:
        - sequence:
            - check: {value: $ready, op: "==", against: "yes"}
            - note: went on
        - fail: not ready
"""


def _operated_run(tmp_path: Path) -> Path:
    """A run whose decision the operator answers `yes`, after a pause, a refused action and a free text."""
    from nicol.app.runner import ScenarioRun
    from nicol.behaviors.operator_nodes import OperatorError

    scenario = tmp_path / "decide.yaml"
    scenario.write_text(DECISION, encoding="utf-8")
    log = tmp_path / "log.jsonl"
    with ScenarioRun(scenario, log_path=log, output_dir=tmp_path / "out") as run:
        run.tick_until(lambda r: r.operator_view().decision_options is not None)
        run.pause()
        with pytest.raises(OperatorError):
            run.choose("maybe")
        run.operator({"action": "say", "text": "One moment."})
        run.resume()
        run.tick()
        run.choose("yes")
        assert run.run().status == "success"
    return log


def test_the_operator_s_actions_are_done_again_at_their_ticks(tmp_path: Path) -> None:
    log = _operated_run(tmp_path)
    result = replay_log(log)
    assert result.identical, result.line()
    assert result.status == "success"  # without the logged `yes` the default `no` would fail the run


def test_a_changed_operator_answer_shows_as_the_first_divergence(tmp_path: Path) -> None:
    log = _operated_run(tmp_path)
    records = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    chosen = next(r for r in records if r["type"] == "operator" and r.get("action") == "choose" and "changed" in r)
    chosen["option"] = "no"
    log.write_text("".join(json.dumps(record) + "\n" for record in records), encoding="utf-8")
    result = replay_log(log)
    assert not result.identical and result.divergence is not None and result.divergence.tick == chosen["tick"]


def test_a_log_replays_from_another_folder_than_the_one_it_ran_in(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    lab = tmp_path / "lab"
    (lab / "scenarios").mkdir(parents=True)
    (lab / "scenarios" / "short.yaml").write_text(SCENARIO, encoding="utf-8")
    monkeypatch.chdir(lab)
    assert main(["run", "scenarios/../scenarios/short.yaml", "--log", "logs/log.jsonl", "--out-dir", "out"]) == 0
    header = read_records(lab / "logs" / "log.jsonl")[0]
    assert header["scenario_file"] == "scenarios/../scenarios/short.yaml"
    assert header["scenario_file_absolute"] == str((lab / "scenarios" / "short.yaml").resolve())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    capsys.readouterr()
    assert main(["replay", "../lab/logs/log.jsonl"]) == 0, capsys.readouterr().err
    assert "identical" in capsys.readouterr().out


def test_a_log_without_the_absolute_path_finds_its_scenario_from_the_log_s_folder_up(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lab = tmp_path / "lab"
    (lab / "scenarios").mkdir(parents=True)
    (lab / "scenarios" / "short.yaml").write_text(SCENARIO, encoding="utf-8")
    monkeypatch.chdir(lab)
    log = lab / "logs" / "P01" / "log.jsonl"
    assert main(["run", "scenarios/short.yaml", "--log", str(log), "--out-dir", "out"]) == 0
    records = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    del records[0]["scenario_file_absolute"]  # as a log written before the header held it
    log.write_text("".join(json.dumps(record) + "\n" for record in records), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    result = replay_log(log)
    assert result.identical, result.line()
    assert result.scenario.resolve() == (lab / "scenarios" / "short.yaml").resolve()


def test_the_summary_says_what_it_compared_and_what_it_fed_back(tmp_path: Path) -> None:
    log = _operated_run(tmp_path)
    line = replay_log(log).line()
    assert " records compared over " in line and "decisions" not in line
    assert line.endswith("success; 2 operator actions fed back)"), line  # the choice and the free text
