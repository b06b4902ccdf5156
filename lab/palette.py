"""The benches' object colours: one palette for the objects bench (located by description) and the pick-up bench.

Clearly distinct hues (at least 25 degrees apart, so a colour's pixels, shaded, match no other's mask), each
saturated enough to tell from the table, the arms and skin (`nicol.skills.vision.segmentation`), so a scene of
either bench could be located by description.
"""

from __future__ import annotations

PALETTE_RGB: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.1, 0.1),
    "orange": (0.95, 0.5, 0.05),
    "yellow": (0.9, 0.85, 0.1),
    "green": (0.1, 0.7, 0.2),
    "cyan": (0.1, 0.75, 0.8),
    "blue": (0.1, 0.25, 0.85),
    "purple": (0.6, 0.15, 0.85),
    "magenta": (0.9, 0.1, 0.6),
}
