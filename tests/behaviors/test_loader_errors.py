"""The loader's errors: everything knowable before a run is refused at its line, in every form a parameter takes
(shorthand, mapping, `$key`), with a suggestion for a near name; included files stay in the folder, are read once
and bounded, and a file that is no scenario is never echoed."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from nicol.app.cli import main
from nicol.behaviors.scenario import MAX_INCLUDED_FILES, load_scenario, vision_objects
from nicol.config.loader import ConfigFileError

Write = Callable[..., Path]
TreeOf = Callable[..., Any]
WORLD_WITH_A_CUP = (
    "world:\n  objects:\n"
    "    - {name: cup, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.03, height_m: 0.1}\n"
)


def _errors(path: Path, **options: Any) -> list[str]:
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path, **options)
    return [f"{issue.line}:{issue.column}: {issue.field}: {issue.message}" for issue in caught.value.issues]


def _tree(node: str) -> str:
    return f"scenario: s\ntree:\n  {node}\n"


# --- numbers: a number or a `$key`, never any other string -----------------------------------------------------


@pytest.mark.parametrize(
    ("node", "field"),
    [
        ("wait: long", "tree.wait.duration_s"),
        ('wait: {duration_s: "long"}', "tree.wait.duration_s"),
        ("timeout: {duration_s: soon, child: {succeed: }}", "tree.timeout.duration_s"),
        ("retry: {attempts: lots, child: {succeed: }}", "tree.retry.attempts"),
        ("repeat: {times: many, child: {succeed: }}", "tree.repeat.times"),
        ("add: {key: n, amount: one}", "tree.add.amount"),
        ("near: {a: [0, 0], b: [0, 0], within_m: close}", "tree.near.within_m"),
        ("lift: {height_m: high}", "tree.lift.height_m"),
        ("person_hand_near: {radius_m: near, point_m: [0, 0, 1]}", "tree.person_hand_near.radius_m"),
    ],
)
def test_text_where_a_number_belongs_is_refused_at_check(write: Write, node: str, field: str) -> None:
    (error,) = _errors(write(_tree(node) + "blackboard: {n: 0}\n"))
    assert error.startswith("3:") and f": {field}: expected a" in error and "or `$key`" in error, error


def test_wait_long_is_refused_by_the_check_command(write: Write, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(_tree('wait: {duration_s: "long"}'))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "scenario.yaml:3:10: tree.wait.duration_s: expected a number >= 0 [s] or `$key`, got 'long'" in err


def test_a_dollar_that_is_not_a_key_is_refused(write: Write) -> None:
    (error,) = _errors(write(_tree("wait: $2nd")))
    assert error.startswith("3:3: tree.wait.duration_s: a `$key` is $ and a name"), error


@pytest.mark.parametrize("node", ["wait: $d", "timeout: {duration_s: $d, child: {succeed: }}", "lift: {height_m: $d}"])
def test_a_key_where_a_number_belongs_is_accepted(write: Write, node: str) -> None:
    load_scenario(write("scenario: s\nblackboard: {d: 0.2}\ntree:\n  " + node + "\n"))  # lift: 0..0.4 m


# --- names: expressions, gaze targets, arms, pipelines, objects, subtrees --------------------------------------


@pytest.mark.parametrize(
    ("node", "expected"),
    [
        ("show_expression: joy", "3:3: tree.show_expression.expression: unknown expression (known: neutral, happiness"),
        ("show_expression: {expression: happyness}", "unknown expression; did you mean 'happiness'?"),
        ("look_at: persn_face", "3:3: tree.look_at.target: unknown gaze target; did you mean 'person_face'?"),
        ("look_at: [1, 2, 3, 4]", "a point is [x, y, z] or table [x, y], not 4 numbers"),
        ("follow: {target: the_person}", "tree.follow.target: unknown gaze target"),
        ("release: middle", "3:3: tree.release.arm: unknown arm (known: right, left)"),
        ("grasp: {arm: rigth}", "tree.grasp.arm: unknown arm; did you mean 'right'?"),
        ("locate: {pipeline: cnnn}", "tree.locate.pipeline: unknown vision pipeline; did you mean 'cnn'?"),
        ("point_at: {target: person_face, arm: both}", "tree.point_at.arm: unknown arm"),
    ],
)
def test_an_unknown_name_is_refused_with_a_suggestion(write: Write, node: str, expected: str) -> None:
    (error,) = _errors(write(_tree(node)))
    assert expected in error, error


def test_the_scenarios_vision_pipeline_gets_a_suggestion(write: Write) -> None:
    path = write("scenario: s\nskills: {vision_pipeline: colur}\ntree: {succeed: }\n")
    assert _errors(path) == [
        "2:10: skills.vision_pipeline: unknown vision pipeline 'colur'; did you mean 'colour'? "
        "(known: describe, cnn, colour)"
    ]


def test_show_expression_joy_is_refused_before_nicol_speaks(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - say: Hello\n    - show_expression: joy\n")
    from nicol.app.runner import ScenarioRun

    with pytest.raises(ConfigFileError) as caught:
        ScenarioRun(path)  # refused while loading: no robot was built, nothing was said
    assert "5:7: tree.sequence[1].show_expression.expression: unknown expression" in str(caught.value)


def test_locate_an_object_no_model_knows_is_refused(write: Write) -> None:
    (error,) = _errors(write(_tree("locate: {object: cup}")))
    assert error.startswith("3:12: tree.locate.object: no object 'cup' in the world (world.objects: grasp_object)")
    world = WORLD_WITH_A_CUP
    load_scenario(write(_tree("locate: cup") + world))  # describe (the default) finds any declared object
    (error,) = _errors(write(_tree("locate: {object: cup, pipeline: cnn}") + world))
    assert error == (
        "3:12: tree.locate.object: the cnn pipeline's models know only grasp_object, not 'cup' (use pipeline: describe)"
    )


def test_the_vision_objects_come_from_the_locator() -> None:
    from nicol.skills.vision.locate import KNOWN_OBJECTS

    assert vision_objects() == tuple(KNOWN_OBJECTS)


def test_objects_are_checked_against_the_world(write: Write) -> None:
    world = WORLD_WITH_A_CUP
    path = write(
        "scenario: s\nblackboard: {p: [0.5, -0.3], which: cup}\n" + world + "tree:\n  sequence:\n"
        "    - grasp: {object: cupp, at: $p}\n"
        "    - holding: {object: grasp_object}\n"
        "    - place: {object: $which, at: $p, to: [0.5, -0.2]}\n"
        "    - grasp: {object: cup, at: $p}\n"
    )
    assert _errors(path) == [
        "8:15: tree.sequence[0].grasp.object: no object 'cupp' in the world; did you mean 'cup'? (world.objects: cup)",
        "9:17: tree.sequence[1].holding.object: no object 'grasp_object' in the world (world.objects: cup)",
    ]


def test_the_default_world_holds_the_grasp_object(write: Write) -> None:
    load_scenario(write("scenario: s\nblackboard: {p: [0.5, -0.3]}\ntree: {grasp: {object: grasp_object, at: $p}}\n"))


def test_two_world_objects_with_one_name_are_refused(write: Write) -> None:
    item = "    - {name: cup, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.03, height_m: 0.1}\n"
    (error,) = _errors(write("scenario: s\nworld:\n  objects:\n" + item + item + "tree: {succeed: }\n"))
    assert "world.objects: object names must be unique: cup used twice" in error


def test_an_unused_subtree_names_are_checked_too(write: Write) -> None:
    path = write("scenario: s\nsubtrees:\n  spare: {show_expression: joy}\ntree: {succeed: }\n")
    (error,) = _errors(path)
    assert error.startswith("3:11: subtrees.spare.show_expression.expression: unknown expression")


def test_an_unknown_subtree_gets_a_suggestion(write: Write) -> None:
    path = write("scenario: s\nsubtrees:\n  greet: {succeed: }\ntree: {subtree: gret}\n")
    assert _errors(path) == ["4:8: tree.subtree: unknown subtree 'gret'; did you mean 'greet'? (known: greet)"]


# --- includes ----------------------------------------------------------------------------------------------------


def test_an_include_outside_the_files_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "outside.yaml").write_text("subtrees:\n  pause: {wait: 1}\n")
    (tmp_path / "study").mkdir()
    path = tmp_path / "study" / "scenario.yaml"
    path.write_text(f"scenario: s\ninclude: [../outside.yaml, {tmp_path / 'outside.yaml'}]\ntree: {{succeed: }}\n")
    errors = _errors(path)
    assert errors[0].startswith("2:11: include[0]: included file '../outside.yaml' is outside this file's folder")
    assert errors[1].startswith("2:28: include[1]: included file") and "is an absolute path" in errors[1]


def test_an_include_below_the_folder_is_read(tmp_path: Path) -> None:
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "common.yaml").write_text("subtrees:\n  pause: {wait: 0.1}\n")
    path = tmp_path / "scenario.yaml"
    path.write_text("scenario: s\ninclude: [lib/common.yaml]\ntree: {subtree: pause}\n")
    assert load_scenario(path).root.where.source.endswith("lib/common.yaml")


@pytest.mark.parametrize(
    "content", ["root:x:0:0:secret-words:/root:/bin/bash\n", "password: secret-words\n", "[secret-words, {a: 1\n"]
)
def test_an_included_file_that_is_no_scenario_is_not_echoed(tmp_path: Path, content: str) -> None:
    (tmp_path / "notes.txt").write_text(content)
    path = tmp_path / "scenario.yaml"
    path.write_text("scenario: s\ninclude: [notes.txt]\ntree: {succeed: }\n")
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path)
    text = str(caught.value)
    assert "secret" not in text and "password" not in text
    assert "notes.txt:" in text
    assert any(words in text for words in ("is not a scenario library", "is it the right file", "YAML syntax"))


@pytest.mark.parametrize("content", ["", "root:x:0:0:secret-words:/root:/bin/bash\n", "password: secret-words\n"])
def test_a_checked_file_that_is_no_scenario_is_not_echoed(write: Write, content: str) -> None:
    assert _errors(write(content)) == ["1:1: : not a scenario file (a mapping with `scenario:` and `tree:`)"]


def test_an_included_binary_file_is_one_line_naming_the_byte(tmp_path: Path) -> None:
    (tmp_path / "blob.yaml").write_bytes(b"\xff\xfe\x00secret")
    path = tmp_path / "scenario.yaml"
    path.write_text("scenario: s\ninclude: [blob.yaml]\ntree: {succeed: }\n")
    assert _errors(path) == ["1:1: : not UTF-8 text: byte 0xff at offset 0"]


def test_a_file_two_libraries_include_is_read_once(tmp_path: Path) -> None:
    (tmp_path / "common.yaml").write_text("subtrees:\n  hello: {say: Hello}\n")
    for name in ("a", "b"):
        (tmp_path / f"{name}.yaml").write_text(f"include: [common.yaml]\nsubtrees:\n  from_{name}: {{succeed: }}\n")
    path = tmp_path / "scenario.yaml"
    path.write_text("scenario: s\ninclude: [a.yaml, b.yaml]\ntree: {subtree: hello}\n")
    assert [Path(name).name for name in load_scenario(path).files] == [
        "scenario.yaml",
        "a.yaml",
        "common.yaml",
        "b.yaml",
    ]


def test_an_include_bomb_is_refused_after_a_bounded_number_of_files(tmp_path: Path) -> None:
    """Each layer includes two files of the next: without a bound 40 layers would be 2^40 reads."""
    layers = 40
    for layer in range(layers):
        includes = f"include: [l{layer + 1}a.yaml, l{layer + 1}b.yaml]\n" if layer < layers - 1 else ""
        for copy in "ab":
            (tmp_path / f"l{layer}{copy}.yaml").write_text(f"{includes}subtrees:\n  t{layer}{copy}: {{succeed: }}\n")
    path = tmp_path / "scenario.yaml"
    path.write_text("scenario: s\ninclude: [l0a.yaml]\ntree: {succeed: }\n")
    with pytest.raises(ConfigFileError, match=f"more than {MAX_INCLUDED_FILES} included files"):
        load_scenario(path)


def test_an_included_named_pipe_is_refused_at_the_include_without_blocking(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.yaml")
    path = tmp_path / "scenario.yaml"
    path.write_text("scenario: s\ninclude: [pipe.yaml]\ntree: {succeed: }\n")
    with pytest.raises(ConfigFileError, match=r"2:11: include\[0\]: included file 'pipe.yaml': .*named pipe"):
        load_scenario(path)


def test_unknown_nodes_and_keys_are_named_with_a_suggestion(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - sey: hi\n    - wait: {duraton_s: 1}\n")
    errors = _errors(path)
    assert errors[0] == "4:7: tree.sequence[0].sey: unknown node 'sey'; did you mean 'set'?"
    assert any(
        "5:14: tree.sequence[1].wait.duraton_s: unknown key 'duraton_s', did you mean 'duration_s'?" in e
        for e in errors
    )


def test_a_wrong_type_or_range_names_the_field(write: Write) -> None:
    path = write("scenario: s\ntree:\n  timeout:\n    duration_s: soon\n    child: {succeed: }\n")
    assert _errors(path) == ["4:5: tree.timeout.duration_s: expected a number > 0 or `$key`, got 'soon'"]


def test_a_missing_child_and_an_empty_list_are_refused(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - retry: {attempts: 2}\n    - selector: []\n")
    errors = _errors(path)
    assert errors[0].startswith("4:7: tree.sequence[0].retry: retry needs `child:`")
    assert errors[1].startswith("5:7: tree.sequence[1].selector: selector needs a non-empty list")


def test_a_node_with_two_keys_hints_at_indentation(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence:\n    - wait: 1\n      note: hi\n")
    (error,) = _errors(path)
    expected = "a node is a mapping with one key, its type (and optionally `name:`); got keys wait, note"
    assert f"{expected} (is a child indented too far?)" in error


def test_a_key_read_before_any_node_writes_it_is_refused(write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {a: 1}\ntree:\n  sequence:\n"
        "    - check: {value: $a}\n    - check: {value: $position}\n    - set: {key: position, value: 1}\n"
        "    - check: {value: $position}\n"
    )
    assert _errors(path) == [
        "6:7: tree.sequence[1].check: blackboard key 'position' is read here before any node writes it"
    ]


def test_a_subtree_that_uses_itself_and_a_file_that_includes_itself(write: Write) -> None:
    write("include: [b.yaml]\nsubtrees: {}\n", "a.yaml")
    write("include: [a.yaml]\nsubtrees: {}\n", "b.yaml")
    path = write(
        "scenario: s\ninclude: [a.yaml]\nsubtrees:\n  loop:\n    sequence: [{subtree: loop}]\ntree: {subtree: loop}\n"
    )
    errors = _errors(path)
    assert any("1:11: include[0]: the file includes itself (a.yaml -> b.yaml -> a.yaml)" in e for e in errors)
    assert any(
        "5:17: subtrees.loop.sequence[0].subtree: subtree 'loop' uses itself (loop -> loop)" in e for e in errors
    )


def test_unknown_subtree_and_missing_include(write: Write) -> None:
    path = write("scenario: s\ninclude: [nowhere.yaml]\ntree: {subtree: greet}\n")
    errors = _errors(path)
    assert errors[0].startswith("2:11: include[0]: included file 'nowhere.yaml' does not exist")
    assert errors[1] == "3:8: tree.subtree: unknown subtree 'greet' (known: none defined)"


def test_an_unused_subtree_is_checked_too(write: Write) -> None:
    path = write("scenario: s\nsubtrees:\n  spare: {wait: -2}\ntree: {succeed: }\n")
    assert _errors(path) == ["3:11: subtrees.spare.wait.duration_s: Input should be greater than or equal to 0, got -2"]


def test_a_node_the_backend_lacks_is_refused(write: Write) -> None:
    path = write("scenario: s\ntree: {wait_for_take: right}\n")
    assert _errors(path, backend="bare", capabilities=frozenset({"arms"})) == [
        "2:8: tree.wait_for_take: node 'wait_for_take' needs hands, which the bare backend lacks"
    ]


def test_yaml_syntax_errors_keep_their_position(write: Write) -> None:
    path = write("scenario: s\ntree:\n  sequence: [wait: 1\n")
    (error,) = _errors(path)
    assert error.startswith("4:1: : YAML syntax:")


# --- optional parts ------------------------------------------------------------------------------------------------


def test_an_unknown_optional_part_is_refused_at_its_line(write: Write) -> None:
    (error,) = _errors(write("scenario: s\noptional_parts: [face, legs]\ntree:\n  succeed:\n"))
    assert error.startswith("2:") and "optional_parts" in error and "'face'" in error, error


def test_the_face_may_be_optional(write: Write) -> None:
    scenario = load_scenario(write("scenario: s\noptional_parts: [face]\ntree:\n  show_expression: happiness\n"))
    assert scenario.header.optional_parts == ["face"]
    assert all(node.optional_parts == {"face"} for node in scenario.nodes())


def test_a_validator_s_message_is_said_once_without_pydantic_s_prefix(write: Write) -> None:
    node = '{ask_operator: {question: "Ready?", options: [ready, not yet], output: answer, default: "yes"}}'
    (error,) = _errors(write(_tree(node)))
    assert error.endswith("ask_operator.default: 'yes' is not one of the options (ready, not yet)"), error
