"""The colour detector on rendered eye frames: it finds the object where it is, and nothing on an empty table."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from nicol.lab.vision.scene import Randomisation, SceneDraw, VisionScene, draw_scene
from nicol.skills.vision.detector import ColourDetector, VisionError
from nicol.skills.vision.locate import Locator

POSITIONS_M = [(0.35, -0.2), (0.55, -0.45), (0.7, -0.7), (0.45, -0.05), (0.8, -0.3)]


@pytest.fixture(scope="module")
def scene() -> Iterator[VisionScene]:
    built = VisionScene()
    yield built
    built.close()


def standard_draw(scene: VisionScene, xy: tuple[float, float]) -> SceneDraw:
    drawn = draw_scene(np.random.default_rng(0), Randomisation.none(), scene.config)
    return SceneDraw(xy, *[getattr(drawn, name) for name in list(SceneDraw.__dataclass_fields__)[1:]])


def test_the_object_is_found_within_a_few_mm_after_the_mlp(scene: VisionScene) -> None:
    detector, locator = ColourDetector(), Locator()
    errors_m = []
    for xy in POSITIONS_M:
        detection = detector.detect(scene.render(standard_draw(scene, xy)))
        assert detection is not None, f"not found at {xy}"
        assert detection.top_radius_px > 1.0 and detection.bottom_radius_px > 1.0
        errors_m.append(np.hypot(*np.subtract(locator.predict_colour(detection), xy)))
    assert max(errors_m) < 0.008, errors_m
    assert float(np.median(errors_m)) < 0.005, errors_m


def test_farther_objects_appear_higher_and_smaller(scene: VisionScene) -> None:
    detector = ColourDetector()
    near = detector.detect(scene.render(standard_draw(scene, (0.35, -0.3))))
    far = detector.detect(scene.render(standard_draw(scene, (0.85, -0.3))))
    assert near is not None and far is not None
    assert far.top_xy_px[1] < near.top_xy_px[1]
    assert far.top_radius_px < near.top_radius_px


def test_nothing_is_found_on_an_empty_table(scene: VisionScene) -> None:
    detector = ColourDetector()
    for seed in range(3):
        draw = draw_scene(np.random.default_rng(seed), Randomisation(), scene.config)
        assert detector.detect(scene.render(draw, with_object=False)) is None


def test_a_frame_that_is_not_rgb_is_refused() -> None:
    with pytest.raises(VisionError, match="RGB uint8"):
        ColourDetector().detect(np.zeros((4, 4), dtype=np.uint8))
    with pytest.raises(VisionError, match="RGB uint8"):
        ColourDetector().detect(np.zeros((4, 4, 3), dtype=np.float32))  # type: ignore[arg-type]
