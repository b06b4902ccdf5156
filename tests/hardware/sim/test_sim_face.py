"""The face on the sim head: a camera in front of the head sees the LED frame, brows above the mouth."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.face import FaceFrame, preset
from nicol.hardware.sim.config import CameraConfig
from nicol.hardware.sim.parts import face_panel_obj
from nicol.hardware.sim.robot import SimRobot

from .conftest import small_config

FACE_CAMERA = CameraConfig(width_px=240, height_px=180, horizontal_fov_rad=0.8, near_m=0.05)


def lit_leds(image: np.ndarray) -> np.ndarray:
    """Orange pixels: red well above green, green well above blue (the lit LEDs, however the light falls)."""
    red, green, blue = (image[:, :, channel].astype(int) for channel in range(3))
    return (red > 110) & (red > green + 40) & (green > blue + 30)


def snapshot(frame: FaceFrame | None, head_rad: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    config = small_config(look_at_table_head_rad=head_rad)
    config = config.model_copy(update={"cameras": config.cameras.model_copy(update={"face": FACE_CAMERA})})
    with SimRobot(config) as robot:
        if frame is not None:
            robot.face.show(frame)
        image = robot.camera("face").capture()
        if frame is not None:
            robot.face.show(preset("clear"))
            cleared = robot.camera("face").capture()
            assert lit_leds(cleared).sum() == 0, "`clear` turns every LED off"
    return image


@pytest.mark.parametrize("head_rad", [(0.0, 0.0), (0.6, 0.9)])
def test_happiness_shows_brows_above_the_mouth_on_the_head(head_rad: tuple[float, float]) -> None:
    lit = lit_leds(snapshot(preset("happiness"), head_rad))
    assert lit.sum() > 40, "the lit LEDs are visible"
    lit_rows = np.flatnonzero(lit.any(axis=1))
    gaps = np.flatnonzero(np.diff(lit_rows) > 3)
    assert len(gaps) == 1, "two bands of LEDs: the brows, then (below a gap: the eyes) the mouth"
    split = lit_rows[gaps[0]] + 1
    brows, mouth = lit[:split], lit[split:]
    centre = np.nonzero(mouth)[1].mean()
    brow_columns = np.nonzero(brows)[1]
    assert (brow_columns < centre - 3).sum() > 5 and (brow_columns > centre + 3).sum() > 5, "a brow each side"
    mouth_rows, mouth_columns = np.nonzero(mouth)
    corners = mouth_rows[(mouth_columns < centre - 10) | (mouth_columns > centre + 10)].mean()
    middle = mouth_rows[np.abs(mouth_columns - centre) < 4].mean()
    assert middle > corners + 2, "a smile: the mouth's middle sits lower than its corners"
    assert abs(centre - lit.shape[1] / 2) < lit.shape[1] * 0.15, "the face is in the middle of the picture"


def test_a_blank_face_lights_nothing() -> None:
    assert lit_leds(snapshot(None)).sum() == 0


def test_the_panel_mesh_maps_the_whole_texture_once() -> None:
    text = face_panel_obj(0.13, 0.14)
    uvs = [tuple(float(v) for v in line.split()[1:]) for line in text.splitlines() if line.startswith("vt ")]
    assert sorted(uvs) == [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)]
    vertices = [tuple(float(v) for v in line.split()[1:]) for line in text.splitlines() if line.startswith("v ")]
    assert {vertex[0] for vertex in vertices} == {0.0}, "a flat quad facing +x"
