"""`nicol-app check | show | schema | nodes` and the malformed-file set: each mistake, its line, exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
from ruamel.yaml import YAML

from nicol.app.cli import main
from nicol.behaviors.reference import node_reference
from nicol.behaviors.registry import default_registry

TESTS = Path(__file__).resolve().parents[1]
MALFORMED = sorted((TESTS / "scenarios" / "malformed").glob("*.yaml"))
SCENARIOS = sorted((TESTS.parent / "scenarios").glob("*.yaml"))


def _expected(path: Path) -> str:
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: LINE:COL: message'"
    return first.removeprefix("# expect: ")


@pytest.mark.parametrize("path", MALFORMED, ids=[path.stem for path in MALFORMED])
def test_each_malformed_file_is_refused_at_its_line(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    expected = f"{path.name}:{_expected(path)}"
    assert any(expected in " ".join(line.split()) for line in err.splitlines()), err


def test_the_malformed_set_covers_the_mistakes_users_make() -> None:
    assert len(MALFORMED) >= 12


def test_a_valid_file_checks_clean(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("scenario: ok\ntree:\n  sequence: [{wait: 0.1}, {note: hi}]\n")
    assert main(["check", str(path)]) == 0
    assert "ok (3 nodes, backend sim)" in capsys.readouterr().out


MISHEARD = """scenario: misheard
world:
  person:
    script:
      - {action: reach_handover, robot_says: please take it}
tree:
  say: Here you are, please take the cup.
"""


def test_check_warns_of_a_phrase_the_tree_never_says_and_strict_refuses_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "misheard.yaml"
    path.write_text(MISHEARD)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert (
        f"warning: {path}:5:34: world.person.script[0].robot_says: 'please take it' matches nothing the tree says "
        "(it says: 'Here you are, please take the cup.'); only an operator's `say` could; "
        "did you mean 'please take the cup'?"
    ) in out
    assert f"{path}: ok (1 nodes, backend sim, 1 warning)" in out
    assert main(["check", str(path), "--strict"]) == 2
    assert f"{path}: refused: 1 warning and --strict" in capsys.readouterr().err
    path.write_text(MISHEARD.replace("robot_says: please take it", "robot_says: Take the cup!"))
    assert main(["check", str(path), "--strict"]) == 0
    assert "warning" not in capsys.readouterr().out


def test_run_shows_the_warnings_before_it_starts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "misheard.yaml"
    path.write_text(MISHEARD.replace("tree:\n  say:", "max_sim_time_s: 30\ntree:\n  say:"))
    assert main(["run", str(path), "--out-dir", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert out.index("'please take it' matches nothing the tree says") < out.index("running misheard")


def test_show_draws_without_a_robot(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("scenario: ok\ntree:\n  sequence: [{wait: 0.1}, {note: hi}]\n")
    for suffix in (".txt", ".dot", ".svg", ".png"):
        out = tmp_path / f"tree{suffix}"
        assert main(["show", str(path), "--out", str(out)]) == 0
        assert out.stat().st_size > 0
    assert "note 'hi'" in (tmp_path / "tree.txt").read_text()
    assert (tmp_path / "tree.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["show", str(path), "--out", str(tmp_path / "tree.jpg")]) == 2


def test_the_schema_accepts_every_shipped_scenario_and_rejects_a_bad_node(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in SCENARIOS:
        validator.validate(YAML(typ="safe").load(path.read_text()))
    assert not validator.is_valid({"scenario": "s", "tree": {"wiat": 1}})
    assert validator.is_valid({"scenario": "s", "tree": {"sequence": [{"wait": 1}, {"note": "hi"}]}})


def test_nodes_documents_every_registered_node(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["nodes"]) == 0
    text = capsys.readouterr().out
    for name in default_registry().names():
        assert f"### `{name}`" in text
    assert "| `duration_s` |" in text


def test_run_shows_the_live_tree_and_the_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("scenario: shown\ntree:\n  sequence: [{wait: 0.1}, {note: hi}]\n")
    assert main(["run", str(path), "--show", "--out-dir", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "sequence: running" in out and "wait 0.1: success" in out and "shown: success" in out
    failing = tmp_path / "fails.yaml"
    failing.write_text("scenario: fails\ntree: {fail: on purpose}\n")
    assert main(["run", str(failing), "--out-dir", str(tmp_path / "out")]) == 1


def test_the_node_reference_in_docs_is_up_to_date() -> None:
    shipped = (TESTS.parent / "docs" / "nodes.md").read_text(encoding="utf-8")
    assert shipped == node_reference(default_registry()) + "\n", "regenerate: nicol-app nodes --out docs/nodes.md"


def test_the_real_backend_needs_a_robot_configuration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("scenario: ok\ntree: {wait: 0.1}\n")
    assert main(["run", str(path), "--backend", "real"]) == 2
    err = capsys.readouterr().err
    assert "--robot-config" in err and "Traceback" not in err


def test_a_node_the_emulated_backend_lacks_is_refused_before_anything_moves(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "knows.yaml"
    path.write_text("scenario: knows\ntree: {on_table: grasp_object}\n")
    assert main(["check", str(path), "--backend", "emulated"]) == 2
    assert "node 'on_table' needs object_tracking, which the emulated backend lacks" in capsys.readouterr().err
    assert main(["check", str(path), "--backend", "nowhere"]) == 2


def test_the_emulated_backend_sees_so_a_scenario_that_looks_loads(capsys: pytest.CaptureFixture[str]) -> None:
    """The eyes are the simulator's, through the real camera driver: `locate` and `pick_up` load on it."""
    tidy_up = Path(__file__).resolve().parents[2] / "scenarios" / "tidy_up.yaml"
    assert main(["check", str(tidy_up), "--backend", "emulated"]) == 0
    assert "backend emulated" in capsys.readouterr().out


