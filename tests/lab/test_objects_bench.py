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


def test_one_scene_on_rectified_fisheye_frames_is_measured_with_the_rectification_time() -> None:
    figures = run_bench(1, 11, eyes="fisheye", fisheye_resolution_px=(1024, 540))
    assert figures.scenes == 1 and len(figures.trials) >= 2
    assert all(not trial.wrong for trial in figures.trials)
    assert all(error < 0.01 for error in figures.errors_m)
    assert len(figures.rectify_s) > 0 and all(0 < time_s < 1.0 for time_s in figures.rectify_s)
    table = TABLES[0](figures, 1, 11)
    assert table.row_count == 9 and "--eyes fisheye --fisheye-width 1024" in str(table.title)


def test_the_command_refuses_unknown_eyes(capsys: pytest.CaptureFixture[str]) -> None:
    from nicol.app.cli import main

    assert main(["bench", "objects", "--scenes", "1", "--pickup-scenes", "0", "--eyes", "wide"]) == 2
    assert "--eyes: must be pinhole or fisheye, got 'wide'" in capsys.readouterr().err
    assert main(["bench", "objects", "--scenes", "1", "--pickup-scenes", "0", "--fisheye-width", "10"]) == 2
    assert "--fisheye-width: must lie within 64..4096, got 10" in capsys.readouterr().err
