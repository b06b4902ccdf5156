"""The YAML loader points every mistake at the line and column the user wrote it, and lists all of them."""

from __future__ import annotations

import hashlib
import os
import time
import warnings
from pathlib import Path
from typing import Annotated, Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field

from nicol.config.errors import ConfigError, NicolError
from nicol.config.files import format_size
from nicol.config.loader import (
    MAX_YAML_DEPTH,
    MAX_YAML_FILE_BYTES,
    MAX_YAML_NODES,
    ConfigFileError,
    format_path,
    load_yaml_data,
    load_yaml_model,
    model_from_data,
)

from ..conftest import MemoryLimitedRun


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


# --- hostile and broken files: each is one error at file:line:col, refused before anything big is built ----------

FAKE_SECRET_LINES = (
    "operator:x:1001:1001:Hostile Fixture Secret Line One:/home/operator:/bin/sh",
    "tokenkeeper:x:1002:1002:Hostile Fixture Secret Line Two:/var/lib/keeper:/bin/false",
)


def _file_error(tmp_path: Path, content: bytes | str, name: str = "hostile.yaml") -> ConfigFileError:
    path = tmp_path / name
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_bytes(content)
    with pytest.raises(ConfigFileError) as caught:
        load_yaml_data(path)
    assert len(str(caught.value).splitlines()) == 1
    assert str(caught.value).startswith(f"{path}:")
    return caught.value


