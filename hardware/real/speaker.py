"""The real speaker: pyttsx3 on espeak-ng renders each utterance, a player process sends it to the sound card.

`say()` returns at once; a worker thread runs the pyttsx3 engine's loop to render the WAV and then plays it.
`stop()` ends the player process, so speech stops mid-sentence (pyttsx3's own playback is a blocking `aplay` call
that its `stop()` cannot interrupt). A missing espeak-ng or player is refused when the speaker is built, with what
to install.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import Speaker, Utterance
from nicol.hardware.speech import Pyttsx3Synthesizer, SpeechError, SpokenUtterance, VoiceConfig

log = logging.getLogger("nicol.speech")

PLAYER_POLL_S = 0.05  # how often the worker looks at the player process (progress, cancellation)
PLAYER_STOP_TIMEOUT_S = 2.0  # a player that ignores SIGTERM this long is killed
PLAYER_OVERRUN_S = 10.0  # a player still running this long after the utterance's end is hung: it is ended

SpeakerListener = Callable[[str, str], None]  # (event kind, text): speech_started / _finished / _stopped / _failed


class RealSpeakerConfig(BaseModel):
    """The head's speaker: the voice, and the program that plays a WAV file on the sound card."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    voice: VoiceConfig = Field(default_factory=VoiceConfig)
    player_command: tuple[str, ...] = Field(
        ("aplay", "-q"), min_length=1, description="player program and options; the WAV file's path is appended"
    )
    keep_wav_dir: Path | None = Field(None, description="keep each utterance's WAV here (None: a temporary folder)")


class SpeakerUnavailableError(SpeechError):
    """The speaker cannot play: the player program is missing."""


class RealSpeaker(Speaker):
    """Speech on the robot's sound card; thread-safe, one utterance at a time (a new one cuts the last)."""

    def __init__(
        self,
        config: RealSpeakerConfig | None = None,
        *,
        listener: SpeakerListener | None = None,
        now_s: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config or RealSpeakerConfig()
        player = self.config.player_command[0]
        if shutil.which(player) is None:
            raise SpeakerUnavailableError(
                f"player_command: {player!r} is not installed; install alsa-utils (`sudo apt-get install alsa-utils`) "
                "for aplay, or name another player that takes a WAV file"
            )
        self._synthesizer = Pyttsx3Synthesizer(self.config.voice)
        self._listener = listener
        self._now_s = now_s
        self._lock = threading.Lock()
        self._handle: CommandHandle[Utterance] | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self._worker: threading.Thread | None = None
        self._scratch = tempfile.TemporaryDirectory(prefix="nicol-speech-")
        self._count = 0

    def _start(self, text: str) -> CommandHandle[Utterance]:
        with self._lock:
            self._count += 1
            folder = self.config.keep_wav_dir or Path(self._scratch.name)
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"say_{self._count:03d}.wav"
            handle: CommandHandle[Utterance] = CommandHandle(
                f"say {text!r}", SpokenUtterance(text, 0.0, path), on_cancel=self._end_player
            )
            self._handle = handle
            worker = threading.Thread(target=self._speak, args=(handle, path), name="nicol-speech", daemon=True)
            self._worker = worker
        worker.start()
        return handle

    def wait(self, timeout_s: float) -> bool:
        """Block until the current utterance has ended (for scripts outside a tick loop); False on timeout."""
        worker = self._worker
        if worker is None:
            return True
        worker.join(timeout_s)
        return not worker.is_alive()

    def close(self) -> None:
        """Stop speaking and remove the temporary WAV files."""
        self.stop()
        self.wait(PLAYER_STOP_TIMEOUT_S + 1.0)
        self._scratch.cleanup()

    # --- the worker thread ---------------------------------------------------------------------------------------
    def _speak(self, handle: CommandHandle[Utterance], path: Path) -> None:
        text = handle.sent.text
        try:
            speech = self._synthesizer.synthesize_to_file(text, path)
        except SpeechError as error:
            handle.fail(str(error))
            self._tell("speech_failed", text)
            return
        handle.sent = SpokenUtterance(text, speech.duration_s, path)
        with self._lock:
            if handle.done:  # stopped while rendering
                return
            try:
                process = subprocess.Popen(
                    [*self.config.player_command, str(path)],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                )
            except OSError as error:
                handle.fail(f"cannot start the player {self.config.player_command[0]!r}: {error}")
                self._tell("speech_failed", text)
                return
            self._process = process
        started_s = self._now_s()
        self._tell("speech_started", text)
        hung = False
        while True:
            try:
                code = process.wait(PLAYER_POLL_S)
                break
            except subprocess.TimeoutExpired:
                playing_s = self._now_s() - started_s
                if playing_s > speech.duration_s + PLAYER_OVERRUN_S:
                    hung = True
                    self._end_player()
                    code = process.wait()  # it was just terminated, or killed
                    break
                if speech.duration_s > 0:
                    handle.set_progress(min(0.99, playing_s / speech.duration_s))
        with self._lock:
            self._process = None
        if handle.done:
            self._tell("speech_stopped", text)
            return
        if hung:
            handle.fail(
                f"{self.config.player_command[0]} was still playing {PLAYER_OVERRUN_S:.0f} s after the utterance's "
                "end: it was ended"
            )
            self._tell("speech_failed", text)
            return
        if code == 0:
            handle.succeed()
            self._tell("speech_finished", text)
            return
        stderr = process.stderr.read().decode("utf-8", "replace").strip() if process.stderr else ""
        handle.fail(f"{self.config.player_command[0]} exited with code {code}: {stderr or 'no message'}")
        self._tell("speech_failed", text)

    def _end_player(self) -> None:
        """The handle was cancelled: end the player now, if one is running."""
        with self._lock:
            process = self._process
        if process is None or process.poll() is not None:
            return
        process.terminate()
        try:
            process.wait(PLAYER_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            log.warning("the speech player ignored SIGTERM; killing it")
            process.kill()

    def _tell(self, kind: str, text: str) -> None:
        if self._listener is not None:
            self._listener(kind, text)
