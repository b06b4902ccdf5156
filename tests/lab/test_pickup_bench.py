"""The pick-up bench: one tiny scene through the real skills, its figures' structure, and the same run twice."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.app.cli import main
from nicol.hardware.world import ObjectConfig
from nicol.lab.pickup_bench import (
    HEADERS,
    LOW_HEIGHT_M,
    MIN_GAP_M,
    PickupFigures,
    footprint_gap_m,
    is_refusal,
    pickup_bench,
    pickup_markdown,
    pickup_table,
    reason_kind,
)
from nicol.skills.action import SkillStatus
from nicol.skills.grasp_poses import GraspObject, graspable_problem


def _check_structure(figures: PickupFigures) -> None:
    assert figures.scenes == 1 and figures.objects == 2 and set(figures.per_arm) == {"right", "left"}
    (scene,) = figures.scene_objects
    assert len({config.name for config in scene}) == 2
    assert footprint_gap_m(scene[0], scene[1]) >= MIN_GAP_M
    total = figures.total
    assert total.tried + len(figures.skipped) == 2
    assert total.succeeded + sum(total.refused.values()) + sum(total.failed.values()) == total.tried
    assert len(total.pick_up_wall_s) == total.tried and all(wall > 0 for wall in total.pick_up_wall_s)
    assert total.disturbed == len(figures.disturbances)
    assert total.placed_back <= total.succeeded
    assert total.parked + sum(total.park_failed.values()) == total.tried


def test_a_tiny_run_has_the_figures_and_is_the_same_for_the_same_seed() -> None:
    first = pickup_bench(1, seed=3, object_count=(2, 2))
    _check_structure(first)
    second = pickup_bench(1, seed=3, object_count=(2, 2))
    assert first.comparable() == second.comparable()
    markdown = pickup_markdown(first)
    assert "true position" in markdown and all(header in markdown for header in HEADERS)
    assert markdown.count("\n| right |") == 1 and "| both |" in markdown
    assert pickup_table(first).row_count == 3


def test_gaps_follow_the_footprints() -> None:
    cup = ObjectConfig(name="cup", shape="cylinder", position_xy_m=(0.5, 0.0), radius_m=0.03, height_m=0.14)
    near = ObjectConfig(name="near", shape="cylinder", position_xy_m=(0.5, 0.1), radius_m=0.02, height_m=0.14)
    box = ObjectConfig(name="box", shape="box", position_xy_m=(0.6, 0.0), size_m=(0.04, 0.06, 0.1))
    assert np.isclose(footprint_gap_m(cup, near), 0.05)
    assert np.isclose(footprint_gap_m(cup, box), 0.05)
    beside = ObjectConfig(name="beside", shape="box", position_xy_m=(0.6, 0.1), size_m=(0.04, 0.06, 0.1))
    assert np.isclose(footprint_gap_m(box, beside), 0.04)


def test_gaps_follow_turned_boxes_to_their_corners() -> None:
    def box(name: str, x: float, y: float, yaw_deg: float, size: tuple[float, float] = (0.06, 0.06)) -> ObjectConfig:
        return ObjectConfig(
            name=name, shape="box", position_xy_m=(x, y), size_m=(*size, 0.1), yaw_rad=np.radians(yaw_deg)
        )

    half_diagonal = 0.03 * np.sqrt(2.0)
    cup = ObjectConfig(name="cup", shape="cylinder", position_xy_m=(0.6, 0.0), radius_m=0.03, height_m=0.14)
    assert np.isclose(footprint_gap_m(box("a", 0.5, 0.0, 45), cup), 0.1 - half_diagonal - 0.03)
    assert np.isclose(footprint_gap_m(cup, box("a", 0.5, 0.0, 45)), 0.1 - half_diagonal - 0.03)
    assert np.isclose(footprint_gap_m(box("a", 0.5, 0.0, 45), box("b", 0.6, 0.0, 45)), 0.1 - 2 * half_diagonal)
    assert np.isclose(footprint_gap_m(box("a", 0.5, 0.0, 45), box("b", 0.6, 0.0, 0)), 0.1 - half_diagonal - 0.03)
    crossed = footprint_gap_m(box("a", 0.5, 0.0, 0, (0.065, 0.045)), box("b", 0.5, 0.0, 90, (0.065, 0.045)))
    assert crossed < 0  # a cross: no corner inside the other, still overlapping


def test_reasons_of_one_kind_count_together() -> None:
    first = "pick up red_object with the right hand: reach red_object with the right hand: no IK (closest 68.1 mm)"
    second = "pick up blue_object with the left hand: reach blue_object with the left hand: no IK (closest 7 mm)"
    assert reason_kind(first) == reason_kind(second) == "reach: no IK (closest # mm)"
    lift = "pick up red_object with the right hand: lift the right hand: the right arm's r_forearm would collide"
    assert reason_kind(lift) == "lift: the right arm's r_forearm would collide"
    held = "pick up red_object with the right hand: grasp red_object with the right hand: hold red_object: the "
    assert reason_kind(held + "right hand closed on nothing") == "hold: the right hand closed on nothing"


def test_plans_not_started_are_refusals_and_what_happened_in_the_world_is_a_failure() -> None:
    assert is_refusal(SkillStatus.FAILED, "reach: the right arm's r_forearm would come within # mm of <object>")
    assert not is_refusal(SkillStatus.FAILED, "hold: the right hand closed on nothing, not '<object>'")
    assert not is_refusal(SkillStatus.FAILED, "lift: r_joint# stopped # rad short of its target (blocked?)")
    assert not is_refusal(SkillStatus.CANCELLED, "still running after # s of robot time")


def test_the_low_objects_bench_picks_mugs_and_low_boxes_from_above() -> None:
    figures = pickup_bench(1, seed=3, object_count=(2, 2), low_objects=True)
    _check_structure(figures)
    for config in figures.scene_objects[0]:
        assert LOW_HEIGHT_M[0] <= config.object_height_m <= LOW_HEIGHT_M[1]
        assert GraspObject.declared(config).from_above and graspable_problem(config) is None
    assert figures.total.succeeded == figures.total.tried == 2  # both held after the lift
    assert "heights 60-80 mm, cylinder radii 30-45 mm, box edges 60-85 mm" in pickup_markdown(figures)


def test_the_pickup_bench_command_refuses_no_scenes_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "pickup", "--scenes", "0", "--low-objects"]) == 2
    assert capsys.readouterr().err.strip() == "error: --scenes: must be at least 1, got 0"
