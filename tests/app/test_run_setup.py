"""The parts a run drives exist whole once its set-up succeeded (`run.live`), and not at all before or after a
set-up that failed; asking for one then is one clear line, never an AttributeError."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from nicol.app.run_setup import LiveRun
from nicol.app.run_status import RunStatus
from nicol.app.runner import ScenarioRun
from nicol.app.study_log import read_log
from nicol.config.errors import NicolError

SHORT = "scenario: short\ntree:\n  sequence:\n    - name: first\n      wait: 0.1\n    - note: done\n"


def _write(tmp_path: Path) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(SHORT, encoding="utf-8")
    return path


@pytest.mark.parametrize("part", ["blackboard", "skills", "tree", "root", "node_table", "robot"])
def test_before_start_there_are_no_live_parts_and_asking_says_so(tmp_path: Path, part: str) -> None:
    run = ScenarioRun(_write(tmp_path))
    assert run.live is None
    with pytest.raises(NicolError, match=r"^the run has not started: call start\(\)"):
        value = getattr(run, part)
        value() if callable(value) else None


def test_after_a_set_up_that_failed_there_are_no_live_parts(
    tmp_path: Path, failing_tree_setup: Callable[[Exception], None]
) -> None:
    failing_tree_setup(NicolError("node 'locate': cannot load the vision model"))
    log = tmp_path / "log.jsonl"
    run = ScenarioRun(_write(tmp_path), log_path=log)
    with pytest.raises(NicolError, match="vision model"):
        run.start()
    assert run.live is None and not run.connected
    with pytest.raises(NicolError, match="has not started"):
        run.blackboard  # noqa: B018 (the property is what is tested)
    assert run.summary().status is RunStatus.SETUP_FAILED
    ended = [record for record in read_log(log) if record["type"] == "status"]
    assert [(record["node"], record["status"]) for record in ended] == [("sequence", "setup_failed")]


def test_once_set_up_the_live_parts_are_one_object_and_stay_readable_after_the_run(tmp_path: Path) -> None:
    with ScenarioRun(_write(tmp_path)) as run:
        live = run.live
        assert isinstance(live, LiveRun)
        assert (run.blackboard, run.skills, run.tree, run.root) == (live.blackboard, live.skills, live.tree, live.root)
        assert live.robot is run.robot and live.context.blackboard is live.blackboard
        assert [(row.id, row.node.name, row.depth) for row in run.node_table()] == [
            ("n0", "sequence", 0),
            ("n1", "first", 1),
            ("n2", "note 'done'", 1),
        ]
        summary = run.run()
    assert summary.status == "success" and run.live is live and run.root.status.name == "SUCCESS"
    assert json.loads(json.dumps(summary.as_dict()))["status"] == "success"
