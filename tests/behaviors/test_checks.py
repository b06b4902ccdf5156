"""Everything knowable before a run is checked by the loader, in every form a parameter takes (shorthand, mapping,
`$key`); what only the run can know (a `$key`'s value) fails the node with one line, never a traceback."""

from __future__ import annotations

import os
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

from nicol.app.cli import main
from nicol.behaviors.registry import default_registry
from nicol.behaviors.scenario import MAX_INCLUDED_FILES, load_scenario, vision_objects
from nicol.behaviors.specs import BLACKBOARD_REF, NodeSpec, param_of, text_fields
from nicol.hardware.config_loader import ConfigFileError

Write = Callable[..., Path]
TreeOf = Callable[..., Any]
REGISTRY = default_registry()
WORLD_WITH_A_CUP = (
    "world:\n  objects:\n"
    "    - {name: cup, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.03, height_m: 0.1}\n"
)


def _errors(path: Path) -> list[str]:
    with pytest.raises(ConfigFileError) as caught:
        load_scenario(path)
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
    load_scenario(write("scenario: s\nblackboard: {d: 1}\ntree:\n  " + node + "\n"))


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
    assert "world.objects: Value error, object names must be unique: cup used twice" in error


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


# --- every node spec: what its parameters allow ----------------------------------------------------------------


def _parameters() -> list[tuple[NodeSpec, str]]:
    found = []
    for name in REGISTRY.names():
        spec = REGISTRY.get(name)
        for field_name in spec.params.model_fields:
            if field_name != "name":
                found.append((spec, field_name))
    return found


def _takes_any_text(spec: NodeSpec, field_name: str) -> bool:
    info = spec.params.model_fields[field_name]
    named = param_of(info)
    return (
        info.annotation is Any  # set's value, check's sides: anything, a `$key` copies
        or field_name in text_fields(spec.params)
        or _marked(spec, field_name, "world_object")  # a name checked against the world by the loader
        or (named is not None and named.takes_text and not named.names)
    )


def _marked(spec: NodeSpec, field_name: str, marker: str) -> bool:
    extra = spec.params.model_fields[field_name].json_schema_extra
    return isinstance(extra, dict) and bool(extra.get(marker))


def _read_when_started(spec: NodeSpec, field_name: str) -> bool:
    """Not chosen when the tree is built (a composite's memory) and not a key name (set's key, an output)."""
    info = spec.params.model_fields[field_name]
    return spec.kind != "composite" and not _marked(spec, field_name, "writes") and "pattern" not in str(info.metadata)


STRICT = [(spec, name) for spec, name in _parameters() if not _takes_any_text(spec, name)]
FROM_THE_BLACKBOARD = [(spec, name) for spec, name in _parameters() if _read_when_started(spec, name)]


@pytest.mark.parametrize(("spec", "field_name"), STRICT, ids=[f"{s.name}.{f}" for s, f in STRICT])
def test_no_parameter_takes_just_any_text(spec: NodeSpec, field_name: str) -> None:
    errors = _validation_errors(spec, {field_name: "some words"})
    assert field_name in errors, f"{spec.name}.{field_name} accepted 'some words'"


@pytest.mark.parametrize(
    ("spec", "field_name"), FROM_THE_BLACKBOARD, ids=[f"{s.name}.{f}" for s, f in FROM_THE_BLACKBOARD]
)
def test_every_parameter_read_when_the_node_starts_takes_a_key(spec: NodeSpec, field_name: str) -> None:
    assert field_name not in _validation_errors(spec, {field_name: "$some_key"})
    assert field_name in _validation_errors(spec, {field_name: "$"}) or _takes_any_text(spec, field_name)


def test_the_parameter_lists_cover_the_registry() -> None:
    assert len(STRICT) >= 30 and len(FROM_THE_BLACKBOARD) >= 40
    assert ("wait", "duration_s") in [(spec.name, name) for spec, name in STRICT]


def _validation_errors(spec: NodeSpec, data: dict[str, Any]) -> set[str]:
    try:
        spec.params.model_validate(data)
    except Exception as error:  # pydantic's ValidationError: the fields it names
        return {str(entry["loc"][0]) for entry in typing.cast(Any, error).errors() if entry["loc"]}
    return set()


# --- run time: a `$key` holding the wrong thing is one line -----------------------------------------------------


