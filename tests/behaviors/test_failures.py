"""The node a failed tree is blamed on: the failure nobody recovered from, unless a node's values were refused
earlier in the same failure (a `$key` holding what it cannot take): that first error is named, not its symptom."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from py_trees.common import Status

from nicol.behaviors.failures import failure_cause, failure_chain

TreeFrom = Callable[..., Any]

# tree (blackboard t: 2 in the file, set to '15 s' before the first tick) -> the node blamed
TREES = [
    (  # the handover's shape: the take times out at once, the put-back branch fails later
        """\
selector:
  - name: take timeout
    timeout: {duration_s: $t, child: {wait: 5}}
  - name: put it back
    sequence: [{wait: 0.2}, {fail: the left hand closed on nothing}]
""",
        "take timeout",
    ),
    (  # a refused leaf deep in the first branch
        """\
selector:
  - sequence: [{succeed: }, {wait: $t}]
  - fail: fallback failed
""",
        "wait '$t'",
    ),
    (  # no refusal: the last fallback, as before
        """\
selector:
  - fail: first
  - fail: second
""",
        "fail 'second'",
    ),
    (  # two refusals: the first in order
        """\
selector:
  - name: first refused
    wait: $t
  - name: second refused
    timeout: {duration_s: $t, child: {wait: 5}}
  - fail: fallback failed
""",
        "first refused",
    ),
    (  # a refusal a selector recovered from, then a later failure: the later one
        """\
sequence:
  - selector: [{wait: $t}, {succeed: }]
  - fail: later
""",
        "fail 'later'",
    ),
    (  # a refused condition sends an `if` to its `else`, which fails
        """\
if:
  condition: {near: {a: [0, 0], b: [0, 0], within_m: $t}}
  then: {succeed: }
  else: {fail: else failed}
""",
        "near",
    ),
    (  # inside a parallel and a nested selector
        """\
parallel:
  children:
    - wait: 5
    - selector:
        - selector: [{fail: one}, {wait: $t}]
        - fail: fallback failed
""",
        "wait '$t'",
    ),
    (  # a retry whose child is refused each attempt
        """\
retry: {attempts: 2, child: {selector: [{wait: $t}, {fail: fallback failed}]}}
""",
        "wait '$t'",
    ),
]


@pytest.mark.parametrize(("tree", "blamed"), TREES, ids=lambda item: item.split("\n")[0][:30])
def test_the_first_refused_value_is_blamed_over_the_fallback_it_led_to(
    tree_from: TreeFrom, tree: str, blamed: str
) -> None:
    indented = "\n".join("  " + line for line in tree.splitlines())
    under_test = tree_from(f"scenario: s\nblackboard: {{t: 2}}\ntree:\n{indented}\n")
    under_test.blackboard.set("t", "15 s")  # a value the checks before the run could not see (a skill wrote it)
    status, _ = under_test.run()
    assert status is Status.FAILURE
    cause = failure_cause(under_test.root)
    assert cause.name == blamed, [node.name for node in failure_chain(under_test.root)]
    if blamed not in ("fail 'second'", "fail 'later'"):
        assert "which holds '15 s'" in cause.feedback_message


def test_with_good_values_the_fallback_that_failed_is_blamed(tree_from: TreeFrom) -> None:
    indented = "\n".join("  " + line for line in TREES[0][0].splitlines())
    under_test = tree_from(f"scenario: s\nblackboard: {{t: 0.3}}\ntree:\n{indented}\n")
    assert under_test.run()[0] is Status.FAILURE
    assert failure_cause(under_test.root).name == "fail 'the left hand closed on nothing'"
