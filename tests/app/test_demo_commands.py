"""`nicol-app demo social` end to end in the simulator, at a small picture size."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nicol.app.cli import main
from nicol.app.demo_commands import GREETING, person_at, run_social_demo
from nicol.face.presets import EXPRESSION_NAMES, PRESETS
from nicol.hardware import speech
from nicol.hardware.speech import read_wav
from nicol.hardware.world import PersonConfig

SMALL = ["--width", "96", "--height", "72", "--hold-s", "0.1", "--morph-steps", "2"]


def test_the_demo_looks_greets_cycles_the_expressions_and_writes_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "social"
    assert main(["demo", "social", "--out-dir", str(out), "--seed", "3", *SMALL]) == 0
    printed = capsys.readouterr().out
    speech = out / "say_001.wav"
    assert f"wrote {speech}" in printed and GREETING in printed
    audio = read_wav(speech)
    assert audio.sample_rate_hz == 22050 and audio.peak > 3000 and 1.0 < audio.duration_s < 3.0
    snapshots = [out / f"head_{name}.png" for name in EXPRESSION_NAMES]
    for path in snapshots:
        picture = np.asarray(Image.open(path).convert("RGB"))
        assert picture.shape == (72, 96, 3)
        assert picture.std() > 10  # a picture of something, not a blank frame
    centre = np.asarray(Image.open(snapshots[0]).convert("RGB"))[30:42, 40:56].astype(float)
    corner = np.asarray(Image.open(snapshots[0]).convert("RGB"))[:6, :6].astype(float)
    assert abs(centre.mean() - corner.mean()) > 10  # the head fills the middle of the picture
    strip = np.asarray(Image.open(out / "faces.png").convert("RGB"))
    assert strip.shape[1] > 6 * strip.shape[0]  # seven faces side by side
    assert (out / "morphs.png").stat().st_size > 0


def test_the_demo_shows_each_expression_and_keeps_its_gaze_on_the_person(tmp_path: Path) -> None:
    report = run_social_demo(tmp_path, seed=5, snapshot_px=(64, 48), morph_steps=2, hold_s=0.1)
    assert report.faces_shown == [PRESETS[name] for name in EXPRESSION_NAMES]
    assert report.gaze is not None and report.gaze.reachable and report.gaze.error_deg < 0.01
    assert report.worst_follow_error_deg < 1.0
    assert report.wav_files == [tmp_path / "say_001.wav"]
    assert report.greeting_s == pytest.approx(read_wav(report.wav_files[0]).duration_s, abs=0.06)


def test_the_same_seed_gives_the_same_run_and_another_seed_moves_the_person(tmp_path: Path) -> None:
    first, again = (
        run_social_demo(tmp_path / name, seed=7, snapshot_px=(32, 24), morph_steps=1, hold_s=0.0) for name in "ab"
    )
    assert first.person_head_m == again.person_head_m and first.gaze == again.gaze
    assert first.sim_time_s == again.sim_time_s
    assert (tmp_path / "a" / "say_001.wav").read_bytes() == (tmp_path / "b" / "say_001.wav").read_bytes()
    pictures = [np.asarray(Image.open(tmp_path / name / "head_anger.png")) for name in "ab"]
    assert np.array_equal(*pictures)
    base = PersonConfig()
    assert person_at(8, base).head_position_m != person_at(7, base).head_position_m == first.person_head_m


def test_without_espeak_ng_the_demo_still_runs_and_says_it_wrote_no_audio(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(speech, "ESPEAK_NG_COMMAND", "espeak-ng-not-installed")
    args = ["demo", "social", "--out-dir", str(tmp_path), "--width", "32", "--height", "24", "--hold-s", "0"]
    assert main([*args, "--morph-steps", "1"]) == 0
    assert "wrote no speech audio: espeak-ng is not installed" in capsys.readouterr().out
    assert not list(tmp_path.glob("*.wav")) and (tmp_path / "faces.png").exists()
