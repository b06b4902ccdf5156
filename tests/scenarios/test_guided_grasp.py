"""The guided-grasp scenario tick by tick: rounds from the blackboard, a cup out of reach, and every shipped
scenario run to success."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.runner import ScenarioRun

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
GUIDED = SCENARIOS / "guided_grasp.yaml"


def _said(run: ScenarioRun) -> list[str]:
    return [str(cue.fields["text"]) for cue in run.cues("utterance")]


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda path: path.stem)
def test_every_shipped_scenario_runs_to_success_on_the_sim(path: Path) -> None:
    with ScenarioRun(path) as run:
        summary = run.run()
    assert summary.status == "success", summary.reason


@pytest.mark.parametrize("backend", ["sim", "emulated"])
def test_each_round_picks_up_the_cup_and_a_cup_out_of_reach_is_asked_closer(backend: str) -> None:
    """On the emulated robot too: the real drivers, the cup seen through the real camera driver in the sim's world."""
    with ScenarioRun(GUIDED, backend=backend) as run:
        summary = run.run()
        said = _said(run)
    assert summary.status == "success", summary.reason
    assert said.count("Please put the cup on the table in front of me.") == 2
    assert said.count("Got it, thank you!") == 2
    too_far = said.index("I cannot reach it there. Could you move it closer to me?")
    assert said.index("Got it, thank you!") < too_far < len(said) - 1
    expressions = [cue.fields["expression"] for cue in run.cues("expression")]
    assert "sadness" in expressions and expressions[-1] == "happiness"


def test_the_number_of_rounds_comes_from_the_blackboard() -> None:
    with ScenarioRun(GUIDED, blackboard={"rounds": 1}) as run:
        summary = run.run()
    assert summary.status == "success", summary.reason
    assert _said(run).count("Got it, thank you!") == 1
