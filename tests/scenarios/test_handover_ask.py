"""The shipped handover with a decision point: the operator's answer picks the branch, tick by tick."""

from __future__ import annotations

from pathlib import Path

import pytest
from py_trees.common import Status

from nicol.app.runner import ScenarioRun

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "handover_ask.yaml"


def _asking(run: ScenarioRun) -> bool:
    return run.node("does the person want it?").status is Status.RUNNING


def test_no_ends_kindly_without_moving_an_arm(tmp_path: Path) -> None:
    with ScenarioRun(SCENARIO, output_dir=tmp_path) as run:
        assert run.tick_until(_asking)
        run.choose("no")
        summary = run.run()
        assert summary.status == "success"
        assert [cue.fields["text"] for cue in run.cues("utterance")][-1] == "Alright, I will leave it on the table."
        assert not run.cues("motion")


def test_yes_goes_on_to_the_handover(tmp_path: Path) -> None:
    with ScenarioRun(SCENARIO, output_dir=tmp_path) as run:
        assert run.tick_until(_asking)
        asked_s = run.sim_time_s
        run.choose("yes")
        assert run.tick_until(lambda r: r.node("say 'Here it comes.'").status is Status.RUNNING, max_ticks=5)
        assert run.blackboard.get("wants_cup") == "yes"
        assert run.sim_time_s == pytest.approx(asked_s + run.period_s)  # taken at the very next tick
