"""Training: a model trained on a tiny generated set learns, deterministically; saved weights load back."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from nicol.lab.vision.dataset import Dataset, DatasetSpec, load_dataset, make_dataset
from nicol.lab.vision.learn import TrainConfig, kfold_splits, train
from nicol.lab.vision.training import errors_m, fit, model_kind, pipeline_data, pipeline_keypoints, train_and_save
from nicol.skills.vision.detector import VisionError
from nicol.skills.vision.models import KeypointCnn, ModelCard, build_model, load_model, object_keypoints, save_model


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Dataset, Path]:
    folder = tmp_path_factory.mktemp("tiny-dataset")
    make_dataset(DatasetSpec(samples=48, seed=21, shard_size=24, solver="none"), folder, workers=2)
    return load_dataset(folder), folder


def test_the_mlp_learns_well_below_the_untrained_baseline(tiny: tuple[Dataset, Path]) -> None:
    data, _ = tiny
    inputs, targets = pipeline_data(data, "mlp-xy")
    train_index, test_index = np.arange(40), np.arange(40, 48)
    config = TrainConfig(learning_rate=3e-3, max_epochs=300, patience=40, seed=1)
    untrained = build_model("mlp", 2, seed=1)
    untrained.set_statistics(inputs[train_index], targets[train_index])
    baseline = errors_m("mlp-xy", untrained, inputs[test_index], targets[test_index])
    mean_guess = np.linalg.norm(targets[test_index].numpy() - targets[train_index].numpy().mean(0), axis=1)
    fitted = fit("mlp-xy", inputs, targets, train_index, config)
    learnt = errors_m("mlp-xy", fitted.model, inputs[test_index], targets[test_index])
    assert learnt.mean() < 0.25 * baseline.mean()
    assert learnt.mean() < 0.25 * mean_guess.mean()
    assert fitted.result.best_epoch > 1


@pytest.mark.parametrize("kind", ["cnn", "keypoints"])
def test_cnn_training_is_deterministic_per_seed(tiny: tuple[Dataset, Path], kind: str) -> None:
    data, _ = tiny
    inputs, targets = pipeline_data(data, "cnn-xy")
    guide = object_keypoints(data.detector_px[:20], data.frame_size_px) if kind == "keypoints" else None
    config = TrainConfig(max_epochs=1, seed=3)
    states = []
    for _ in range(2):
        model = build_model(kind, 2, seed=3)
        train(model, inputs[:20], targets[:20], inputs[20:24], targets[20:24], config, train_keypoints=guide)
        states.append(model.state_dict())
    assert all(torch.equal(states[0][key], states[1][key]) for key in states[0])


def test_the_keypoint_cnn_needs_the_object_keypoints(tiny: tuple[Dataset, Path]) -> None:
    inputs, targets = pipeline_data(tiny[0], "cnn-xy")
    with pytest.raises(VisionError, match="train_keypoints"):
        train(build_model("keypoints", 2, seed=0), inputs[:8], targets[:8], inputs[8:10], targets[8:10], TrainConfig())


def test_saved_weights_and_card_load_back(tiny: tuple[Dataset, Path], tmp_path: Path) -> None:
    data, folder = tiny
    config = TrainConfig(learning_rate=3e-3, max_epochs=5, seed=0)
    fitted, validation = train_and_save(data, folder, "mlp-xy", config, tmp_path / "mlp.pt", "nicol-app vision train")
    model, card = load_model(tmp_path / "mlp.pt")
    assert card.command == "nicol-app vision train" and card.target == "xy"
    assert card.dataset["samples"] == 48 and validation["test_samples"] == 5
    inputs, _ = pipeline_data(data, "mlp-xy")
    assert torch.equal(model.predict(inputs[:4]), fitted.model.predict(inputs[:4]))


def test_broken_weight_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(VisionError, match="missing"):
        load_model(tmp_path / "absent.pt")
    card = ModelCard("cnn", "xy", 2, {}, {}, "", {"x": (0.0, 1.0), "y": (-1.0, 0.0)}, {})
    save_model(build_model("mlp", 2, seed=0), card, tmp_path / "wrong.pt")  # an MLP's weights under a CNN's card
    with pytest.raises(VisionError, match="do not fit a cnn"):
        load_model(tmp_path / "wrong.pt")


def test_joint_targets_need_labels(tiny: tuple[Dataset, Path]) -> None:
    with pytest.raises(VisionError, match="joint labels"):
        pipeline_data(tiny[0], "cnn-joints")


def test_kfold_tests_every_sample_once() -> None:
    splits = kfold_splits(23, 10, seed=0)
    tested = np.concatenate([test for _, test in splits])
    assert sorted(tested.tolist()) == list(range(23))
    assert all(len(np.intersect1d(train_part, test)) == 0 for train_part, test in splits)
    with pytest.raises(VisionError, match="folds"):
        kfold_splits(5, 10, seed=0)


def test_object_keypoints_are_in_picture_pixels() -> None:
    # Frame pixel centres are whole numbers (image moments): 319.5 is the frame's middle, -0.5 its left edge.
    numbers = [[319.5, 239.5, 5.0, -0.5, 479.5, 4.0]]
    points = object_keypoints(numbers, (640, 480))
    assert torch.allclose(points, torch.tensor([[[48.0, 32.0], [0.0, 64.0]]]))  # middle; bottom-left corner


class _Recorder(torch.nn.Module):
    """Stands in for the fine CNN: keeps the crops it is given and answers each crop's centre."""

    def __init__(self) -> None:
        super().__init__()
        self.crops: list[torch.Tensor] = []

    def forward(self, crops: torch.Tensor) -> torch.Tensor:
        self.crops.append(crops)
        return torch.zeros(len(crops), 4)


