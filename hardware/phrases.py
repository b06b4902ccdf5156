"""When a person script's `robot_says` counts as said: the one rule the simulated person hears by and `check` warns by.

A phrase is heard when its words come, in its order and next to each other, anywhere in what the robot starts
saying. Case, punctuation, extra spaces and apostrophes do not count (`don't` is `dont`), and words are whole
(letters and digits; `_` and `-` part them): `take the cup` is heard in "Here you are, please TAKE the cup!",
`please take it` is not (the words after `take` differ), and `take` is not heard in "a mistake".

Before a run a tree's text is known only in part where a `${key}` a node writes fills it in: `ANY_WORDS` stands
for such a part, which may be any words or none. A phrase may be said by such a text when it can be laid over it
with at least one of its words on the written words (a text that is all unknown may say anything).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from functools import lru_cache
from typing import Final


class AnyWords:
    """A part of a text that is not known before the run (a `${key}` a node writes): any words, or none."""

    def __repr__(self) -> str:
        return "ANY_WORDS"


ANY_WORDS: Final = AnyWords()
SpeechPart = str | AnyWords
# What the robot says: a text, or, before the run, its known parts and `ANY_WORDS` in their order.
Speech = str | Sequence[SpeechPart]

_WORD = re.compile(r"[^\W_]+")  # letters and digits
_APOSTROPHES = re.compile(r"['\u2018\u2019\u02bc]")
_WORD_CHARACTER = re.compile(r"[^\W_]")


@lru_cache(maxsize=1024)
def spoken_words(text: str) -> tuple[str, ...]:
    """The words of a text as the rule compares them: lower case, apostrophes dropped, everything else a gap."""
    return tuple(_WORD.findall(_APOSTROPHES.sub("", text.casefold())))


def phrase_is_said(phrase: str, speech: Speech) -> bool:
    """Whether the robot saying `speech` says `phrase` (the module's rule); a phrase without words is never said."""
    wanted = spoken_words(phrase)
    tokens = _tokens([speech] if isinstance(speech, str) else speech)
    if not wanted:
        return False
    if not any(isinstance(token, str) for token in tokens):
        return bool(tokens)  # all of it unknown: it may say anything
    for at, token in enumerate(tokens):
        for index, word in enumerate(wanted):
            on_after = token == word and _fits(wanted[index + 1 :], tokens[at + 1 :])
            if on_after and _fits(wanted[:index][::-1], tokens[:at][::-1]):
                return True
    return False


def _fits(words: Sequence[str], tokens: Sequence[str | AnyWords]) -> bool:
    """Whether `words` run on from the start of `tokens`; an unknown part may hold all that is left of them."""
    for at, word in enumerate(words):
        if at >= len(tokens):
            return False
        token = tokens[at]
        if isinstance(token, AnyWords):
            return True
        if token != word:
            return False
    return True


def joined_parts(parts: Sequence[SpeechPart]) -> list[SpeechPart]:
    """The parts with each run of known text made one text (a filled-in `${key}` and the text around it)."""
    joined: list[SpeechPart] = []
    for part in parts:
        if isinstance(part, str) and joined and isinstance(joined[-1], str):
            joined[-1] += part
        else:
            joined.append(part)
    return joined


def _tokens(parts: Sequence[SpeechPart]) -> list[str | AnyWords]:
    """The words of a text's parts with one `ANY_WORDS` for each run of unknown parts; a word written against an
    unknown part (`${count}th`) is part of it, since the filled-in value may change it."""
    parts = joined_parts(parts)
    tokens: list[str | AnyWords] = []
    for index, part in enumerate(parts):
        if isinstance(part, AnyWords):
            if not tokens or not isinstance(tokens[-1], AnyWords):
                tokens.append(ANY_WORDS)
            continue
        cleaned = _APOSTROPHES.sub("", part.casefold())
        words = list(spoken_words(part))
        if words and index > 0 and isinstance(parts[index - 1], AnyWords) and _WORD_CHARACTER.match(cleaned[:1]):
            words = words[1:]
        following = parts[index + 1] if index + 1 < len(parts) else None
        if words and isinstance(following, AnyWords) and _WORD_CHARACTER.match(cleaned[-1:]):
            words = words[:-1]
        tokens.extend(words)
    return tokens
