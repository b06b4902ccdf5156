"""The person's handover zone follows the robot hand that offers: one in front of each hand unless one is set."""

from __future__ import annotations

from nicol.hardware.sim.config import HANDOVER_ZONE_CENTRES_M, PersonConfig


def test_each_hand_has_a_zone_on_its_own_side() -> None:
    person = PersonConfig()
    assert person.handover_zone_m("right") == HANDOVER_ZONE_CENTRES_M["right"]
    assert person.handover_zone_m("left") == HANDOVER_ZONE_CENTRES_M["left"]
    assert person.handover_zone_m("right")[1] < 0.0 < person.handover_zone_m("left")[1]


def test_a_zone_set_by_hand_serves_both_hands() -> None:
    person = PersonConfig(handover_zone_centre_m=(0.7, 0.0, 1.1))
    assert person.handover_zone_m("right") == person.handover_zone_m("left") == (0.7, 0.0, 1.1)