class _Spot(torch.nn.Module):
    """Stands in for the coarse map: one bright pixel."""

    def __init__(self, x_px: int, y_px: int) -> None:
        super().__init__()
        self.x_px, self.y_px = x_px, y_px

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        heat = torch.zeros(len(images), 1, 64, 96)
        heat[:, :, self.y_px, self.x_px] = 1.0
        return heat


def test_the_keypoint_cnn_crops_around_the_coarse_pixel_and_averages_nine_crops() -> None:
    model = build_model("keypoints", 2, seed=0)
    assert isinstance(model, KeypointCnn)
    recorder = _Recorder()
    model.fine = recorder
    images = torch.rand(2, 3, 64, 96, generator=torch.Generator().manual_seed(0))
    centres = torch.tensor([[[40, 20]], [[2, 62]]])  # one inside, one at the bottom-left corner
    found = model.refine(images, centres)
    crops = recorder.crops[0]
    assert crops.shape == (2, 3, 16, 16)
    assert torch.equal(crops[0], images[0, :, 12:28, 32:48])
    # Beyond the border the picture's edge pixels repeat.
    assert torch.equal(crops[1][:, 6, 0], images[1, :, 60, 0]) and torch.equal(crops[1][:, 15, 15], images[1, :, 63, 9])
    assert torch.equal(found[:, 0], centres.float().expand(2, 2, 2))  # zero offsets: both at the centre
    outside = model.refine(images[:1], torch.tensor([[[-3, 66]]]))  # a training crop shifted past the corner
    assert torch.equal(recorder.crops[1][0, :, 15, 0], images[0, :, 63, 0]) and outside.shape == (1, 1, 2, 2)
    model.coarse = _Spot(x_px=40, y_px=20)
    points = model.keypoints(images[:1])
    assert recorder.crops[2].shape == (9, 3, 16, 16)  # shifted by a pixel each way
    assert torch.allclose(points, torch.tensor([[[40.0, 20.0], [40.0, 20.0]]]))  # their mean: the coarse pixel


def test_the_keypoint_cnn_learns_to_find_the_object(tiny: tuple[Dataset, Path]) -> None:
    data, _ = tiny
    inputs, targets = pipeline_data(data, "cnn-xy")
    wanted = pipeline_keypoints(data, "cnn-xy", "keypoints")
    assert wanted is not None
    model = build_model("keypoints", 2, seed=0)
    assert isinstance(model, KeypointCnn)
    with torch.no_grad():
        before = (model.keypoints(inputs[40:]) - wanted[40:]).norm(dim=2).mean()
    config = TrainConfig(learning_rate=3e-3, max_epochs=200, patience=200, seed=0)
    train(model, inputs[:40], targets[:40], inputs[40:], targets[40:], config, train_keypoints=wanted[:40])
    with torch.no_grad():
        after = (model.keypoints(inputs[40:]) - wanted[40:]).norm(dim=2).mean()
    assert after < 0.3 * before  # on pictures it was not trained on


def test_a_stalled_validation_loss_shrinks_the_step(tiny: tuple[Dataset, Path]) -> None:
    data, _ = tiny
    inputs, targets = pipeline_data(data, "mlp-xy")
    noise = torch.randn(8, 2, generator=torch.Generator().manual_seed(0))  # validation targets nothing predicts
    config = TrainConfig(learning_rate=1e-2, max_epochs=30, patience=30, seed=0, plateau_patience=1)
    result = train(build_model("mlp", 2, seed=0), inputs[:40], targets[:40], inputs[40:], noise, config)
    assert result.final_learning_rate < 1e-2
    constant = train(
        build_model("mlp", 2, seed=0),
        inputs[:40],
        targets[:40],
        inputs[40:],
        noise,
        replace(config, plateau_patience=0),
    )
    assert constant.final_learning_rate == 1e-2


def test_the_cosine_step_falls_to_zero_over_the_epochs(tiny: tuple[Dataset, Path]) -> None:
    inputs, targets = pipeline_data(tiny[0], "mlp-xy")
    config = TrainConfig(learning_rate=1e-2, max_epochs=4, patience=4, seed=0, cosine=True)
    result = train(build_model("mlp", 2, seed=0), inputs[:40], targets[:40], inputs[40:], targets[40:], config)
    assert result.epochs == 4 and result.best_epoch == 4 and result.final_learning_rate < 1e-6


def test_the_architecture_picks_the_picture_to_xy_model_only() -> None:
    assert model_kind("cnn-xy") == "cnn" and model_kind("cnn-xy", "keypoints") == "keypoints"
    assert model_kind("cnn-joints", "keypoints") == "cnn"  # the end-to-end result is the paper's CNN failing
    assert model_kind("mlp-xy", "keypoints") == "mlp"
    with pytest.raises(VisionError, match="unknown architecture 'resnet'"):
        model_kind("cnn-xy", "resnet")
