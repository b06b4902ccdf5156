"""`nicol-app dataset make`, `nicol-app vision locate` and `vision train` through the real entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nicol.app.cli import main
from nicol.skills.vision.scene import Randomisation, SceneDraw, VisionScene, draw_scene


@pytest.fixture(scope="module")
def pictures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("eye-pictures")
    scene = VisionScene()
    try:
        drawn = draw_scene(np.random.default_rng(0), Randomisation.none(), scene.config)
        standard = SceneDraw((0.5, -0.3), *[getattr(drawn, name) for name in list(SceneDraw.__dataclass_fields__)[1:]])
        Image.fromarray(scene.render(standard)).save(folder / "object.png")
        Image.fromarray(scene.render(standard, with_object=False)).save(folder / "empty.png")
    finally:
        scene.close()
    (folder / "broken.png").write_bytes(b"not a picture")
    return {path.stem: path for path in folder.iterdir()}


@pytest.mark.parametrize("pipeline", ["cnn", "colour"])
def test_locate_prints_the_table_position(
    pictures: dict[str, Path], pipeline: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["vision", "locate", "--image", str(pictures["object"]), "--pipeline", pipeline]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer["found"] and answer["pipeline"] == pipeline
    assert np.hypot(answer["x_m"] - 0.5, answer["y_m"] + 0.3) < 0.01


def test_locate_on_an_empty_table_says_not_found(pictures: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["vision", "locate", "--image", str(pictures["empty"])]) == 1
    answer = json.loads(capsys.readouterr().out)
    assert answer["found"] is False and "not found" in answer["reason"]


def test_locate_refuses_bad_input(pictures: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["vision", "locate", "--image", str(pictures["broken"])]) == 2
    assert "broken.png" in capsys.readouterr().err
    assert main(["vision", "locate", "--image", str(pictures["object"]), "--pipeline", "sonar"]) == 2
    assert "--pipeline" in capsys.readouterr().err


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
