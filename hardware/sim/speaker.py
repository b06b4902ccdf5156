"""The sim speaker: speech on the sim clock, so "say" completes when the utterance's time has passed."""

from __future__ import annotations

import re

from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError
from nicol.hardware.interfaces import Speaker, Utterance
from nicol.hardware.sim.world import SimWorld

SPEECH_WORDS_PER_MINUTE = 160.0
SPEECH_PAUSE_S = 0.25


def estimated_speech_duration_s(text: str) -> float:
    """How long saying `text` takes at a calm pace, when no synthesiser says it."""
    words = len(re.findall(r"\w+", text))
    return SPEECH_PAUSE_S + 60.0 * words / SPEECH_WORDS_PER_MINUTE


class SimSpeaker(Speaker):
    """Speech on the sim clock: the handle succeeds once the utterance's duration has passed."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._handle: CommandHandle[Utterance] | None = None
        self._ends_s = 0.0
        self.spoken: list[Utterance] = []
        world.add_controller(self._tick, after_physics=True)

    def say(self, text: str) -> CommandHandle[Utterance]:
        if not text.strip():
            raise CommandError("say needs some text")
        self.stop()
        utterance = Utterance(text, estimated_speech_duration_s(text))
        self._handle = CommandHandle(f"say {text!r}", utterance, on_cancel=self._cut)
        self._ends_s = self.world.time_s + utterance.duration_s
        self.spoken.append(utterance)
        self.world.emit("robot_said", "speaker", text)
        return self._handle

    def _cut(self) -> None:
        self.world.emit("speech_stopped", "speaker")

    def stop(self) -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("stopped mid-sentence")

    def _tick(self, dt: float) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        duration = handle.sent.duration_s
        started = self._ends_s - duration
        handle.set_progress((self.world.time_s - started) / duration if duration > 0 else 1.0)
        if self.world.time_s >= self._ends_s - 1e-9:
            handle.succeed()
