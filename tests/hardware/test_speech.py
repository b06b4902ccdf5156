"""Speech that no synthesiser times lasts as long as the one estimate says, on the sim and in the emulated room."""

from __future__ import annotations

import pytest

from nicol.hardware.emulated.emulated_time import EmulatedTime
from nicol.hardware.emulated.robot import TimedSpeaker
from nicol.hardware.speech import SPEECH_PAUSE_S, estimated_speech_duration_s


def test_the_estimate_is_a_pause_and_the_words_at_the_pace() -> None:
    assert estimated_speech_duration_s("hello there, friend", 120.0) == pytest.approx(SPEECH_PAUSE_S + 1.5)
    assert estimated_speech_duration_s("...") == SPEECH_PAUSE_S  # no words: only the pause


def test_the_emulated_room_speaks_for_the_estimated_time() -> None:
    time = EmulatedTime()
    speaker = TimedSpeaker(time)
    handle = speaker.say("Please take the cup.")
    assert handle.sent.duration_s == pytest.approx(estimated_speech_duration_s("Please take the cup."))
    time.advance(handle.sent.duration_s)
    speaker.tick(time.now_s())
    assert handle.succeeded
