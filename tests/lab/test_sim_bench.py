"""`nicol-app bench sim` (the simulator's speed) through the real entry point, on a short run."""

from __future__ import annotations

import logging

import pytest

from nicol.app.cli import main
from nicol.hardware.model.parts import HOME_ARM_RAD
from nicol.hardware.sim.config import SimConfig
from nicol.lab import sim_bench
from nicol.lab.sim_bench import SimBenchError, measure_real_time_factor

# The left arm's goals the swing had before: the right arm's with joint1 turned, which the fence refuses.
UNMIRRORED_LEFT_SWING_RAD = ((-1.0, 0.6, -0.5, 1.2, 0.8, 0.5, 0.3, 0.2), HOME_ARM_RAD["left"])


def test_bench_sim_prints_the_real_time_factors_and_render_times(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "sim", "--sim-seconds", "0.2", "--frames", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("real-time factor") == 4 and "left-eye render 96x64" in out and "640x480" in out


def test_the_real_time_factor_is_sim_time_over_wall_time() -> None:
    run = measure_real_time_factor(SimConfig(), 0.2)
    assert run.factor > 0 and run.wall_s > 0 and run.cpu_s > 0
    assert run.factor * run.wall_s == pytest.approx(0.2, abs=0.05)  # the clock stops at the first step past 0.2 s


def test_the_swing_moves_both_arms_and_the_fence_refuses_none_of_its_goals(
    capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING, logger="nicol.safety"):
        assert main(["bench", "sim", "--sim-seconds", "4", "--frames", "1"]) == 0
    assert [record.getMessage() for record in caplog.records if "refused" in record.getMessage()] == []
    run = measure_real_time_factor(SimConfig(), 4.0)
    # Each arm's largest joint swings 1.2 rad each way at 0.6 rad/s: in 4 s it travels most of 2.4 rad.
    assert run.travel_rad["right"] > 2.0 and run.travel_rad["left"] > 2.0
    assert run.travel_rad["left"] == pytest.approx(run.travel_rad["right"], rel=0.05)  # mirrored, the same way
    assert "joint travel" in capsys.readouterr().out


def test_a_refused_goal_fails_the_benchmark_naming_the_arm_and_the_goal() -> None:
    swing = {"right": sim_bench.BENCH_SWING_RAD["right"], "left": UNMIRRORED_LEFT_SWING_RAD}
    with pytest.raises(SimBenchError, match=r"left arm.*\(-1\.00, 0\.60, -0\.50, 1\.20.*workspace fence") as failed:
        measure_real_time_factor(SimConfig(), 1.0, swing)
    assert "\n" not in str(failed.value)


def test_an_arm_that_does_not_move_fails_the_benchmark() -> None:
    swing = {"right": sim_bench.BENCH_SWING_RAD["right"], "left": (HOME_ARM_RAD["left"], HOME_ARM_RAD["left"])}
    with pytest.raises(SimBenchError, match=r"the left arm moved 0\.00 rad"):
        measure_real_time_factor(SimConfig(), 1.0, swing)


def test_the_command_fails_in_one_line_when_a_goal_is_refused(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sim_bench.BENCH_SWING_RAD, "left", UNMIRRORED_LEFT_SWING_RAD)
    assert main(["bench", "sim", "--sim-seconds", "1", "--frames", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("bench sim failed: ") and "left arm" in err and "\n" not in err
