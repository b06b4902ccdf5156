"""`nicol-app sim snapshot` through the real entry point: the face portrait, and bad options refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nicol.app.cli import main


def test_a_face_snapshot_shows_the_expression_asked_for(tmp_path: Path) -> None:
    out = tmp_path / "face.png"
    args = ["sim", "snapshot", "--camera", "face", "--face", "surprise", "--width", "160", "--height", "120"]
    assert main([*args, "--out", str(out)]) == 0
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert image.shape == (120, 160, 3)
    lit = (image[:, :, 0] > 110) & (image[:, :, 0] > image[:, :, 1] + 40) & (image[:, :, 1] > image[:, :, 2] + 30)
    assert lit.sum() > 10


@pytest.mark.parametrize(
    ("option", "value", "named"),
    [("--face", "grin", "--face: unknown face preset 'grin'"), ("--camera", "nose", "--camera: unknown camera")],
)
def test_an_unknown_face_or_camera_is_refused_naming_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, named: str
) -> None:
    assert main(["sim", "snapshot", option, value, "--out", str(tmp_path / "x.png")]) == 2
    assert named in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
