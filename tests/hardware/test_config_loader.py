"""The YAML loader points every mistake at the line and column the user wrote it, and lists all of them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.config_loader import (
    ConfigFileError,
    format_path,
    load_yaml_data,
    load_yaml_model,
    model_from_data,
)
from nicol.hardware.errors import ConfigError, NicolError


class Box(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["box"]
    size_m: float = Field(gt=0)


class Ball(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["ball"]
    radius_m: float = Field(gt=0)


class Item(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str
    mass_kg: float = Field(gt=0)
    shape: Annotated[Box | Ball, Field(discriminator="kind")] | None = None


class Scene(BaseModel):
    model_config = ConfigDict(extra="forbid")
    rate_hz: float = Field(gt=0)
    title: str = "untitled"
    items: list[Item] = []


GOOD = """\
rate_hz: 30
title: tea  # a comment
items:
  - name: cup
    mass_kg: 0.2
    shape: {kind: ball, radius_m: 0.04}
  - name: box
    mass_kg: 1.5
"""


def _error(text: str) -> ConfigFileError:
    with pytest.raises(ConfigFileError) as caught:
        load_yaml_model(text, Scene, source_name="scene.yaml")
    return caught.value


def test_a_good_file_loads_into_the_model(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text(GOOD, encoding="utf-8")
    scene = load_yaml_model(path, Scene)
    assert scene.rate_hz == 30.0
    assert scene.title == "tea"
    assert [item.name for item in scene.items] == ["cup", "box"]
    assert isinstance(scene.items[0].shape, Ball)
    assert scene.items[0].shape.radius_m == 0.04


def test_wrong_type_points_at_the_key() -> None:
    error = _error("rate_hz: 30\nitems:\n  - name: cup\n    mass_kg: heavy\n")
    assert str(error).startswith("scene.yaml:4:5: items[0].mass_kg: Input should be a valid number")
    assert "'heavy'" in str(error)
    assert (error.source, error.line, error.column, error.field) == ("scene.yaml", 4, 5, "items[0].mass_kg")


def test_a_value_out_of_range_names_the_bound_and_the_value() -> None:
    error = _error("title: x\nrate_hz: -2\n")
    assert str(error) == "scene.yaml:2:1: rate_hz: Input should be greater than 0, got -2"


def test_an_unknown_key_is_reported_with_its_line_and_a_suggestion() -> None:
    error = _error(
        "rate_hz: 1\nitems:\n  - name: cup\n    mass_kg: 1\n    colour: red\n    shape: {kind: box, size: 2}\n"
    )
    lines = str(error).splitlines()
    assert lines == [
        "scene.yaml:5:5: items[0].colour: unknown key 'colour' (allowed: mass_kg, name, shape)",
        "scene.yaml:6:5: items[0].shape.size_m: missing required key 'size_m'",
        "scene.yaml:6:24: items[0].shape.size: unknown key 'size', did you mean 'size_m'? (allowed: kind, size_m)",
    ]
    assert error.line == 5


def test_a_missing_key_points_at_the_mapping_that_lacks_it() -> None:
    error = _error("title: x\nitems:\n  - mass_kg: 1\n")
    assert str(error).splitlines() == [
        "scene.yaml:1:1: rate_hz: missing required key 'rate_hz'",
        "scene.yaml:3:5: items[0].name: missing required key 'name'",
    ]


def test_an_error_in_a_list_item_points_at_the_item() -> None:
    error = _error("rate_hz: 1\nitems:\n  - name: a\n    mass_kg: 1\n  - 7\n")
    assert str(error) == "scene.yaml:5:5: items[1]: expected a mapping (key: value), got int 7"


def test_several_errors_are_all_listed_in_file_order() -> None:
    error = _error("items:\n  - name: a\n    mass_kg: 0\n  - name: b\n    mass_kg: -1\nrate_hz: fast\n")
    assert [(issue.line, issue.column, issue.field) for issue in error.issues] == [
        (3, 5, "items[0].mass_kg"),
        (5, 5, "items[1].mass_kg"),
        (6, 1, "rate_hz"),
    ]
    assert str(error).splitlines()[0] == str(error.issues[0])
    assert len(str(error).splitlines()) == 3


def test_a_union_member_is_chosen_by_its_tag_and_the_tag_stays_out_of_the_field() -> None:
    error = _error("rate_hz: 1\nitems:\n  - name: a\n    mass_kg: 1\n    shape:\n      kind: box\n      size_m: -0.1\n")
    assert str(error) == "scene.yaml:7:7: items[0].shape.size_m: Input should be greater than 0, got -0.1"


def test_a_yaml_syntax_error_carries_the_parser_line_and_column() -> None:
    error = _error("rate_hz: 1\nitems: [a, b\ntitle: x\n")
    assert str(error).startswith("scene.yaml:3:6: YAML syntax: expected ',' or ']'")
    assert "started at line 2, column 8" in str(error)
    assert (error.line, error.column, error.field) == (3, 6, None)


def test_a_duplicate_key_is_a_syntax_error_at_the_second_key() -> None:
    error = _error("rate_hz: 1\nrate_hz: 2\n")
    assert str(error).startswith('scene.yaml:2:1: YAML syntax: found duplicate key "rate_hz"')


def test_an_empty_document_says_so() -> None:
    assert str(_error("# nothing yet\n")) == "scene.yaml:1:1: expected a mapping (key: value), got an empty document"


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "absent.yaml"
    with pytest.raises(ConfigError) as caught:
        load_yaml_model(path, Scene)
    assert str(caught.value) == f"{path}: no such file"
    assert caught.value.source == str(path)


def test_errors_from_a_file_use_its_path_and_are_nicol_errors(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text("rate_hz: 0\n", encoding="utf-8")
    with pytest.raises(NicolError, match=r"^" + str(path) + r":1:1: rate_hz: "):
        load_yaml_model(path, Scene)


def test_the_source_map_locates_keys_items_and_values() -> None:
    document = load_yaml_data(GOOD, source_name="g.yaml")
    assert document.data["items"][0]["shape"] == {"kind": "ball", "radius_m": 0.04}
    assert type(document.data["items"][0]["mass_kg"]) is float  # plain builtins, not ruamel's scalar types
    source_map = document.source_map
    assert source_map.source_name == "g.yaml"
    assert source_map.position(("items", 0, "shape")) == (6, 5)
    assert source_map.value_position(("items", 0, "shape")) == (6, 12)
    assert source_map.position(("items", 1)) == (7, 5)
    assert source_map.position(("items", 0, "shape", "radius_m")) == (6, 25)
    assert ("items", 5) not in source_map
    with pytest.raises(KeyError):
        source_map.position(("items", 5))
    assert source_map.locate(("items", 1, "shape", "kind")) == (("items", 1), (7, 5))
    assert str(source_map.issue(("items", 1, "shape"), "no such shape")) == "g.yaml:7:5: items[1].shape: no such shape"


def test_model_from_data_reports_against_the_given_source_map() -> None:
    document = load_yaml_data("rate_hz: 2\nitems:\n  - name: a\n    mass_kg: 1\n    speed: 3\n", source_name="d.yaml")
    with pytest.raises(ConfigFileError) as caught:
        model_from_data(document.data, Scene, document.source_map)
    assert str(caught.value) == "d.yaml:5:5: items[0].speed: unknown key 'speed' (allowed: mass_kg, name, shape)"


def test_format_path() -> None:
    assert format_path(("items", 0, "shape")) == "items[0].shape"
    assert format_path((2, "a")) == "[2].a"
    assert format_path(()) == ""


def test_a_key_without_its_unit_suffix_suggests_the_field() -> None:
    error = _error("rate_hz: 1\nitems:\n  - name: cup\n    mass: 1\n")
    assert "scene.yaml:4:5: items[0].mass: unknown key 'mass', did you mean 'mass_kg'?" in str(error)


def test_an_unknown_tag_of_a_tagged_union_points_at_the_tag() -> None:
    error = _error("rate_hz: 1\nitems:\n  - name: a\n    mass_kg: 1\n    shape: {kind: sphere, radius_m: 1}\n")
    assert str(error) == "scene.yaml:5:13: items[0].shape.kind: 'sphere' is not one of 'box', 'ball'"


def test_a_missing_tag_of_a_tagged_union_names_the_tag_key() -> None:
    error = _error("rate_hz: 1\nitems:\n  - name: a\n    mass_kg: 1\n    shape: {radius_m: 1}\n")
    assert str(error).startswith("scene.yaml:5:5: items[0].shape.kind: missing required key 'kind'")


def test_a_file_name_passed_as_text_is_a_programming_error() -> None:
    with pytest.raises(TypeError, match=r"pass Path\('scene.yaml'\)"):
        load_yaml_model("scene.yaml", Scene)
    assert load_yaml_data("note: see.yaml").data == {"note": "see.yaml"}


class Holder(BaseModel):
    model_config = ConfigDict(extra="forbid")
    held: Box | Ball  # no discriminator: pydantic tries both members


def test_an_untagged_union_reports_only_the_member_whose_literal_matched() -> None:
    with pytest.raises(ConfigFileError) as caught:
        load_yaml_model("held:\n  kind: ball\n", Holder, source_name="h.yaml")
    assert str(caught.value) == "h.yaml:1:1: held.radius_m: missing required key 'radius_m'"


def test_an_empty_value_where_a_mapping_belongs() -> None:
    with pytest.raises(ConfigFileError) as caught:
        load_yaml_model("held:\n", Holder, source_name="h.yaml")
    assert str(caught.value).splitlines()[0] == "h.yaml:1:1: held: expected a mapping (key: value), got an empty value"


def test_a_sub_document_reports_its_lines_and_full_field_names() -> None:
    text = "scene:\n  rate_hz: 2\n  items:\n    - name: a\n      mass_kg: -1\n"
    document = load_yaml_data(text, source_name="s.yaml")
    inner = document.source_map.within(("scene",))
    with pytest.raises(ConfigFileError) as caught:
        model_from_data(document.data["scene"], Scene, inner)
    assert str(caught.value).startswith("s.yaml:5:7: scene.items[0].mass_kg: ")
    assert inner.error(("missing",), "not here").line == 1
