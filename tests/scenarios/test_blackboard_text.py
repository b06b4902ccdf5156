"""On the simulator: NICOL says blackboard values inside its sentences, and a `$key` holding the wrong thing ends
the run with one line, after the checks refused every mistake that could be seen before it."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.runner import ScenarioRun
from nicol.config.loader import ConfigFileError


def _said(run: ScenarioRun) -> list[str]:
    return [str(cue.fields["text"]) for cue in run.cues("utterance")]


def test_say_fills_in_the_round(tmp_path: Path) -> None:
    path = tmp_path / "rounds.yaml"
    path.write_text(
        "scenario: rounds\nblackboard: {round: 1, rounds: 2}\ntree:\n"
        "  repeat:\n    times: $rounds\n    child:\n      sequence:\n"
        '        - say: "Round ${round} of ${rounds}."\n        - add: {key: round}\n'
    )
    with ScenarioRun(path) as run:
        summary = run.run()
    assert summary.status == "success", summary.reason
    assert _said(run) == ["Round 1 of 2.", "Round 2 of 2."]


def test_a_gaze_key_that_is_not_a_point_fails_the_run_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "gaze.yaml"
    path.write_text("scenario: gaze\nblackboard: {p: person_face}\ntree:\n  sequence:\n    - look_at: $p\n")
    with ScenarioRun(path, blackboard={"p": "somewhere"}) as run:  # a caller's override: the run checks it
        summary = run.run()
    assert summary.status == "failure" and summary.exit_code == 1
    assert "target is $p, which holds 'somewhere': unknown gaze target" in summary.reason
    assert "\n" not in summary.reason and "Traceback" not in summary.reason
    path.write_text("scenario: gaze\nblackboard: {p: somewhere}\ntree:\n  sequence:\n    - look_at: $p\n")
    with pytest.raises(ConfigFileError, match=r"gaze.yaml:2:17: blackboard.p: 'somewhere' is used as look_at.target"):
        ScenarioRun(path)  # the same value as the file's own is refused before the run


def test_a_wait_that_is_not_a_number_never_starts_the_robot(tmp_path: Path) -> None:
    path = tmp_path / "wait.yaml"
    path.write_text('scenario: wait\ntree:\n  sequence:\n    - say: Hello\n    - wait: {duration_s: "long"}\n')
    with pytest.raises(ConfigFileError) as caught:
        ScenarioRun(path)
    assert str(caught.value).endswith(
        "wait.yaml:5:14: tree.sequence[1].wait.duration_s: expected a number >= 0 [s] or `$key`, got 'long'"
    )
