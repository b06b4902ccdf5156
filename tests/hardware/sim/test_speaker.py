"""The sim speaker: real espeak-ng audio per utterance, completion on the sim clock, stopping, and the fallback."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from nicol.hardware import speech
from nicol.hardware.commands import CommandStatus
from nicol.hardware.errors import CommandError
from nicol.hardware.sim.config import SpeakerConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.sim.speaker import SimSpeaker
from nicol.hardware.speech import SpokenUtterance, estimated_speech_duration_s, read_wav

from .conftest import small_config

GREETING = "Hello, I am NICOL"
TICK_S = 0.05


@pytest.fixture
def recording_robot(tmp_path: Path) -> Iterator[SimRobot]:
    config = small_config(speaker=SpeakerConfig(wav_dir=tmp_path / "speech"))
    with SimRobot(config) as robot:
        yield robot


def _speaker(robot: SimRobot) -> SimSpeaker:
    assert isinstance(robot.speaker, SimSpeaker)
    return robot.speaker


def test_speech_completes_on_the_sim_clock_when_its_wav_has_played(recording_robot: SimRobot) -> None:
    robot = recording_robot
    started_s = robot.clock.now_s()
    handle = robot.speaker.say(GREETING)
    utterance = handle.sent
    assert isinstance(utterance, SpokenUtterance) and utterance.wav_path is not None and utterance.synthesized
    wav_s = read_wav(utterance.wav_path).duration_s
    assert utterance.duration_s == pytest.approx(wav_s)
    while not handle.done:
        before_s = robot.clock.now_s()
        robot.world.step()
        if not handle.done:
            assert robot.clock.now_s() - started_s < wav_s + 1e-9
    assert handle.succeeded
    # done on the first physics step at or after the audio's end, not a tick later
    assert before_s - started_s < wav_s <= robot.clock.now_s() - started_s + 1e-9
    assert [event.kind for event in robot.world.events if event.subject == "speaker"] == [
        "robot_said",
        "speech_finished",
    ]


def test_each_utterance_is_a_numbered_wav_of_real_deterministic_audio(recording_robot: SimRobot) -> None:
    robot = recording_robot
    first = robot.speaker.say(GREETING)
    robot.clock.advance(first.sent.duration_s + TICK_S)
    second = robot.speaker.say(GREETING)
    paths = [handle.sent.wav_path for handle in (first, second) if isinstance(handle.sent, SpokenUtterance)]
    assert [path.name for path in paths if path is not None] == ["say_001.wav", "say_002.wav"]
    sounds = [read_wav(path) for path in paths if path is not None]
    audio = sounds[0]
    assert audio.sample_rate_hz == 22050  # espeak-ng's native rate
    assert audio.peak > 3000  # speech, not silence
    loud = np.abs(audio.samples.astype(np.int32)) > 500
    assert 0.2 < loud.mean() < 0.95  # voiced sounds and pauses between them
    estimate_s = estimated_speech_duration_s(GREETING)
    assert 0.5 * estimate_s < audio.duration_s < 2.0 * estimate_s
    assert np.array_equal(sounds[0].samples, sounds[1].samples)  # the same text sounds the same every run


def test_a_cancelled_utterance_stops_and_its_wav_is_cut_where_it_stopped(recording_robot: SimRobot) -> None:
    robot = recording_robot
    handle = robot.speaker.say("Here you are, please take the cup from my hand.")
    full_s = handle.sent.duration_s
    robot.clock.advance(0.5)
    robot.speaker.stop()
    assert handle.status is CommandStatus.CANCELLED and handle.reason == "stopped mid-sentence"
    robot.clock.advance(full_s)
    assert handle.status is CommandStatus.CANCELLED  # the tick does not finish a stopped utterance
    stopped = [event for event in robot.world.events if event.kind == "speech_stopped"]
    assert len(stopped) == 1 and "after 0.50" in stopped[0].detail
    assert isinstance(handle.sent, SpokenUtterance) and handle.sent.wav_path is not None
    assert read_wav(handle.sent.wav_path).duration_s == pytest.approx(0.5, abs=0.01)
    assert not any(event.kind == "speech_finished" for event in robot.world.events)


def test_a_new_utterance_cuts_off_the_one_playing(recording_robot: SimRobot) -> None:
    first = recording_robot.speaker.say("One moment please, I am thinking about it.")
    second = recording_robot.speaker.say("Done.")
    assert first.status is CommandStatus.CANCELLED and not second.done


def test_without_espeak_ng_speech_runs_on_an_estimate_and_says_so_once(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.setattr(speech, "ESPEAK_NG_COMMAND", "espeak-ng-not-installed")
    config = small_config(speaker=SpeakerConfig(wav_dir=tmp_path / "speech"))
    with caplog.at_level(logging.WARNING, logger="nicol.speech"), SimRobot(config) as robot:
        assert not _speaker(robot).synthesizes
        handle = robot.speaker.say(GREETING)
        expected_s = estimated_speech_duration_s(GREETING, 150.0)
        assert handle.sent.duration_s == pytest.approx(expected_s)
        robot.clock.advance(expected_s - 0.1)
        assert not handle.done
        robot.clock.advance(0.1 + robot.config.timestep_s)
        assert handle.succeeded
        robot.speaker.say("And again.")
    warnings = [record for record in caplog.records if "espeak-ng is not installed" in record.getMessage()]
    assert len(warnings) == 1 and "apt-get install espeak-ng" in warnings[0].getMessage()
    assert not (tmp_path / "speech").exists()


def test_empty_text_is_refused(recording_robot: SimRobot) -> None:
    with pytest.raises(CommandError, match="needs some text"):
        recording_robot.speaker.say("  ")
