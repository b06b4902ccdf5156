"""The skill contract: polling, finishing, cancelling, and the inline executor's determinism."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from nicol.hardware.commands import CommandHandle
from nicol.skills.action import (
    CommandAction,
    FinishedAction,
    InlineExecutor,
    SkillAction,
    SkillStatus,
    WorkerAction,
)


class CountDown(SkillAction[int]):
    def __init__(self, ticks: int) -> None:
        super().__init__("count down")
        self.left = ticks
        self.stopped = False

    def _step(self) -> None:
        self.left -= 1
        if self.left == 0:
            self._succeed(42)

    def _on_cancel(self) -> None:
        self.stopped = True


def test_an_action_runs_until_its_step_finishes_it_and_then_stays_finished() -> None:
    action = CountDown(3)
    statuses = [action.poll() for _ in range(5)]
    assert statuses == [SkillStatus.RUNNING, SkillStatus.RUNNING] + [SkillStatus.SUCCEEDED] * 3
    assert action.value == 42 and action.left == 0


def test_cancel_stops_the_hardware_once_and_keeps_the_reason() -> None:
    action = CountDown(3)
    action.cancel("person left")
    action.cancel("again")
    assert action.stopped and action.status is SkillStatus.CANCELLED and action.reason == "person left"
    assert action.poll() is SkillStatus.CANCELLED and action.left == 3


def test_a_command_action_mirrors_its_handle_and_cancels_it() -> None:
    handle: CommandHandle[str] = CommandHandle("move", "sent")
    action: CommandAction[str] = CommandAction("move arm", handle, value="at goal")
    handle.set_progress(0.5)
    assert action.poll() is SkillStatus.RUNNING and action.progress == 0.5
    handle.fail("joint 3 overload")
    assert action.poll() is SkillStatus.FAILED and action.reason == "joint 3 overload" and action.value is None
    other: CommandHandle[str] = CommandHandle("move", "sent")
    CommandAction[str]("move arm", other).cancel("tree interrupted")
    assert other.reason == "tree interrupted"


def test_finished_actions_are_done_from_the_start() -> None:
    assert FinishedAction("face", value=1).result.value == 1
    refused: FinishedAction[None] = FinishedAction("reach", failure="under the table")
    assert refused.status is SkillStatus.FAILED and refused.reason == "under the table"


def test_inline_work_finishes_at_once_and_errors_become_failures() -> None:
    assert WorkerAction("sum", InlineExecutor(), lambda: 1 + 2).value == 3

    def broken() -> int:
        raise ValueError("no solution within 1.0 s")

    failed = WorkerAction("solve", InlineExecutor(), broken)
    assert failed.status is SkillStatus.FAILED and failed.reason == "no solution within 1.0 s"


def test_pooled_work_is_polled_until_it_arrives() -> None:
    with ThreadPoolExecutor(max_workers=1) as pool:
        action = WorkerAction("sum", pool, lambda: sum(range(10)))
        pool.shutdown(wait=True)
        assert action.poll() is SkillStatus.SUCCEEDED and action.value == 45
