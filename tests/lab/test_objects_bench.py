"""`nicol-app bench objects` in miniature: one scene, every object found where it stands."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.lab.objects_bench import TABLES, draw_scene, run_bench


def test_scenes_are_unambiguous_and_on_reach() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        objects = draw_scene(rng)
        assert 2 <= len(objects) <= 5
        assert len(
            {(o.shape, o.top_colour_rgb if o.shape == "cylinder" else None, o.bottom_colour_rgb) for o in objects}
        ) == len(objects)


def test_one_scene_is_measured_and_tabled() -> None:
    figures = run_bench(1, 11)
    assert figures.scenes == 1 and len(figures.trials) >= 2
    assert all(not trial.wrong for trial in figures.trials)
    assert all(error < 0.01 for error in figures.errors_m)
    assert [make(figures, 1, 11).row_count for make in TABLES] == [8]


def test_the_command_prints_both_tables_and_refuses_a_negative_count(capsys: pytest.CaptureFixture[str]) -> None:
    from nicol.app.cli import main

    assert main(["bench", "objects", "--scenes", "1", "--seed", "3", "--pickup-scenes", "1"]) == 0
    out = capsys.readouterr().out
    assert "Motion only" in out and "| both |" in out and "median" in out
    assert main(["bench", "objects", "--scenes", "1", "--pickup-scenes", "-1"]) == 2
    assert "--pickup-scenes: must be 0 or more" in capsys.readouterr().err
