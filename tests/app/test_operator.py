"""The one table of operator actions: each action's argument, check and effect in `OPERATOR_ACTIONS`, and one entry
(`apply_operator`) that the console's queue, the test API and a replay all go through."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from py_trees.common import Status

from nicol.app import operator
from nicol.app.console.bridge import ConsoleBridge
from nicol.app.operator import OPERATOR_ACTIONS, OperatorAction, OperatorRequest, OperatorView, parse_request
from nicol.app.replay import OperatorFeeder
from nicol.app.runner import ScenarioRun
from nicol.behaviors.operator_nodes import OperatorError
from nicol.hardware.sim.config import CameraConfig, CamerasConfig

SCENARIO = """\
scenario: operator table
tick_rate_hz: 20
tree:
  sequence:
    - name: hold on
      wait: 5.0
    - note: went on
"""
ARGUMENTS = {"node": "hold on", "text": "Hello.", "expression": "happiness", "target": [0.5, -0.3], "option": "yes"}


@pytest.fixture
def run(tmp_path: Path) -> Iterator[ScenarioRun]:
    path = tmp_path / "scenario.yaml"
    path.write_text(SCENARIO, encoding="utf-8")
    small = CameraConfig(width_px=64, height_px=48, horizontal_fov_rad=1.0)
    cameras = CamerasConfig(left_eye=small, right_eye=small, overview=small)
    with ScenarioRun(path, output_dir=tmp_path / "out", cameras=cameras) as started:
        started.tick()
        yield started


@pytest.mark.parametrize("name", list(OPERATOR_ACTIONS))
def test_each_action_takes_the_argument_its_entry_names(name: str) -> None:
    argument = OPERATOR_ACTIONS[name].argument
    if argument is None:
        assert parse_request({"action": name}) == OperatorRequest(name)
        return
    with pytest.raises(OperatorError, match=f"{name} needs '{argument}'"):
        parse_request({"action": name})
    parsed = parse_request({"action": name, argument: ARGUMENTS[argument]})
    assert parsed.as_fields() == {"action": name, argument: ARGUMENTS[argument]}


def test_every_action_is_checked_by_its_own_entry_before_it_is_applied(run: ScenarioRun) -> None:
    """An entry's check refuses for the run, its effect never runs, and the refusal is recorded."""
    effects: list[str] = []

    def refuse(request: OperatorRequest, view: OperatorView) -> None:
        raise OperatorError(f"{request.action} refused by its check")

    def effect(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
        effects.append(request.action)
        return "changed"

    for name in OPERATOR_ACTIONS:
        argument = OPERATOR_ACTIONS[name].argument
        request: dict[str, Any] = {"action": name} | ({} if argument is None else {argument: ARGUMENTS[argument]})
        with pytest.MonkeyPatch.context() as patch:
            patch.setitem(OPERATOR_ACTIONS, name, OperatorAction(argument, refuse, effect))
            with pytest.raises(OperatorError, match=f"{name} refused by its check"):
                run.operator(request)
    assert effects == []
    refused = [event.fields["refused"] for event in run.events.of_kind("operator")]
    assert refused == [f"{name} refused by its check" for name in OPERATOR_ACTIONS]


def test_the_console_the_test_api_and_a_replay_apply_through_the_one_table(
    run: ScenarioRun, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[Any] = []

    def effect(run: ScenarioRun, request: OperatorRequest, view: OperatorView) -> str:
        seen.append(request.argument)
        return f"said {request.argument}"

    entry = OPERATOR_ACTIONS["say"]
    monkeypatch.setitem(OPERATOR_ACTIONS, "say", OperatorAction(entry.argument, entry.check, effect))
    assert run.operator({"action": "say", "text": "from the test API"})["changed"] == "said from the test API"
    bridge = ConsoleBridge(wall_clock=lambda: 0.0)
    bridge.attach(run)
    bridge.submit({"action": "say", "text": "from the console"})
    bridge.after_tick(run)
    OperatorFeeder([{"type": "operator", "action": "say", "text": "from a replay", "tick": 0}]).before_tick(run, 5)
    assert seen == ["from the test API", "from the console", "from a replay"]
    changed = [event.fields["changed"] for event in run.events.of_kind("operator")]
    assert changed == ["said from the test API", "said from the console", "said from a replay"]


def test_forcing_through_the_table_leaves_the_node_as_it_was_built(run: ScenarioRun) -> None:
    node = run.node("hold on")
    assert node.status is Status.RUNNING
    methods = dict(vars(type(node)))
    run.force("hold on", "skip")
    assert "update" not in vars(node) and dict(vars(type(node))) == methods
    run.tick()
    assert node.status is Status.SUCCESS and node.feedback_message == "skipped by the operator"


def test_an_action_before_the_run_started_is_refused_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "scenario.yaml"
    path.write_text(SCENARIO, encoding="utf-8")
    idle = ScenarioRun(path)
    assert operator.operator_view(idle).done
    with pytest.raises(OperatorError, match=r"^the run has ended$"):
        idle.pause()
