"""The real speaker with pyttsx3 on espeak-ng, playing through stand-in player programs (no sound card here)."""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from nicol.hardware.commands import CommandStatus
from nicol.hardware.real.speaker import RealSpeaker, RealSpeakerConfig, SpeakerUnavailableError
from nicol.hardware.speech import (
    EspeakNgSynthesizer,
    Pyttsx3Synthesizer,
    SpeechEngineMissingError,
    SpeechError,
    SpokenUtterance,
    VoiceConfig,
    read_wav,
)

WAIT_S = 20.0  # bound on waiting for the worker thread; it normally needs a few tens of milliseconds
CHECK_WAV_AND_EXIT = (sys.executable, "-c", "import sys, wave; assert wave.open(sys.argv[1]).getnframes() > 0")
PLAY_UNTIL_STOPPED = (sys.executable, "-c", "import signal; signal.pause()")
BROKEN_PLAYER = (sys.executable, "-c", "import sys; sys.stderr.write('no sound card'); sys.exit(3)")


class Events:
    """Collects the speaker's events; `wait_for` blocks (bounded) until one of a kind has come."""

    def __init__(self) -> None:
        self.kinds: list[str] = []
        self._seen: dict[str, threading.Event] = {}
        self._lock = threading.Lock()

    def __call__(self, kind: str, text: str) -> None:
        with self._lock:
            self.kinds.append(kind)
            self._seen.setdefault(kind, threading.Event()).set()

    def wait_for(self, kind: str) -> bool:
        with self._lock:
            event = self._seen.setdefault(kind, threading.Event())
        return event.wait(WAIT_S)


@pytest.fixture
def events() -> Events:
    return Events()


@contextlib.contextmanager
def _speaker(player: tuple[str, ...], events: Events, wav_dir: Path | None = None) -> Iterator[RealSpeaker]:
    """A speaker that is always closed, so a failing test leaves no player process behind."""
    speaker = RealSpeaker(RealSpeakerConfig(player_command=player, keep_wav_dir=wav_dir), listener=events)
    try:
        yield speaker
    finally:
        speaker.close()


def test_say_returns_at_once_and_succeeds_when_the_player_has_played_the_wav(events: Events, tmp_path: Path) -> None:
    with _speaker(CHECK_WAV_AND_EXIT, events, tmp_path) as speaker:
        handle = speaker.say("Hello, I am NICOL")
        assert speaker.wait(WAIT_S)
        assert handle.status is CommandStatus.SUCCEEDED, handle.reason
        utterance = handle.sent
        assert isinstance(utterance, SpokenUtterance) and utterance.wav_path == tmp_path / "say_001.wav"
        audio = read_wav(utterance.wav_path)
        assert audio.peak > 3000 and utterance.duration_s == pytest.approx(audio.duration_s)
        assert events.kinds == ["speech_started", "speech_finished"]


def test_stop_ends_the_player_mid_sentence(events: Events) -> None:
    with _speaker(PLAY_UNTIL_STOPPED, events) as speaker:
        handle = speaker.say("This sentence is long enough to be cut off before its end.")
        assert events.wait_for("speech_started")
        assert not handle.done
        speaker.stop()
        assert speaker.wait(WAIT_S)
        assert handle.status is CommandStatus.CANCELLED and handle.reason == "stopped mid-sentence"
        assert events.kinds == ["speech_started", "speech_stopped"]


def test_a_new_utterance_cuts_off_the_last(events: Events) -> None:
    with _speaker(PLAY_UNTIL_STOPPED, events) as speaker:
        first = speaker.say("First.")
        assert events.wait_for("speech_started")
        second = speaker.say("Second.")
        assert first.status is CommandStatus.CANCELLED and not second.done


def test_a_failing_player_fails_the_utterance_with_its_message(events: Events) -> None:
    with _speaker(BROKEN_PLAYER, events) as speaker:
        handle = speaker.say("Can you hear me?")
        assert speaker.wait(WAIT_S)
        assert handle.status is CommandStatus.FAILED and "no sound card" in handle.reason and "code 3" in handle.reason


def test_a_hung_player_is_ended_and_fails_the_utterance(events: Events) -> None:
    ticks = iter(range(0, 10_000, 100))  # every look at the clock is 100 s later: the player overruns at once
    config = RealSpeakerConfig(player_command=PLAY_UNTIL_STOPPED)
    speaker = RealSpeaker(config, listener=events, now_s=lambda: float(next(ticks)))
    try:
        handle = speaker.say("Is anybody there?")
        assert speaker.wait(WAIT_S)
        assert handle.status is CommandStatus.FAILED and "still playing" in handle.reason
        assert events.kinds == ["speech_started", "speech_failed"]
    finally:
        speaker.close()


def test_a_missing_player_is_refused_with_what_to_install() -> None:
    with pytest.raises(SpeakerUnavailableError, match="alsa-utils"):
        RealSpeaker(RealSpeakerConfig(player_command=("no-such-player-nicol",)))


def test_missing_espeak_ng_is_refused_with_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import pyttsx3

    def no_library(driver_name: str | None = None, debug: bool = False) -> object:
        raise OSError("libespeak-ng.so.1: cannot open shared object file: No such file or directory")

    monkeypatch.setattr(pyttsx3, "init", no_library)
    with pytest.raises(SpeechEngineMissingError, match=r"apt-get install espeak-ng") as refused:
        RealSpeaker(RealSpeakerConfig(player_command=CHECK_WAV_AND_EXIT))
    assert "libespeak-ng.so.1" in str(refused.value)


def test_an_unknown_voice_is_refused_by_field() -> None:
    with pytest.raises(SpeechError, match="voice: espeak-ng has no voice 'klingon'"):
        Pyttsx3Synthesizer(VoiceConfig(voice="klingon"))


def test_pyttsx3_and_the_command_line_speak_alike_for_one_voice(tmp_path: Path) -> None:
    voice = VoiceConfig(voice="en", rate_wpm=175, volume=0.8)
    text = "Please hand me the red cup."
    through_pyttsx3 = Pyttsx3Synthesizer(voice).synthesize_to_file(text, tmp_path / "pyttsx3.wav")
    through_cli = EspeakNgSynthesizer(voice).synthesize_to_file(text, tmp_path / "cli.wav")
    assert through_pyttsx3.sample_rate_hz == through_cli.sample_rate_hz == 22050
    assert through_pyttsx3.duration_s == pytest.approx(through_cli.duration_s, rel=0.1)
    faster = EspeakNgSynthesizer(voice.model_copy(update={"rate_wpm": 300})).synthesize_to_file(
        text, tmp_path / "fast.wav"
    )
    assert faster.duration_s < 0.75 * through_cli.duration_s  # the rate really reaches the engine


def test_each_synthesizer_speaks_at_its_own_rate_whatever_came_before(tmp_path: Path) -> None:
    durations = []
    for rate in (150, 220, 150):
        synthesizer = Pyttsx3Synthesizer(VoiceConfig(rate_wpm=rate))
        durations.append(
            synthesizer.synthesize_to_file("Hello there, how are you today", tmp_path / f"{rate}.wav").duration_s
        )
    assert durations[1] < 0.8 * durations[0] and abs(durations[2] - durations[0]) < 0.05
