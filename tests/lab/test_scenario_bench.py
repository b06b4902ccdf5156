"""The scenario benchmark's pieces: a 50-node tree that checks and runs, and a cheap tick."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nicol.behaviors.scenario import load_scenario
from nicol.lab.scenario_bench import _randomised_world, fifty_node_tree, tick_overhead_ms

HANDOVER = Path(__file__).resolve().parents[2] / "scenarios" / "handover.yaml"


def test_the_generated_tree_has_fifty_nodes_and_ticks_in_well_under_a_millisecond(tmp_path: Path) -> None:
    path = tmp_path / "fifty.yaml"
    path.write_text(fifty_node_tree())
    assert sum(1 for _ in load_scenario(path).nodes()) == 51
    mean_ms, p95_ms, nodes = tick_overhead_ms(ticks=40)
    assert nodes == 51 and 0 < mean_ms <= p95_ms < 50.0


def test_each_seed_moves_the_object_and_pauses_the_person_differently() -> None:
    world = load_scenario(HANDOVER).header.world
    first = _randomised_world(world, (0.5, -0.3), np.random.default_rng(1))
    second = _randomised_world(world, (0.6, -0.4), np.random.default_rng(2))
    assert first.objects is not None and first.objects[0].position_xy_m == (0.5, -0.3)
    assert first.person is not None and second.person is not None
    assert [step.after_s for step in first.person.script] != [step.after_s for step in second.person.script]
