"""Study files are checked like scenarios: every mistake one line with file:line:col and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.app.study.spec import check_participant, load_study
from nicol.config.errors import ConfigError
from nicol.config.loader import ConfigFileError

SCENARIO = "scenario: tiny\nblackboard: {flag: true, rounds: 2}\ntree: {wait: 0.1}\n"
GOOD = """\
study: pilot
conditions:
  - name: flag-on
    scenario: tiny.yaml
    blackboard: {flag: true}
  - name: flag-off
    scenario: tiny.yaml
    blackboard: {flag: false}
    skills: {arm_speed_rad_s: 0.3}
design: latin_square
trials_per_participant: 2
log_fields: {site: Hamburg, experimenter: null}
"""


def _files(tmp_path: Path, study: str) -> Path:
    (tmp_path / "tiny.yaml").write_text(SCENARIO, encoding="utf-8")
    path = tmp_path / "study.yaml"
    path.write_text(study, encoding="utf-8")
    return path


def _error(tmp_path: Path, study: str) -> str:
    with pytest.raises(ConfigFileError) as caught:
        load_study(_files(tmp_path, study))
    return str(caught.value)


def test_a_good_study_loads_with_its_conditions_scenarios(tmp_path: Path) -> None:
    study = load_study(_files(tmp_path, GOOD))
    assert study.name == "pilot" and [c.name for c in study.conditions] == ["flag-on", "flag-off"]
    assert study.conditions[1].skills == {"arm_speed_rad_s": 0.3} and study.conditions[0].scenario.name == "tiny"
    assert study.log_fields({"experimenter": "AB"}) == {"site": "Hamburg", "experimenter": "AB"}
    with pytest.raises(ConfigError, match=r"experimenter.*--field experimenter=VALUE"):
        study.log_fields({})
    with pytest.raises(ConfigError, match="'room' is not a log field"):
        study.log_fields({"room": "3", "experimenter": "AB"})


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (("design: latin_square", "design: latin"), "study.yaml:10:1: design: "),
        (
            ("    scenario: tiny.yaml\n    blackboard: {flag: false}", "    scenario: gone.yaml\n    blackboard: {}"),
            "study.yaml:7:5: conditions[1].scenario: no scenario file 'gone.yaml'",
        ),
        (
            ("blackboard: {flag: false}", "blackboard: {flg: false}"),
            "study.yaml:8:18: conditions[1].blackboard.flg: tiny has no blackboard key 'flg' (its keys: flag, rounds)",
        ),
        (
            ("blackboard: {flag: false}", "blackboard: {flag: 'no'}"),
            "study.yaml:8:18: conditions[1].blackboard.flag: tiny holds a flag (true / false) in 'flag', not text",
        ),
        (("{arm_speed_rad_s: 0.3}", "{arm_speed_rad_s: -1}"), "study.yaml:9:14: conditions[1].skills.arm_speed_rad_s:"),
        (("{arm_speed_rad_s: 0.3}", "{arm_speed: 1}"), "conditions[1].skills.arm_speed: no skill setting 'arm_speed'"),
        (("name: flag-off", "name: ../up"), "study.yaml:6:5: conditions[1].name: "),
        (("name: flag-off", "name: flag-on"), "study.yaml:6:5: conditions[1].name: condition 'flag-on' is named twice"),
        (("log_fields: {site", "log_fields: {seed: 1, site"), "study.yaml:12:14: log_fields.seed: 'seed' cannot be"),
        (("trials_per_participant: 2", "trials_per_participant: 0"), "study.yaml:11:1: trials_per_participant:"),
        (("study: pilot", "study: a/b"), "study.yaml:1:1: study: "),
        (("design: latin_square", "desgn: latin_square"), "study.yaml:10:1: desgn: "),
    ],
)
def test_each_mistake_is_one_line_naming_file_line_column_and_field(
    tmp_path: Path, change: tuple[str, str], expected: str
) -> None:
    assert change[0] in GOOD
    message = _error(tmp_path, GOOD.replace(change[0], change[1]))
    assert expected in message.splitlines()[0], message


def test_a_scenario_with_a_mistake_is_reported_at_its_own_line(tmp_path: Path) -> None:
    path = _files(tmp_path, GOOD)
    (tmp_path / "tiny.yaml").write_text("scenario: tiny\nblackboard: {flag: true}\ntree: {wiat: 0.1}\n")
    with pytest.raises(ConfigFileError, match=r"tiny.yaml:3:\d+"):
        load_study(path)


def test_not_a_study_file_says_so(tmp_path: Path) -> None:
    assert "not a study file" in _error(tmp_path, "- a\n- b\n")


@pytest.mark.parametrize("participant", ["../P01", "P01/x", ".hidden", "", "P 01", "a" * 65, "P01\n"])
def test_a_participant_id_that_cannot_name_a_folder_is_refused(participant: str) -> None:
    with pytest.raises(ConfigError, match="--participant"):
        check_participant(participant)


def test_the_cli_refuses_a_bad_participant_with_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _files(tmp_path, GOOD)
    code = main(["study", "run", str(path), "--participant", "../P01", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "--participant" in err
    assert not (tmp_path / "out").exists()


TIMED = """\
scenario: timed
blackboard: {take_timeout_s: 15, silent: false}
tree:
  timeout: {duration_s: $take_timeout_s, child: {wait: 5}}
"""
TIMED_STUDY = """\
study: timing
conditions:
  - name: patient
    scenario: timed.yaml
    blackboard: {take_timeout_s: 30}
  - name: impatient
    scenario: timed.yaml
    blackboard: {take_timeout_s: 15 s}
trials_per_participant: 2
"""


def _timed(tmp_path: Path, study: str) -> Path:
    (tmp_path / "timed.yaml").write_text(TIMED, encoding="utf-8")
    path = tmp_path / "study.yaml"
    path.write_text(study, encoding="utf-8")
    return path


def test_a_condition_value_is_checked_against_every_node_reading_it(tmp_path: Path) -> None:
    with pytest.raises(ConfigFileError) as caught:
        load_study(_timed(tmp_path, TIMED_STUDY))
    (issue,) = caught.value.issues
    assert (issue.line, issue.field) == (8, "conditions[1].blackboard.take_timeout_s")
    assert issue.message == (
        f"'15 s' is used as timeout.duration_s ({tmp_path / 'timed.yaml'}:4), which takes a number > 0 [s]"
    )


def test_study_check_checks_each_condition_with_its_overrides(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _timed(tmp_path, TIMED_STUDY.replace("15 s", "5"))
    assert main(["study", "check", str(path)]) == 0
    out = capsys.readouterr().out
    assert (
        "patient: timed (2 nodes), take_timeout_s=30" in out and "impatient: timed (2 nodes), take_timeout_s=5" in out
    )
    shown = " ".join(out.split())
    assert f"{path}: ok (2 conditions, " in shown and "backend sim)" in shown
    assert main(["study", "check", str(_timed(tmp_path, TIMED_STUDY))]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "study.yaml:8:18: conditions[1].blackboard.take_timeout_s: '15 s' is used as timeout.duration_s" in err


def test_the_shipped_studies_check_clean() -> None:
    studies = sorted((Path(__file__).resolve().parents[3] / "studies").glob("*.yaml"))
    assert studies
    for study in studies:
        assert main(["study", "check", str(study)]) == 0, study
