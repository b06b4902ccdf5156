"""Batches of targets: input order, answers independent of the worker count, refusals carried, a started pool."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.lab.ik.benchmark import random_reachable_targets
from nicol.skills.ik.base import PAPER, STRICT, IKError, IKTarget
from nicol.skills.ik.batch import BatchJob, BatchSolver, solve_all, timed_batch


def test_answers_keep_the_order_and_do_not_depend_on_what_was_solved_before() -> None:
    targets = random_reachable_targets(4, np.random.default_rng(1))
    job = BatchJob("gaikpy", STRICT, 1.0, seed=3)
    answers = list(solve_all(job, targets))
    assert [answer.index for answer in answers] == [0, 1, 2, 3]
    [alone] = list(solve_all(job, targets[2:3]))  # index 0 there: a different generator, still reached
    assert all(answer.result is not None and answer.result.reached for answer in [*answers, alone])
    again = list(solve_all(job, targets))
    for first, second in zip(answers, again, strict=True):
        assert first.result is not None and second.result is not None
        np.testing.assert_array_equal(first.result.joints_rad, second.result.joints_rad)


def test_a_target_the_solver_refuses_is_an_answer_with_the_reason() -> None:
    answers = list(solve_all(BatchJob("trac-ik", PAPER, 0.1, 0), [IKTarget("right", (0.5, -0.3, 1.0))]))
    assert answers[0].result is None and "full poses only" in (answers[0].refused or "")


def test_closest_is_gaikpys_and_a_solver_solves_inside_its_block() -> None:
    with pytest.raises(IKError, match="closest"):
        BatchJob("kdl", STRICT, 1.0, 0, closest=True)
    batch = BatchSolver(BatchJob("gaikpy", STRICT, 1.0, 0))
    with pytest.raises(IKError, match="inside its `with` block"):
        list(batch.solve(random_reachable_targets(1, np.random.default_rng(0))))
    with pytest.raises(IKError):
        BatchSolver(BatchJob("gaikpy", STRICT, 1.0, 0), workers=0)


def test_timed_batch_counts_targets_per_second() -> None:
    targets = random_reachable_targets(3, np.random.default_rng(2))
    ticks = iter([10.0, 12.0])
    with BatchSolver(BatchJob("gaikpy", STRICT, 1.0, 0)) as batch:
        timing = timed_batch(batch, targets, clock=lambda: next(ticks))
    assert len(timing.answers) == 3 and timing.targets_per_s == pytest.approx(1.5)
