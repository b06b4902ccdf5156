"""`nicol-app bench sim` (the simulator's speed) through the real entry point, on a short run."""

from __future__ import annotations

import pytest

from nicol.app.cli import main
from nicol.hardware.sim.config import SimConfig
from nicol.lab.sim_bench import measure_real_time_factor


def test_bench_sim_prints_the_real_time_factors_and_render_times(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "sim", "--sim-seconds", "0.2", "--frames", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("real-time factor") == 4 and "left-eye render 96x64" in out and "640x480" in out


def test_the_real_time_factor_is_sim_time_over_wall_time() -> None:
    factor, wall_s, cpu_s = measure_real_time_factor(SimConfig(), 0.2)
    assert factor > 0 and wall_s > 0 and cpu_s > 0
    assert factor * wall_s == pytest.approx(0.2, abs=0.05)  # the clock stops at the first step past 0.2 s
