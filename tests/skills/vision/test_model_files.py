"""Weights, model cards and dataset manifests are read bounded; a broken one is one error naming the file."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from nicol.config.files import FileRefusedError
from nicol.lab.vision.dataset import MANIFEST, DatasetError, load_dataset
from nicol.skills.vision.detector import VisionError
from nicol.skills.vision.locate import CNN_WEIGHTS, WEIGHTS_DIR
from nicol.skills.vision.models import MAX_MODEL_CARD_BYTES, MAX_WEIGHTS_FILE_BYTES, load_card, load_model


@pytest.fixture
def weights(tmp_path: Path) -> Path:
    folder = tmp_path / "weights"
    shutil.copytree(WEIGHTS_DIR, folder)
    return folder / CNN_WEIGHTS


def test_the_shipped_weights_fit_their_limits() -> None:
    for path in WEIGHTS_DIR.iterdir():
        limit = MAX_WEIGHTS_FILE_BYTES if path.suffix == ".pt" else MAX_MODEL_CARD_BYTES
        assert path.stat().st_size < limit / 10
    _, card = load_model(WEIGHTS_DIR / CNN_WEIGHTS)
    assert card.target == "xy"


def test_a_weights_file_over_its_limit_is_refused_before_reading(weights: Path) -> None:
    with weights.open("r+b") as sink:
        sink.truncate(MAX_WEIGHTS_FILE_BYTES + 1)
    with pytest.raises(FileRefusedError, match="limit for a weights file"):
        load_model(weights)


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"\x80\x02not a torch archive", "not a weights file (Weights only load failed"),
        (b"PK\x03\x04 truncated zip", "not a weights file"),
    ],
)
def test_damaged_weights_are_one_line(weights: Path, content: bytes, words: str) -> None:
    weights.write_bytes(content)
    with pytest.raises(VisionError) as caught:
        load_model(weights)
    assert str(caught.value).startswith(f"{weights}: {words}")
    assert len(str(caught.value).splitlines()) == 1 and len(str(caught.value)) < 300


@pytest.mark.parametrize(
    ("content", "words"),
    [
        ('{"kind": "cnn", "target": "xy", "outputs": 2, "trained_area_m": {"x": [0, 1]}}', "'trained_area_m' must"),
        ('{"kind": "cnn", "target": "xy", "outputs": "2"}', "'outputs' must be a whole number"),
        ('{"kind": 5}', "'kind' must be text"),
        ('{\n  "kind": \n}', "invalid JSON"),
        ("[" * 50_000 + "]" * 50_000, "nested too deeply"),
    ],
)
def test_a_broken_card_names_the_field_or_the_line(weights: Path, content: str, words: str) -> None:
    card = weights.with_suffix(".json")
    card.write_text(content)
    with pytest.raises(VisionError, match=words) as caught:
        load_card(card)
    assert str(caught.value).startswith(f"{card}")


def test_a_card_that_is_a_pipe_is_refused(weights: Path) -> None:
    card = weights.with_suffix(".json")
    card.unlink()
    os.mkfifo(card)
    with pytest.raises(FileRefusedError, match="named pipe"):
        load_model(weights)


def test_a_dataset_manifest_is_read_bounded_and_must_be_an_object(tmp_path: Path) -> None:
    (tmp_path / MANIFEST).write_text("[1, 2]")
    with pytest.raises(DatasetError, match="expected a JSON object, got list"):
        load_dataset(tmp_path)
    (tmp_path / MANIFEST).unlink()
    os.mkfifo(tmp_path / MANIFEST)
    with pytest.raises(FileRefusedError, match="named pipe"):
        load_dataset(tmp_path)
