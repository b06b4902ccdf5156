"""`run --show` and `show --out`: one line per status change off a terminal, and pictures with clean labels."""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest
from PIL import Image
from rich.console import Console

from nicol.app import scenario_commands
from nicol.app.cli import main
from nicol.app.tree_display import tree_text
from nicol.behaviors.scenario import load_scenario

LINE = re.compile(
    r"^ *\d+\.\d\d s  (?P<node>.+): (?P<status>running|success|failure|interrupted)(?: \((?P<why>.+)\))?$"
)
ANSI = re.compile(r"\x1b\[[0-9;]*m")
SVG = "{http://www.w3.org/2000/svg}"
# What py_trees' own displays and decorators print: symbols, status marks and bookkeeping.
PY_TREES_WORDS = (
    "{-}",
    "-->",
    "-^-",
    "[o]",
    "/_/",
    "[✓]",
    "[✕]",
    "[*]",
    "success -> failure",
    "[status:",
    "failure is running",
    "pastafarianism",
)

REPEATED = """\
scenario: greeting twice
tree:
  sequence:
    - sequence: [{say: Hello}, {wait: 0.1}]
    - sequence: [{say: Hello}, {wait: 0.1}]
    - name: 'she said "hi" \\ left'
      selector:
        - inverter: {child: {succeed: {}}}
        - retry: {attempts: 2, child: {fail: no luck}}
        - repeat: {times: 2, child: {fail: never twice}}
        - {name: "two\\nlines", fail: said on two lines}
        - note: done
"""


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _run_shown(tmp_path: Path, path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    code = main(["run", str(path), "--show", "--out-dir", str(tmp_path / "out")])
    out = ANSI.sub("", capsys.readouterr().out).splitlines()
    return code, [line for line in out if LINE.match(line)]


def test_show_without_a_terminal_prints_one_line_per_status_change(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, "scenario: shown\ntree:\n  sequence: [{wait: 0.1}, {note: hi}]\n")
    code, lines = _run_shown(tmp_path, path, capsys)
    assert code == 0
    changes = [(match["node"], match["status"]) for match in map(LINE.match, lines) if match]
    assert changes == [
        ("sequence", "running"),
        ("wait 0.1", "running"),
        ("wait 0.1", "success"),
        ("note 'hi'", "success"),
        ("sequence", "success"),
    ]
    assert lines[0].split(" s ")[0].strip() == "0.00" and lines[2].split(" s ")[0].strip() == "0.10"


def test_show_says_the_words_a_say_node_said_beside_its_template(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = 'scenario: shown\nblackboard: {who: Ada}\ntree:\n  sequence: [{say: "Hi ${who}."}, {say: Bye.}]\n'
    code, lines = _run_shown(tmp_path, _write(tmp_path, text), capsys)
    assert code == 0
    ended = {match["node"]: match["why"] for match in map(LINE.match, lines) if match and match["status"] == "success"}
    assert ended["say 'Hi ${who}.'"] == "said 'Hi Ada.'"
    assert ended["say 'Bye.'"] is None  # its label shows its words already


def test_show_gives_the_reason_of_a_failure_and_none_of_py_trees_messages(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", str(_write(tmp_path, REPEATED)), "--show", "--out-dir", str(tmp_path / "out")])
    out = ANSI.sub("", capsys.readouterr().out)  # (the summary table is coloured where FORCE_COLOR is set)
    assert code == 0
    assert not [word for word in PY_TREES_WORDS if word in out], out
    body = [line for line in out.splitlines() if line.strip() and not line.startswith(("running ", "greeting"))]
    shown = [line for line in body if not line.startswith(("┌", "│", "└", "├"))]  # the summary table
    assert all(LINE.match(line) for line in shown), shown
    failures = {
        match["node"]: match["why"] for match in map(LINE.match, shown) if match and match["status"] == "failure"
    }
    assert failures["fail 'no luck'"] == "no luck"
    assert failures["retry"] == "all 2 attempts failed: no luck"  # the project's retry, with its child's reason
    assert failures["inverter"] == "succeed succeeded (inverted)"
    assert failures["repeat"] == "failed after 0 of 2: never twice"  # the project's repeat, with the reason
    assert failures["two lines"] == "said on two lines"  # a name over two lines still makes one line


def test_show_on_a_terminal_draws_the_tree_in_place_opened_only_where_it_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    screen = _Terminal()
    terminal = Console(file=screen, force_terminal=True, width=100, height=30, color_system=None)
    monkeypatch.setattr(scenario_commands, "_console", terminal)
    path = _write(tmp_path, REPEATED)
    assert main(["run", str(path), "--show", "--out-dir", str(tmp_path / "out")]) == 0
    text = screen.getvalue()
    assert "greeting twice" in text and "sequence  running" in text and "say 'Hello'  success" in text
    assert not [word for word in PY_TREES_WORDS if word in text]
    assert " 0.00 s  sequence: running" in text  # the lines still come, above the tree


def _svg_texts(path: Path) -> tuple[str, list[str]]:
    root = ElementTree.parse(path).getroot()
    title = root.find(f"{SVG}g/{SVG}title")
    assert title is not None and title.text is not None
    texts = [element.text or "" for element in root.iter(f"{SVG}text")]
    return title.text, texts


def test_pictures_have_clean_labels_unique_ids_and_the_scenario_as_title(tmp_path: Path) -> None:
    path = _write(tmp_path, REPEATED)
    for suffix in (".dot", ".svg", ".png", ".txt"):
        assert main(["show", str(path), "--out", str(tmp_path / f"tree{suffix}")]) == 0
    expected = [node.label for node in load_scenario(path).nodes()]
    dot = (tmp_path / "tree.dot").read_text(encoding="utf-8")
    assert dot.startswith('digraph "greeting twice" {')
    ids = re.findall(r"^(\w+) \[label=", dot, flags=re.MULTILINE)
    assert len(set(ids)) == len(ids) == len(expected)
    assert len(re.findall(r"^\w+ -> \w+", dot, flags=re.MULTILINE)) == len(expected) - 1
    title, texts = _svg_texts(tmp_path / "tree.svg")
    assert title == "greeting twice" and texts[0] == "greeting twice"
    labels = texts[1:]
    assert labels.count("sequence") == 3 and labels.count("say 'Hello'") == 2 and labels.count("wait 0.1") == 2
    assert 'she said "hi" \\ left' in labels  # quotes and backslashes as written
    assert "retry attempts=2" in labels  # a bare type shows the parameters it was given
    assert not [label for label in labels if "*" in label or not label.isascii()]
    picture = Image.open(tmp_path / "tree.png")
    picture.load()
    assert picture.width > 200 and picture.height > 100
    text = (tmp_path / "tree.txt").read_text(encoding="utf-8")
    assert text.splitlines()[0] == "greeting twice" and 'she said "hi" \\ left  (selector)' in text
    assert text == tree_text(load_scenario(path))


def test_a_picture_that_cannot_be_written_is_one_line_naming_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, "scenario: ok\ntree: {wait: 0.1}\n")
    (tmp_path / "taken.svg").mkdir()
    assert main(["show", str(path), "--out", str(tmp_path / "taken.svg")]) == 2
    err = capsys.readouterr().err
    assert "--out: cannot write" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["show", str(path), "--out", str(tmp_path / "tree.jpg")]) == 2
    assert "cannot draw to .jpg" in capsys.readouterr().err


def test_show_blames_the_failure_that_ended_the_parent_not_one_a_selector_recovered_from(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = """\
scenario: recovered and not
tree:
  name: together
  parallel:
    policy: all
    children:
      - {fail: the real cause}
      - selector: [{fail: recovered from}, {succeed: {}}]
"""
    code, lines = _run_shown(tmp_path, _write(tmp_path, text), capsys)
    assert code == 1
    failures = {
        match["node"]: match["why"] for match in map(LINE.match, lines) if match and match["status"] == "failure"
    }
    assert failures["together"] == "the real cause", lines


MAX_PAGE_WIDTH_PX = 2000  # a picture this wide still reads when scaled to a page's width


@pytest.mark.parametrize("scenario", sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.yaml")))
def test_every_shipped_scenarios_tree_fits_a_page(scenario: Path, tmp_path: Path) -> None:
    out = tmp_path / "tree.png"
    assert main(["show", str(scenario), "--out", str(out)]) == 0
    picture = Image.open(out)
    assert picture.width <= MAX_PAGE_WIDTH_PX, picture.size
    assert 1 / 3 <= picture.width / picture.height <= 3, picture.size  # neither a strip nor a column
