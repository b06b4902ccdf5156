"""What a vision scene varies, by preset name."""

from __future__ import annotations

import pytest

from nicol.lab.vision.scene import Randomisation


def test_randomisation_presets_by_name() -> None:
    fixed = Randomisation.preset("fixed-camera")
    assert (fixed.head_noise_rad, fixed.camera_position_noise_m, fixed.camera_rotation_noise_rad) == (0.0, 0.0, 0.0)
    assert fixed.colour_shade == Randomisation().colour_shade  # light and colours still vary
    assert Randomisation.preset("deployment") == Randomisation()
    with pytest.raises(ValueError, match="unknown randomisation 'studio'"):
        Randomisation.preset("studio")
