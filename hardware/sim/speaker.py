"""The sim speaker: each utterance synthesised to a WAV file, whose length decides when "say" ends on the sim clock.

The files (`say_001.wav`, `say_002.wav`, ... in the configured folder) let a run be listened to afterwards; an
utterance stopped mid-sentence is cut in its file where it stopped. Without espeak-ng the speaker still works on a
duration estimated from the text, and says so once. Synthesis runs inside `say()` (milliseconds per sentence): like
the inline executor, that keeps a sim run the same tick for tick.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import Speaker, Utterance
from nicol.hardware.sim.config import SpeakerConfig
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.speech import (
    ESPEAK_NG_INSTALL_HINT,
    EspeakNgSynthesizer,
    Speech,
    SpeechEngineMissingError,
    SpokenUtterance,
    estimated_speech_duration_s,
    read_wav,
    write_wav,
)

log = logging.getLogger("nicol.speech")


class SimSpeaker(Speaker):
    """Speech on the sim clock: the handle succeeds once the utterance's audio has played out in sim time."""

    def __init__(self, world: SimWorld, config: SpeakerConfig | None = None) -> None:
        self.world = world
        self.config = config or SpeakerConfig()
        self._synthesizer: EspeakNgSynthesizer | None
        try:
            self._synthesizer = EspeakNgSynthesizer(self.config.voice)
        except SpeechEngineMissingError:
            self._synthesizer = None
        self._warned = False
        self._handle: CommandHandle[Utterance] | None = None
        self._started_s = 0.0
        self.spoken: list[SpokenUtterance] = []
        world.add_controller(self._tick, after_physics=True)

    @property
    def synthesizes(self) -> bool:
        """True when espeak-ng renders the speech; False when durations are estimated."""
        return self._synthesizer is not None

    def _start(self, text: str) -> CommandHandle[Utterance]:
        utterance = self._render(text, len(self.spoken) + 1)
        handle: CommandHandle[Utterance] = CommandHandle(f"say {text!r}", utterance, on_cancel=self._cut)
        self._handle = handle
        self._started_s = self.world.time_s
        self.spoken.append(utterance)
        self.world.emit("robot_said", "speaker", text)
        if utterance.duration_s <= 0.0:
            handle.succeed()
        return handle

    def _render(self, text: str, number: int) -> SpokenUtterance:
        synthesizer = self._synthesizer
        if synthesizer is None:
            if not self._warned:
                log.warning(
                    "espeak-ng is not installed: the sim speaker writes no audio and estimates how long speech "
                    "takes from the text; %s",
                    ESPEAK_NG_INSTALL_HINT,
                )
                self._warned = True
            rate = float(self.config.voice.rate_wpm)
            return SpokenUtterance(text, estimated_speech_duration_s(text, rate), None, synthesized=False)
        folder = self.config.wav_dir
        if folder is None:
            with tempfile.TemporaryDirectory() as scratch:
                speech = synthesizer.synthesize_to_file(text, Path(scratch) / "say.wav")
            return SpokenUtterance(text, speech.duration_s, None)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"say_{number:03d}.wav"
        speech = synthesizer.synthesize_to_file(text, path)
        return SpokenUtterance(text, speech.duration_s, path)

    def _cut(self) -> None:
        handle = self._handle
        assert handle is not None
        spoken_s = self.world.time_s - self._started_s
        sent = handle.sent
        self.world.emit("speech_stopped", "speaker", f"{sent.text!r} after {spoken_s:.2f} of {sent.duration_s:.2f} s")
        if isinstance(sent, SpokenUtterance) and sent.wav_path is not None:
            speech = read_wav(sent.wav_path)
            kept = max(0, min(len(speech.samples), round(spoken_s * speech.sample_rate_hz)))
            write_wav(sent.wav_path, Speech(speech.samples[:kept], speech.sample_rate_hz))

    def _tick(self, dt: float) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        duration = handle.sent.duration_s
        elapsed = self.world.time_s - self._started_s
        handle.set_progress(elapsed / duration)
        if elapsed >= duration - 1e-9:
            handle.succeed()
            self.world.emit("speech_finished", "speaker", handle.sent.text)