@pytest.mark.parametrize(
    ("node", "value", "expected"),
    [
        ("wait: $d", '"long"', "wait '$d': duration_s is $d, which holds 'long': expected a number >= 0 [s]"),
        ("wait: {duration_s: $d}", "-1", "duration_s is $d, which holds -1: Input should be greater than or equal"),
        ("timeout: {duration_s: $d, child: {succeed: }}", "[1, 2]", "timeout: duration_s is $d, which holds [1, 2]"),
        ("repeat: {times: $d, child: {succeed: }}", "2.5", "repeat: times is $d, which holds 2.5"),
        ("retry: {attempts: $d, child: {succeed: }}", "true", "retry: attempts is $d, which holds true"),
        ("add: {key: d, amount: $d}", "oops", "amount is $d, which holds 'oops': expected a number"),
        ("near: {a: $d, b: [0, 0]}", "[1, 2, 3, 4]", "a is $d, which holds [1, 2, 3, 4]: "),
        ("look_at: $d", '"nowhere"', "look_at '$d': target is $d, which holds 'nowhere': unknown gaze target"),
        ("show_expression: $d", "joy", "expression is $d, which holds 'joy': unknown expression"),
        ("release: $d", "up", "arm is $d, which holds 'up': unknown arm"),
        ("holding: {arm: $d}", "7", "arm is $d, which holds 7: "),
        ("point_at: {target: person_face, arm: $d}", "up", "arm is $d, which holds 'up': unknown arm"),
        ("locate: {pipeline: $d}", "cnnn", "pipeline is $d, which holds 'cnnn': unknown vision pipeline"),
    ],
)
def test_a_key_holding_the_wrong_value_fails_the_node_with_one_line(
    tree_of: TreeOf, write: Write, node: str, value: str, expected: str
) -> None:
    tree = tree_of(write(f"scenario: s\nblackboard: {{d: {value}}}\ntree:\n  {node}\n"))
    assert tree.tick() is Status.FAILURE
    message = tree.root.feedback_message
    assert expected in message and "\n" not in message, message


def test_a_key_naming_an_object_the_backend_lacks_fails_the_node(tree_of: TreeOf, write: Write) -> None:
    tree = tree_of(write("scenario: s\nblackboard: {o: cupp}\ntree:\n  holding: {arm: right, object: $o}\n"))
    tree.robot.object_states = lambda: {"cup": None}  # the objects this backend knows
    assert tree.tick() is Status.FAILURE
    expected = "holding 'right': object ($o) names no object in the world: 'cupp'; did you mean 'cup'? (objects: cup)"
    assert tree.root.feedback_message == expected


def test_a_key_a_skipped_branch_never_wrote_fails_the_node(tree_of: TreeOf, write: Write) -> None:
    path = write(
        "scenario: s\nblackboard: {go: false}\ntree:\n  sequence:\n    - selector:\n"
        "        - sequence: [{check: {value: $go}}, {set: {key: d, value: 1}}]\n        - succeed:\n"
        "    - wait: $d\n"
    )
    tree = tree_of(path)
    assert tree.run()[0] is Status.FAILURE
    wait = next(node for node in tree.root.iterate() if node.name == "wait '$d'")
    assert wait.feedback_message == "wait '$d': blackboard key 'd' was read before any node wrote it"


def test_a_failed_leaf_records_its_one_line_reason(tree_of: TreeOf, write: Write) -> None:
    tree = tree_of(write("scenario: s\nblackboard: {p: [1, 2, 3, 4, 5]}\ntree:\n  look_at: $p\n"))
    assert tree.tick() is Status.FAILURE
    (end,) = tree.events.of_kind("leaf_end")
    assert end.fields["status"] == "failed" and "target is $p, which holds [1, 2, 3, 4, 5]" in end.fields["reason"]


def test_a_key_holding_the_right_value_runs(tree_of: TreeOf, write: Write) -> None:
    tree = tree_of(write("scenario: s\nblackboard: {d: 0.3, n: 2}\ntree:\n  repeat: {times: $n, child: {wait: $d}}\n"))
    assert tree.run() == (Status.SUCCESS, 8)  # 4 ticks of 0.1 s per wait


def test_a_point_a_skill_wrote_as_an_array_is_taken(tree_of: TreeOf, write: Write) -> None:
    tree = tree_of(write("scenario: s\nblackboard: {a: [0, 0]}\ntree:\n  near: {a: $a, b: [0.5, -0.3]}\n"))
    tree.blackboard.set("a", np.array([0.5, -0.3]))
    assert tree.tick() is Status.SUCCESS


def test_blackboard_refs_are_whole_values_only() -> None:
    assert BLACKBOARD_REF.match("$round") and not BLACKBOARD_REF.match("$$round")
    assert not BLACKBOARD_REF.match("Round $round.")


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
