"""Speech synthesis shared by the speaker backends: one voice configuration, espeak-ng underneath, WAV in and out.

Both backends speak through espeak-ng with the same voice, rate, volume and pitch. The simulator runs the espeak-ng
command line (`-w FILE`): it works headless and gives the same samples for the same text every time, so a sim run
stays deterministic. The real robot drives the same engine through pyttsx3 (`Pyttsx3Synthesizer`), whose callback
buffering varies by a few samples from run to run, which only matters where time is simulated.
"""

from __future__ import annotations

import contextlib
import io
import re
import shutil
import subprocess
import threading
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from nicol.config.errors import NicolError
from nicol.hardware.interfaces import Utterance

Int16Array = npt.NDArray[np.int16]

ESPEAK_NG_COMMAND = "espeak-ng"
ESPEAK_NG_INSTALL_HINT = "install it with `sudo apt-get install espeak-ng libespeak-ng1` (`make setup` does this)"
SPEECH_WORDS_PER_MINUTE = 160.0  # a calm pace, for speech no synthesiser times
SPEECH_PAUSE_S = 0.25  # the breath before an utterance
SYNTHESIS_TIMEOUT_S = 20.0  # espeak-ng needs milliseconds per sentence; this only bounds a hung process


def estimated_speech_duration_s(text: str, words_per_minute: float = SPEECH_WORDS_PER_MINUTE) -> float:
    """How long saying `text` takes at a calm pace, when no synthesiser says it (the sim without espeak-ng, the
    emulated room)."""
    words = len(re.findall(r"\w+", text))
    return SPEECH_PAUSE_S + 60.0 * words / words_per_minute


class SpeechError(NicolError):
    """Speech could not be synthesised or played; the message says which step and why."""


class SpeechEngineMissingError(SpeechError):
    """espeak-ng (or the library pyttsx3 drives) is not installed; the message says what to install."""


class VoiceConfig(BaseModel):
    """How NICOL sounds; the same settings drive espeak-ng's command line and pyttsx3."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    voice: str = Field("en", min_length=1, description="an espeak-ng voice name, e.g. en, en-us, de")
    rate_wpm: int = Field(150, ge=80, le=450, description="speaking rate [words per minute]")
    volume: float = Field(1.0, ge=0.0, le=1.0, description="loudness, 0 silent .. 1 full")
    pitch: int = Field(50, ge=0, le=99, description="espeak-ng base pitch, 0 .. 99 (50 is the voice's own)")


@dataclass(frozen=True)
class Speech:
    """Mono 16-bit samples and their rate: what one utterance sounds like."""

    samples: Int16Array
    sample_rate_hz: int

    @property
    def duration_s(self) -> float:
        return len(self.samples) / self.sample_rate_hz

    @property
    def peak(self) -> int:
        """Largest absolute sample (0 for silence)."""
        return int(np.max(np.abs(self.samples.astype(np.int32)))) if len(self.samples) else 0


@dataclass(frozen=True)
class SpokenUtterance(Utterance):
    """An utterance with where its audio went: `wav_path` (None when none was kept) and whether it was synthesised
    (False: the duration is an estimate from the text, because no engine was installed)."""

    wav_path: Path | None = None
    synthesized: bool = True


def read_wav(path: str | Path) -> Speech:
    """A mono 16-bit WAV file as samples; anything else is a SpeechError naming the file."""
    try:
        with wave.open(str(path), "rb") as source:
            if source.getnchannels() != 1 or source.getsampwidth() != 2:
                raise SpeechError(
                    f"{path}: expected mono 16-bit audio, got {source.getnchannels()} channel(s) of "
                    f"{8 * source.getsampwidth()} bit"
                )
            frames = source.readframes(source.getnframes())
            rate = source.getframerate()
    except (OSError, EOFError, wave.Error) as error:
        raise SpeechError(f"{path}: not a readable WAV file ({error})") from error
    return Speech(np.frombuffer(frames, dtype="<i2").astype(np.int16), rate)


def write_wav(path: str | Path, speech: Speech) -> Path:
    """Write samples as a mono 16-bit WAV file."""
    target = Path(path)
    with wave.open(str(target), "wb") as sink:
        sink.setnchannels(1)
        sink.setsampwidth(2)
        sink.setframerate(speech.sample_rate_hz)
        sink.writeframes(speech.samples.astype("<i2").tobytes())
    return target


def espeak_ng_executable() -> str | None:
    """Where the espeak-ng command is, or None when it is not installed."""
    return shutil.which(ESPEAK_NG_COMMAND)


class EspeakNgSynthesizer:
    """espeak-ng's command line: text on stdin (so no text is read as an option), a WAV file out."""

    def __init__(self, voice: VoiceConfig, executable: str | None = None) -> None:
        found = executable or espeak_ng_executable()
        if found is None:
            raise SpeechEngineMissingError(f"speech needs the {ESPEAK_NG_COMMAND} command; {ESPEAK_NG_INSTALL_HINT}")
        self.executable = found
        self.voice = voice

    def arguments(self, path: Path) -> list[str]:
        voice = self.voice
        return [
            self.executable,
            "-v",
            voice.voice,
            "-s",
            str(voice.rate_wpm),
            "-a",
            str(round(voice.volume * 100)),  # espeak-ng's amplitude: 100 is its normal loudness
            "-p",
            str(voice.pitch),
            "-w",
            str(path),
        ]

    def synthesize_to_file(self, text: str, path: str | Path) -> Speech:
        """Say `text` into a WAV file at `path`; returns its samples."""
        target = Path(path)
        try:
            finished = subprocess.run(
                self.arguments(target),
                input=text.encode("utf-8"),
                capture_output=True,
                timeout=SYNTHESIS_TIMEOUT_S,
                check=False,
            )
        except subprocess.TimeoutExpired as error:
            raise SpeechError(f"{ESPEAK_NG_COMMAND} did not finish within {SYNTHESIS_TIMEOUT_S} s") from error
        except OSError as error:
            missing = f"cannot run {self.executable}: {error}; {ESPEAK_NG_INSTALL_HINT}"
            raise SpeechEngineMissingError(missing) from error
        if finished.returncode != 0:
            message = finished.stderr.decode("utf-8", "replace").strip() or f"exit code {finished.returncode}"
            raise SpeechError(f"{ESPEAK_NG_COMMAND} failed for voice {self.voice.voice!r}: {message}")
        return read_wav(target)


