"""`nicol-app dataset make`, `vision train` and `bench vision` (the lab's vision commands) through the real entry
point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nicol.app.cli import main


def test_dataset_make_then_train_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "data"
    args = ["dataset", "make", "--samples", "12", "--seed", "3", "--solver", "none", "--workers", "1"]
    assert main([*args, "--shard-size", "6", "--out", str(out)]) == 0
    assert "12 samples" in capsys.readouterr().out
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and manifest["runs"][0]["command"].startswith("nicol-app dataset make")
    weights = tmp_path / "mlp.pt"
    train = ["vision", "train", "--dataset", str(out), "--pipeline", "mlp-xy", "--max-epochs", "3"]
    assert main([*train, "--cosine", "--out", str(weights)]) == 0
    card = json.loads(weights.with_suffix(".json").read_text())
    assert card["command"].startswith("nicol-app vision train") and card["train"]["max_epochs"] == 3
    assert " --cosine " in card["command"] and "True" not in card["command"]  # a flag is written as one
    assert main(["dataset", "make", "--samples", "12", "--active-joints", "5", "--out", str(out)]) == 2
    assert "active_joints" in capsys.readouterr().err
    assert main(["dataset", "make", "--samples", "12", "--randomisation", "studio", "--out", str(out)]) == 2
    assert "--randomisation" in capsys.readouterr().err
    assert main([*train, "--architecture", "resnet", "--out", str(weights)]) == 2
    assert "--architecture" in capsys.readouterr().err


def test_bench_vision_runs_the_chosen_pipelines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tmp_path / "data"
    make = ["dataset", "make", "--samples", "12", "--seed", "4", "--solver", "none", "--workers", "1"]
    assert main([*make, "--randomisation", "fixed-camera", "--out", str(data)]) == 0
    tables = tmp_path / "bench.md"
    bench = ["bench", "vision", "--dataset", str(data), "--folds", "2", "--mlp-max-epochs", "3", "--ik-samples", "2"]
    small = ["--ik-budget-s", "0.05", "--frames", "2", "--markdown", str(tables)]
    assert main([*bench, *small, "--pipelines", "mlp-xy"]) == 0
    text = tables.read_text()
    assert "randomisation: fixed camera" in text and "colour detector -> MLP -> x, y -> IK | gaikpy" in text
    assert "keypoint CNN image" not in text and "end-to-end" not in text  # the pipelines not asked for
    capsys.readouterr()
    assert main([*bench, *small, "--pipelines", "mlp-xy,sonar"]) == 2
    assert "--pipelines" in capsys.readouterr().err