def billion_laughs(levels: int = 9, width: int = 9) -> str:
    """Each anchor names `width` aliases of the one before: a few hundred bytes that expand to width**levels values."""
    lines = [f"a0: &a0 [{', '.join(['lol'] * width)}]"]
    for level in range(1, levels):
        lines.append(f"a{level}: &a{level} [{', '.join([f'*a{level - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def test_an_alias_bomb_is_refused_at_the_alias_that_crosses_the_budget(tmp_path: Path) -> None:
    text = billion_laughs()
    assert len(text) < 500
    started = time.perf_counter()
    error = _file_error(tmp_path, text)
    assert time.perf_counter() - started < 2.0
    assert "aliases" in error.issues[0].message and f"{MAX_YAML_NODES:,}" in error.issues[0].message
    assert error.line > 1  # where the expansion crosses the budget, not the top of the file


def test_an_alias_bomb_is_refused_within_a_small_memory_limit(
    tmp_path: Path, run_within_memory: MemoryLimitedRun
) -> None:
    path = tmp_path / "laughs.yaml"
    path.write_text(billion_laughs(levels=12), encoding="utf-8")
    program = (
        "import sys\n"
        "from pathlib import Path\n"
        "from nicol.config.loader import load_yaml_data\n"
        "from nicol.config.errors import ConfigError\n"
        "try:\n"
        "    load_yaml_data(Path(sys.argv[1]))\n"
        "except ConfigError as error:\n"
        "    print(error)\n"
        "    sys.exit(2)\n"
    )
    done = run_within_memory(program, path, 1 << 30)  # 1 GiB of address space
    assert done.returncode == 2, done.stderr
    assert "aliases" in done.stdout and "Traceback" not in done.stderr


def test_aliases_within_the_budget_still_expand(tmp_path: Path) -> None:
    path = tmp_path / "shared.yaml"
    path.write_text("base: &base {mass_kg: 1, name: a}\nitems: [*base, *base]\nmerged: {<<: *base, name: b}\n")
    data = load_yaml_data(path).data
    assert data["items"] == [{"mass_kg": 1, "name": "a"}] * 2
    assert data["merged"] == {"mass_kg": 1, "name": "b"}
    assert load_yaml_data(billion_laughs(levels=4, width=9)).data["a3"][8][8][8][8] == "lol"  # 9**4 values: fine


def test_a_reused_anchor_loads_without_printing_the_file(capfd: pytest.CaptureFixture[str]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning would fail the load here, and would be printed in the CLI
        data = load_yaml_data("a: &x Hostile Fixture One\nb: &x Hostile Fixture Two\nc: *x\n").data
    assert data == {"a": "Hostile Fixture One", "b": "Hostile Fixture Two", "c": "Hostile Fixture Two"}
    assert "Hostile" not in capfd.readouterr().err


def test_an_alias_inside_what_it_names_is_refused(tmp_path: Path) -> None:
    error = _file_error(tmp_path, "loop: &loop\n  again: *loop\n")
    assert (error.line, error.column) == (2, 10) and "inside what it names" in str(error)


@pytest.mark.parametrize(
    "nesting",
    [
        "[" * 500 + "]" * 500,  # flow style
        "\n" + "".join("  " * level + f"- k{level}:\n" for level in range(500)),  # block style
    ],
    ids=["flow", "block"],
)
def test_deep_nesting_is_one_error_not_a_recursion_error(tmp_path: Path, nesting: str) -> None:
    started = time.perf_counter()
    error = _file_error(tmp_path, f"scenario: deep\ntree: {nesting}\n")
    assert time.perf_counter() - started < 2.0
    assert f"more than {MAX_YAML_DEPTH} levels" in str(error)
    assert error.line >= 2


def test_nesting_built_up_through_aliases_counts_as_deep(tmp_path: Path) -> None:
    lines = ["a0: &a0 " + "[" * 40 + "]" * 40]  # each anchor holds the one before 40 levels down
    lines += [f"a{n}: &a{n} " + "[" * 40 + f"*a{n - 1}" + "]" * 40 for n in range(1, 14)]
    error = _file_error(tmp_path, "\n".join(lines) + "\n")
    assert (error.line, error.column) == (2, 49) and f"more than {MAX_YAML_DEPTH} levels" in str(error)


def test_nesting_up_to_the_limit_loads() -> None:
    depth = MAX_YAML_DEPTH - 1  # the document's own mapping is one level
    data = load_yaml_data("tree: " + "[" * depth + "]" * depth + "\n").data["tree"]
    for _ in range(depth - 1):
        data = data[0]
    assert data == []


@pytest.mark.parametrize(
    ("text", "line", "column", "tag"),
    [
        ("rate_hz: 1\nitems: !!python/tuple [1, 2]\n", 2, 8, "!!python/tuple"),
        ("rate_hz: !!python/object/apply:os.system [echo]\n", 1, 10, "!!python/object/apply:os.system"),
        ("rate_hz: 1\ntitle: !custom x\n", 2, 8, "!custom"),
        ("rate_hz: 1\nitems: !custom {a: 1}\n", 2, 8, "!custom"),
        ("rate_hz: 1\ntitle: !!binary aGVsbG8=\n", 2, 8, "!!binary"),
        ("rate_hz: 1\nitems: !!set {a, b}\n", 2, 8, "!!set"),
        ("rate_hz: 1\ntitle: !!map [1]\n", 2, 8, "!!map"),
    ],
)
def test_unknown_tags_on_any_node_are_an_error_at_their_place(
    tmp_path: Path, text: str, line: int, column: int, tag: str
) -> None:
    error = _file_error(tmp_path, text)
    assert (error.line, error.column) == (line, column)
    assert f"tag {tag} " in str(error) and "only plain YAML" in str(error)


def test_plain_yaml_tags_still_read() -> None:
    data = load_yaml_data("a: !!str 5\nb: !!int '7'\nc: ! 3\nd: !!float 1\ne: !!seq [1]\nf: !!map {g: 1}\n").data
    assert data == {"a": "5", "b": 7, "c": 3, "d": 1.0, "e": [1], "f": {"g": 1}}


@pytest.mark.parametrize(
    ("text", "line", "column"),
    [("rate_hz: 1\ntitle: !!int abc\n", 2, 8), ("rate_hz: 1\ntitle: 2020-13-45\n", 2, 8)],
)
def test_a_value_its_type_cannot_hold_is_an_error_at_its_place(
    tmp_path: Path, text: str, line: int, column: int
) -> None:
    error = _file_error(tmp_path, text)
    assert (error.line, error.column) == (line, column) and "cannot read this value" in str(error)


def test_a_syntax_error_never_quotes_the_file(tmp_path: Path) -> None:
    text = "\n".join(FAKE_SECRET_LINES) + "\nbroken: [unclosed: {\n"
    error = _file_error(tmp_path, text, "passwd")
    assert "YAML syntax" in str(error)
    assert "Hostile Fixture" not in str(error) and "operator" not in str(error)


def test_a_duplicate_key_names_the_key_but_not_the_values(tmp_path: Path) -> None:
    error = _file_error(tmp_path, "rate_hz: 1\ntitle: Hostile Fixture Secret One\ntitle: Hostile Fixture Secret Two\n")
    assert (error.line, error.column) == (3, 1) and 'found duplicate key "title"' in str(error)
    assert "Hostile Fixture" not in str(error)


def test_a_document_that_is_not_a_mapping_is_named_by_its_kind_not_its_text(tmp_path: Path) -> None:
    path = tmp_path / "passwd"
    path.write_text("\n".join(FAKE_SECRET_LINES) + "\n", encoding="utf-8")
    with pytest.raises(ConfigFileError) as caught:
        load_yaml_model(path, Scene)
    assert str(caught.value) == f"{path}:1:1: expected a mapping (key: value), got plain text, not key: value lines"


def test_non_utf8_bytes_name_the_offset_line_and_column(tmp_path: Path) -> None:
    error = _file_error(tmp_path, b"rate_hz: 1\ntitle: caf\xe9 Hostile Fixture\n")
    assert (error.line, error.column) == (2, 11)
    assert "not UTF-8 text: byte 0xe9 at offset 21" in str(error) and "Hostile" not in str(error)


def test_a_control_character_is_an_error_at_its_place(tmp_path: Path) -> None:
    error = _file_error(tmp_path, b"rate_hz: 1\ntitle: a\x00b\n")
    assert (error.line, error.column) == (2, 9) and "U+0000" in str(error)


def test_files_that_are_not_regular_are_refused_before_reading(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)  # an open() without O_NONBLOCK would wait for a writer forever
    for path, kind in ((Path("/dev/zero"), "character device"), (fifo, "named pipe"), (tmp_path, "folder")):
        with pytest.raises(ConfigError) as caught:
            load_yaml_model(path, Scene)
        assert str(caught.value).startswith(f"{path}: ") and kind in str(caught.value)


def test_a_file_over_the_size_limit_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "huge.yaml"
    with path.open("wb") as sink:
        sink.truncate(MAX_YAML_FILE_BYTES + 1)  # sparse: a file this size of NULs, never parsed
    started = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"larger than the {format_size(MAX_YAML_FILE_BYTES)} limit for a YAML file"):
        load_yaml_data(path)
    assert time.perf_counter() - started < 1.0
    with pytest.raises(ConfigError, match="limit"):
        load_yaml_data("x: " + "y" * MAX_YAML_FILE_BYTES)


def test_the_document_carries_the_digest_of_what_was_read(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_bytes(GOOD.encode("utf-8"))
    assert load_yaml_data(path).sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_mapping_of_unknown_keys_is_another_file_and_is_not_quoted(tmp_path: Path) -> None:
    path = tmp_path / "credentials.yaml"
    path.write_text("hostile_fixture_key_id: AKIAHOSTILEFIXTURE\nhostile_fixture_secret: s3cr3t-fixture\n")
    with pytest.raises(ConfigFileError) as caught:
        load_yaml_model(path, Scene)
    assert str(caught.value) == (
        f"{path}:1:1: none of its 2 top-level keys is one this file takes (allowed: items, rate_hz, title); "
        "is it the right file?"
    )


def test_a_misspelt_key_beside_no_right_one_still_gets_its_suggestion() -> None:
    assert "did you mean 'rate_hz'?" in str(_error("rate_hz_: 1\n"))
    assert "unknown key 'colour'" in str(_error("rate_hz: 1\ncolour: red\n"))