class Pyttsx3Synthesizer:
    """pyttsx3's espeak-ng driver with the configured voice; thread-safe (one engine per process, used under a lock).

    pyttsx3 2.99 plays speech through a blocking `aplay` call that its `stop()` cannot interrupt, so the real speaker
    has pyttsx3 render each utterance to a WAV file and plays that itself, in a process it can end mid-sentence.
    """

    _lock = threading.Lock()

    def __init__(self, voice: VoiceConfig) -> None:
        self.voice = voice
        try:
            import pyttsx3

            self._engine: Any = pyttsx3.init("espeak")
        except (ImportError, OSError, RuntimeError) as error:
            raise SpeechEngineMissingError(
                f"pyttsx3 could not start its espeak-ng driver ({error}); {ESPEAK_NG_INSTALL_HINT}"
            ) from error
        known = {str(v.id).lower() for v in self._engine.getProperty("voices")}
        known |= {name.rsplit("/", 1)[-1] for name in known}
        if voice.voice.lower() not in known:
            examples = ", ".join(sorted(name for name in known if name.startswith("en"))[:6])
            raise SpeechError(f"voice: espeak-ng has no voice {voice.voice!r} (English ones: {examples})")

    def synthesize_to_file(self, text: str, path: str | Path) -> Speech:
        """Render `text` to a WAV file with pyttsx3 (the engine's loop runs on the calling thread)."""
        target = Path(path)
        with self._lock:
            engine = self._engine
            engine.setProperty("voice", self.voice.voice)
            # espeak-ng skips a rate it has had before unless it changes first: nudge it, then set it.
            engine.setProperty("rate", self.voice.rate_wpm + 1)
            engine.setProperty("rate", self.voice.rate_wpm)
            engine.setProperty("volume", self.voice.volume)
            engine.setProperty("pitch", self.voice.pitch)
            with contextlib.redirect_stdout(io.StringIO()):  # the driver prints "Audio saved to ..."
                engine.save_to_file(text, str(target))
                engine.runAndWait()
        if not target.exists():
            raise SpeechError(f"pyttsx3 wrote no audio for {text!r}")
        return read_wav(target)