def test_run_shows_incidents_and_the_failed_node(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.app.runner import ScenarioRun
    from nicol.hardware.interfaces import RobotEvent

    tick = ScenarioRun.tick

    def tick_and_knock_the_mug_off(run: ScenarioRun) -> object:
        if run.ticks == 1:
            run.robot.publish(RobotEvent(run.sim_time_s, "bus_error", "[/dev/ttyUSB0]", "[bold]servo 3[/x]"))
            for number in range(12):
                run.robot.publish(RobotEvent(run.sim_time_s, "off_table", f"mug_{number}", "fell off the edge"))
        return tick(run)

    monkeypatch.setattr(ScenarioRun, "tick", tick_and_knock_the_mug_off)
    path = tmp_path / "fails.yaml"
    path.write_text(
        "scenario: fails\ntree:\n  sequence:\n    - wait: 0.2\n    - name: put it down\n      fail: no free spot\n"
    )
    assert main(["run", str(path), "--out-dir", str(tmp_path / "out")]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "failed node │ put it down" in out and "put it down: no free spot" in out
    assert "t = 0.05 s bus_error [/dev/ttyUSB0]: [bold]servo 3[/x]" in out  # brackets never read as markup
    assert "t = 0.05 s off_table mug_0: fell off the edge" in out and "mug_8" in out and "mug_9" not in out
    assert "... and 3 more" in out


TIMED = """\
scenario: timed
blackboard:
  take_timeout_s: 15 s
tree:
  timeout: {duration_s: $take_timeout_s, child: {wait: 5}}
"""


def test_check_refuses_a_starting_value_its_reader_cannot_take(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "timed.yaml"
    path.write_text(TIMED, encoding="utf-8")
    assert main(["check", str(path)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    expected = "timed.yaml:3:19: blackboard.take_timeout_s: '15 s' is used as timeout.duration_s (line 5), which takes"
    assert expected in err and "a number > 0 [s]" in err, err


def test_check_on_a_study_file_names_study_check(capsys: pytest.CaptureFixture[str]) -> None:
    study = TESTS.parent / "studies" / "gaze_handover.yaml"
    assert main(["check", str(study)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert f"a study file, not a scenario: check it with `nicol-app study check {study}`" in err, err


@pytest.mark.parametrize("path", SCENARIOS, ids=[path.stem for path in SCENARIOS])
def test_every_shipped_scenario_checks_clean(path: Path) -> None:
    assert main(["check", str(path)]) == 0


@pytest.mark.parametrize(
    ("given", "expected"),
    [
        ("take_timeout_s=15 s", "--set take_timeout_s: '15 s' is used as timeout.duration_s ("),
        ("take_timeot_s=3", "timed has no blackboard key 'take_timeot_s' (its keys: take_timeout_s); did you mean"),
        ("take_timeout_s", "--set: expected KEY=VALUE, got 'take_timeout_s'"),
        ("take_timeout_s=[1, 2", "--set: take_timeout_s=[1, 2: not one YAML value"),
    ],
)
def test_run_set_is_checked_before_anything_moves(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], given: str, expected: str
) -> None:
    path = tmp_path / "timed.yaml"
    path.write_text(TIMED.replace("15 s", "0.2"), encoding="utf-8")
    assert main(["run", str(path), "--set", given, "--out-dir", str(tmp_path / "out")]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert expected in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_run_set_values_reach_the_run_and_its_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from nicol.app.study_log import read_log

    path = tmp_path / "waits.yaml"
    path.write_text("scenario: waits\nblackboard: {d: 0.1, word: hi}\ntree: {wait: $d}\n", encoding="utf-8")
    log = tmp_path / "run.jsonl"
    argv = ["run", str(path), "--set", "d=0.5", "--set", "word=hello there", "--log", str(log)]
    assert main([*argv, "--out-dir", str(tmp_path / "out"), "--condition", "slow"]) == 0
    records = read_log(log)
    assert records[0]["blackboard_overrides"] == {"d": 0.5, "word": "hello there"}
    assert records[0]["condition"] == "slow"
    assert records[-1]["sim_time_s"] == pytest.approx(0.5, abs=0.06)
