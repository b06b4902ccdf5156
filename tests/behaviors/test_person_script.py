"""A person script's `robot_says` that nothing the tree says would match is a warning at load, at its line, with
what the tree does say and the closest phrase; `${key}` is its starting value where no node writes the key."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from nicol.behaviors.scenario import load_scenario

Write = Callable[..., Path]
SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.yaml"))


def _scenario(phrase: str, tree: str, blackboard: str = "{}") -> str:
    return (
        "scenario: offer\n"
        f"blackboard: {blackboard}\n"
        "world:\n"
        "  person:\n"
        "    script:\n"
        "      - {action: wait, at_s: 1}\n"
        f"      - {{action: reach_handover, robot_says: {phrase}}}\n"
        f"tree:\n{tree}"
    )


OFFER_TREE = "  sequence:\n    - say: Hello!\n    - say: Here you are, please take the cup.\n"


def test_a_phrase_the_offer_line_no_longer_says_is_a_warning_at_its_line(write: Write) -> None:
    scenario = load_scenario(write(_scenario('"please take it"', OFFER_TREE)))
    assert [str(warning).split("/")[-1] for warning in scenario.warnings] == [
        "scenario.yaml:7:34: world.person.script[1].robot_says: 'please take it' matches nothing the tree says "
        "(it says: 'Here you are, please take the cup.', 'Hello!'); only an operator's `say` could; "
        "did you mean 'please take the cup'?"
    ]


@pytest.mark.parametrize("phrase", ["take the cup", "'Here you are, PLEASE'", "cup", "hello"])
def test_a_phrase_the_tree_says_is_no_warning(write: Write, phrase: str) -> None:
    assert load_scenario(write(_scenario(phrase, OFFER_TREE))).warnings == []


def test_a_text_is_read_with_the_starting_values_no_node_changes(write: Write) -> None:
    tree = '  say: "Please take the ${thing}."\n'
    assert load_scenario(write(_scenario("take the cup", tree, "{thing: cup}"))).warnings == []
    (warning,) = load_scenario(write(_scenario("take the mug", tree, "{thing: cup}"))).warnings
    assert "(it says: 'Please take the ${thing}.')" in warning.message
    assert warning.message.endswith("did you mean 'take the cup'?")
    whole = "  say: $line\n"
    assert load_scenario(write(_scenario("take it", whole, "{line: Take it}"))).warnings == []
    assert len(load_scenario(write(_scenario("take it", whole, "{line: Hello}"))).warnings) == 1


def test_a_key_a_node_writes_may_be_any_words_around_the_written_ones(write: Write) -> None:
    tree = (
        "  sequence:\n"
        "    - set: {key: thing, value: mug}\n"
        '    - say: "Please take the ${thing}."\n'
        "    - set: {key: line, value: anything}\n"
        "    - say: $line\n"
    )
    assert load_scenario(write(_scenario("take the mug", tree, "{thing: cup}"))).warnings == []
    only_known = tree.replace("    - say: $line\n", "")
    assert load_scenario(write(_scenario("take the mug", only_known, "{thing: cup}"))).warnings == []
    (warning,) = load_scenario(write(_scenario("hand over", only_known, "{thing: cup}"))).warnings
    assert "matches nothing the tree says (it says: 'Please take the ${thing}.')" in warning.message


def test_what_subtrees_and_included_files_say_counts_and_a_tree_without_speech_says_so(write: Write) -> None:
    write("subtrees:\n  offer:\n    say: Here you are.\n", "library.yaml")
    text = _scenario("here you are", "  subtree: offer\n").replace("\ntree:\n", "\ninclude: [library.yaml]\ntree:\n")
    assert load_scenario(write(text)).warnings == []
    (warning,) = load_scenario(write(_scenario("take it", "  wait: 1\n"))).warnings
    assert (
        warning.message
        == "'take it' matches nothing the tree says (it has no `say` node); only an operator's `say` could"
    )


def test_a_person_left_out_of_the_run_is_not_checked(write: Write) -> None:
    text = _scenario("take it", "  wait: 1\n").replace("  person:\n", "  person:\n    enabled: false\n")
    assert load_scenario(write(text)).warnings == []


@pytest.mark.parametrize("path", SCENARIOS, ids=[path.stem for path in SCENARIOS])
def test_no_shipped_scenario_warns(path: Path) -> None:
    assert load_scenario(path).warnings == []


DOCS = Path(__file__).resolve().parents[2] / "docs" / "scenarios.md"


def test_the_person_script_reference_in_the_docs_is_up_to_date() -> None:
    from nicol.behaviors.reference import person_script_reference
    from nicol.hardware.world import PERSON_ACTIONS

    reference = person_script_reference()
    assert reference in DOCS.read_text(encoding="utf-8"), (
        "paste the output of `python -c 'from nicol.behaviors.reference import person_script_reference as r; "
        "print(r())'` into docs/scenarios.md, over the block between its markers"
    )
    for action in PERSON_ACTIONS:
        assert f"| `{action}` |" in reference


def test_the_person_example_in_the_docs_is_a_valid_world() -> None:
    from ruamel.yaml import YAML

    from nicol.behaviors.scenario import WorldConfig

    section = DOCS.read_text(encoding="utf-8").split("## The simulated person", 1)[1]
    example = section.split("```yaml\n", 1)[1].split("```", 1)[0]
    world = WorldConfig.model_validate(YAML(typ="safe").load(example)["world"])
    assert world.person is not None and [step.action for step in world.person.script][:3] == [
        "reach_handover",
        "grab",
        "pull",
    ]
