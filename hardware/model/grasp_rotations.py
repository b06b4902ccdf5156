"""How a hand is turned to grasp, as world rotations of its tool frame (`r_tool0`, `l_tool0`): the one home of both.

`GRASP_ROTATION`, the grasp that closes on an upright object: hand pointing forward (fingers along +x), palm
sideways against the object at the middle of its height, thumb up, so closing wraps the fingers around it. In the
model's tool frame the fingers run along -y, they curl toward +x (the palm's face) and the thumb sits toward +z on
the right hand (-z on the left), which makes the right rotation [[0, -1, 0], [1, 0, 0], [0, 0, 1]] (the left mirrors
it): the orientations NICOL's own demos send.

`PAPER_GRASP_ROTATION_RIGHT`, the NICOL paper's grasp orientation [[0, -1, 0], [0, 0, -1], [1, 0, 0]]: it points the
fingers forward too but turns the palm face up; the paper's IK benchmark and vision data sets target it, but it is
not a grasp that closes on an upright cylinder.
"""

from __future__ import annotations

import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.parts import Side

GRASP_ROTATION: dict[Side, FloatArray] = {
    "right": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    "left": np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
}
PAPER_GRASP_ROTATION_RIGHT = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
