"""When a person script's `robot_says` counts as said: words in order and next to each other, case, punctuation,
spaces and apostrophes aside; parts of a text only known at run time may be any words."""

from __future__ import annotations

import pytest

from nicol.hardware.phrases import ANY_WORDS, phrase_is_said, spoken_words

OFFER = "Here you are, please take the cup."


@pytest.mark.parametrize(
    "phrase",
    ["take the cup", "TAKE THE CUP!", "Here you are please", "here   you, are", "cup", "please take the cup.", OFFER],
)
def test_a_phrase_is_heard_whatever_its_case_punctuation_and_spaces(phrase: str) -> None:
    assert phrase_is_said(phrase, OFFER)


@pytest.mark.parametrize(
    "phrase",
    [
        "please take it",
        "take cup",
        "cup the take",
        "the cup please",
        "tak",
        "mistake",
        "here you are, please take the mug",
    ],
)
def test_a_phrase_is_its_words_in_order_next_to_each_other_and_whole(phrase: str) -> None:
    assert not phrase_is_said(phrase, OFFER)
    assert not phrase_is_said("take", "That was a mistake.")


def test_apostrophes_underscores_and_hyphens() -> None:
    assert phrase_is_said("don't drop it", "Please, dont drop it!")
    assert phrase_is_said("dont drop it", "Please, don\u2019t drop it!")
    assert phrase_is_said("grasp object", "I see the grasp_object.")
    assert phrase_is_said("left hand", "Take it with your left-hand.")
    assert spoken_words("Don't, PLEASE!  3.5 m") == ("dont", "please", "3", "5", "m")


def test_a_phrase_without_words_is_never_said() -> None:
    assert not phrase_is_said("...", OFFER)
    assert not phrase_is_said("", OFFER)


def test_a_part_unknown_before_the_run_may_be_any_words_but_the_phrase_must_touch_the_written_ones() -> None:
    asked = ["You asked for the ", ANY_WORDS, "."]  # say: "You asked for the ${wanted_words}."
    assert phrase_is_said("asked for the", asked)
    assert phrase_is_said("for the red cup", asked)  # `red cup` may be the filled-in value
    assert not phrase_is_said("you for the", asked)
    assert not phrase_is_said("red cup", asked)  # all of it in the unknown part: not what the tree is known to say
    rounds = ["Round ", ANY_WORDS, " of 3."]
    assert phrase_is_said("round 2 of 3", rounds)
    assert phrase_is_said("of 3", rounds)
    assert not phrase_is_said("of 4", rounds)


def test_a_word_written_against_an_unknown_part_belongs_to_it() -> None:
    ordinal = ["The ", ANY_WORDS, "th try."]  # "${count}th": the value and `th` make one word
    assert phrase_is_said("the 4th try", ordinal)
    assert phrase_is_said("4th try", ordinal)  # `th` alone is not a word of it
    assert not phrase_is_said("4th attempt", ordinal)


def test_a_text_all_unknown_may_say_anything_and_nothing_says_nothing() -> None:
    assert phrase_is_said("please take it", [ANY_WORDS])
    assert not phrase_is_said("please take it", [])
    assert not phrase_is_said("please take it", "")


def test_known_parts_side_by_side_read_as_one_text() -> None:
    assert phrase_is_said("the 4th try", ["The ", "4", "th try."])  # "${count}th" with count known: 4
    assert not phrase_is_said("4 th", ["The ", "4", "th try."])
