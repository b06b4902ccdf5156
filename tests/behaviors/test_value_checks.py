"""Starting values and the values a `set` writes, checked against every node that reads them before anything
moves: a value a reader cannot take is refused at the value's own line, naming the reader and what it takes."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from nicol.behaviors.scenario import load_scenario, override_problems
from nicol.config.loader import ConfigFileError

Write = Callable[..., Path]

HANDOVER_WITH_A_TIMEOUT = """\
scenario: timed handover
blackboard:
  take_timeout_s: 15 s
tree:
  selector:
    - timeout: {duration_s: $take_timeout_s, child: {wait: 5}}
    - sequence: [{say: "Never mind, I will put it back."}, {fail: put back}]
"""


def _errors(path: Path) -> list[str]:
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path)
    return [str(issue) for issue in caught.value.issues]


def test_a_starting_value_the_reader_cannot_take_is_refused_at_its_line(write: Write) -> None:
    path = write(HANDOVER_WITH_A_TIMEOUT)
    assert _errors(path) == [
        f"{path}:3:19: blackboard.take_timeout_s: '15 s' is used as timeout.duration_s (line 6), "
        "which takes a number > 0 [s]"
    ]
    load_scenario(write(HANDOVER_WITH_A_TIMEOUT.replace("15 s", "15")))


def test_every_reader_is_checked_not_only_the_first(write: Write) -> None:
    text = "scenario: s\nblackboard: {h: 0.5}\ntree:\n  sequence: [{wait: $h}, {lift: {arm: right, height_m: $h}}]\n"
    (error,) = _errors(write(text))
    assert error.endswith("blackboard.h: 0.5 is used as lift.height_m (line 4), which takes a height 0..0.4 m"), error


NAMED = (
    "scenario: s\nblackboard: {{a: {arm}, o: {object}}}\ntree:\n  sequence:\n    - release: $a\n"
    "    - holding: {{arm: right, object: $o}}\n"
    "world: {{objects: [{{name: cup, shape: cylinder, position_xy_m: [0.5, 0.0], radius_m: 0.03, height_m: 0.1}}]}}\n"
)


@pytest.mark.parametrize(
    ("arm", "thing", "expected"),
    [
        (
            "lft",
            "cup",
            "blackboard.a: 'lft' is used as release.arm (line 5), which takes right or left; did you mean 'left'?",
        ),
        ("[1, 2]", "cup", "blackboard.a: [1, 2] is used as release.arm (line 5), which takes right or left"),
        (
            "right",
            "cupp",
            "blackboard.o: 'cupp' is used as holding.object (line 6), which names an object of the world; "
            "did you mean 'cup'? (world.objects: cup)",
        ),
    ],
)
def test_names_are_checked_with_the_nearest_one(write: Write, arm: str, thing: str, expected: str) -> None:
    (error,) = _errors(write(NAMED.format(arm=arm, object=thing)))
    assert error.endswith(expected), error
    load_scenario(write(NAMED.format(arm="left", object="cup")))


def test_a_key_written_before_it_is_read_is_checked_against_what_was_written(write: Write) -> None:
    """A `set` of a literal is known: checked at its value. A skill's output is not: left to the node reading it."""
    template = (
        "scenario: s\nblackboard: {{d: soon}}\ntree:\n  sequence:\n"
        "    - set: {{key: d, value: {written}}}\n    - wait: $d\n"
    )
    load_scenario(write(template.format(written="0.5")))  # the starting value is never read
    (error,) = _errors(write(template.format(written='"2 s"')))
    assert error.endswith(
        "5:21: tree.sequence[0].set.value: written to d: '2 s' is used as wait.duration_s (line 6), "
        "which takes a number >= 0 [s]"
    ), error
    located = (
        "scenario: s\nblackboard: {p: somewhere}\ntree:\n  sequence:\n"
        "    - locate: {object: grasp_object, output: p}\n    - look_at: $p\n"
    )
    load_scenario(write(located))


def test_a_value_passed_to_a_subtree_with_set_is_checked_where_the_subtree_reads_it(write: Write) -> None:
    write("subtrees:\n  wait_a_while:\n    timeout: {duration_s: $patience_s, child: {wait: 9}}\n", "lib.yaml")
    text = (
        "scenario: s\ninclude: [lib.yaml]\nblackboard: {patience_s: 1}\ntree:\n  sequence:\n"
        "    - set: {key: patience_s, value: long}\n    - subtree: wait_a_while\n"
    )
    (error,) = _errors(write(text))
    assert "tree.sequence[0].set.value: written to patience_s: 'long' is used as timeout.duration_s" in error
    assert error.endswith("lib.yaml:3), which takes a number > 0 [s]"), error
    load_scenario(write(text.replace("value: long", "value: 4")))


def test_a_key_that_may_be_left_empty_takes_null(write: Write) -> None:
    load_scenario(write("scenario: s\nblackboard: {p: null}\ntree:\n  locate: {object: grasp_object, pipeline: $p}\n"))


def test_overrides_are_checked_like_starting_values_with_the_nearest_key(write: Write) -> None:
    scenario = load_scenario(write(HANDOVER_WITH_A_TIMEOUT.replace("15 s", "15")))
    problems = override_problems(scenario, {"take_timeout_s": "15 s", "take_timeot_s": 3}, shown_from=None)
    messages = {problem.key: problem.message for problem in problems}
    assert messages["take_timeot_s"] == (
        "timed handover has no blackboard key 'take_timeot_s' (its keys: take_timeout_s); "
        "did you mean 'take_timeout_s'?"
    )
    assert messages["take_timeout_s"] == (
        f"'15 s' is used as timeout.duration_s ({scenario.path}:6), which takes a number > 0 [s]"
    )
    assert override_problems(scenario, {"take_timeout_s": 20.5}, shown_from=None) == []
