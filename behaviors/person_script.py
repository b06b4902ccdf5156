"""The simulated person's script against the tree: a `robot_says` phrase the tree never says is a warning.

A person who waits for words the robot never says does nothing, and the trial fails for a reason far from the
mistake ("not taken"). So `check` (and every load) compares each `robot_says` with every text the tree's speaking
nodes can say, by the rule the simulated person hears by (`nicol.hardware.phrases`). A `${key}` (or a whole `$key`)
is the key's starting value from the file's `blackboard:` where no node writes the key; otherwise it may be any
words. What an operator says at the console cannot be known before the run, so the warning says so.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from nicol.behaviors.context import format_value
from nicol.behaviors.specs import BLACKBOARD_REF, NodeParams, NodeSpec, TextKey, parse_text, text_fields
from nicol.config.loader import ConfigIssue, SourceMap
from nicol.hardware.phrases import ANY_WORDS, SpeechPart, joined_parts, phrase_is_said, spoken_words
from nicol.hardware.world import PersonConfig

SPEAKING_CUE = "utterance"  # the cue of a node that says its text aloud (`say`)
SHOWN_TEXTS = 3  # texts the warning quotes, the closest to the phrase first
SUGGESTION_CUTOFF = 0.6
_CLAUSE_END = re.compile(r"[.,;:!?]")


class TreeNode(Protocol):
    """A checked node of the tree, as the loader's `NodeDef` is."""

    @property
    def spec(self) -> NodeSpec: ...

    @property
    def params(self) -> NodeParams: ...


@dataclass(frozen=True)
class TreeText:
    """One text a speaking node can say: as written, and as the phrase rule reads it before the run."""

    written: str
    speech: tuple[SpeechPart, ...]


def tree_texts(tree: Iterable[TreeNode], blackboard: Mapping[str, Any]) -> list[TreeText]:
    """Every text the tree's speaking nodes can say (each once, in tree order), `${key}` filled in where known."""
    nodes = list(tree)
    written_keys = {key for node in nodes for key in node.spec.writes(node.params)}
    known = {key: value for key, value in blackboard.items() if key not in written_keys}
    found: dict[str, TreeText] = {}
    for node in nodes:
        if node.spec.cue != SPEAKING_CUE:
            continue
        for name in text_fields(type(node.params)):
            text = getattr(node.params, name)
            if isinstance(text, str) and text not in found:
                found[text] = TreeText(text, _speech(text, known))
    return list(found.values())


def _speech(text: str, known: Mapping[str, Any]) -> tuple[SpeechPart, ...]:
    whole = BLACKBOARD_REF.match(text)
    if whole:
        key = whole.group(1)
        return (format_value(known[key]),) if key in known else (ANY_WORDS,)
    try:
        parts = parse_text(text)
    except ValueError:  # refused by the text check already
        return (text,)
    filled = [
        (format_value(known[part.key]) if part.key in known else ANY_WORDS) if isinstance(part, TextKey) else part
        for part in parts
    ]
    return tuple(joined_parts(filled))


def person_script_warnings(
    person: PersonConfig | None, tree: Iterable[TreeNode], blackboard: Mapping[str, Any], source_map: SourceMap
) -> list[ConfigIssue]:
    """One warning for each `robot_says` of the person's script that nothing the tree's nodes (all of them, every
    branch) say would match."""
    if person is None or not person.enabled:
        return []
    texts = tree_texts(tree, blackboard)
    warnings = []
    for index, step in enumerate(person.script):
        phrase = step.robot_says
        if phrase is None or any(phrase_is_said(phrase, text.speech) for text in texts):
            continue
        path = ("world", "person", "script", index, "robot_says")
        warnings.append(source_map.issue(path, _message(phrase, texts)))
    return warnings


def _message(phrase: str, texts: list[TreeText]) -> str:
    if texts:
        closest = sorted(texts, key=lambda text: -_similarity(phrase, text.written))
        quoted = ", ".join(repr(text.written) for text in closest[:SHOWN_TEXTS])
        more = f" and {len(texts) - SHOWN_TEXTS} more" if len(texts) > SHOWN_TEXTS else ""
        said = f"it says: {quoted}{more}"
    else:
        said = "it has no `say` node"
    return (
        f"{phrase!r} matches nothing the tree says ({said}); only an operator's `say` could{_suggestion(phrase, texts)}"
    )


def _similarity(phrase: str, text: str) -> float:
    return difflib.SequenceMatcher(None, " ".join(spoken_words(phrase)), " ".join(spoken_words(text))).ratio()


def _suggestion(phrase: str, texts: list[TreeText]) -> str:
    """`; did you mean 'x'?` for the closest run of words the tree says that ends a clause, else nothing."""
    wanted = " ".join(spoken_words(phrase))
    longest = len(spoken_words(phrase)) + 2
    candidates = {" ".join(words) for text in texts for words in _clause_endings(text.speech, longest)}
    close = difflib.get_close_matches(wanted, sorted(candidates), n=1, cutoff=SUGGESTION_CUTOFF)
    return f"; did you mean {close[0]!r}?" if close else ""


def _clause_endings(speech: tuple[SpeechPart, ...], longest: int) -> Iterator[tuple[str, ...]]:
    """Runs of up to `longest` words of the known parts that end where a clause does (a full stop, a comma, the
    part's end): what a person would copy from the line as its phrase."""
    for part in speech:
        if not isinstance(part, str):
            continue
        for clause in _CLAUSE_END.split(part):
            words = spoken_words(clause)
            for length in range(1, min(longest, len(words)) + 1):
                yield words[-length:]
