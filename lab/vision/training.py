"""The three pipelines' models, trained from a dataset: which inputs and targets each one learns.

- `cnn-joints`: eye picture -> the 8 joints of the labelling solver's grasp (the paper's end-to-end CNN).
- `mlp-xy`: the colour detector's 6 numbers -> table x, y (the modular pipeline's learnt part).
- `cnn-xy`: eye picture -> table x, y (the paper's CNN, or the keypoint CNN taught the object's top and bottom
  where the detector measured them on the full frame: `TrainConfig.architecture`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
import torch

from nicol.hardware.arrays import FloatArray
from nicol.lab.vision.dataset import Dataset
from nicol.lab.vision.learn import TrainConfig, TrainResult, train, validation_split
from nicol.lab.vision.scene import AREA_X_M, AREA_Y_M
from nicol.skills.vision.detector import VisionError, normalise_features
from nicol.skills.vision.models import (
    ModelCard,
    _Standardised,
    build_model,
    images_to_tensor,
    object_keypoints,
    save_model,
)

Pipeline = Literal["cnn-joints", "mlp-xy", "cnn-xy"]
PIPELINES: tuple[Pipeline, ...] = ("cnn-joints", "mlp-xy", "cnn-xy")
VALIDATION_FRACTION = 0.1  # the paper's 90 / 10 split


def pipeline_data(dataset: Dataset, pipeline: Pipeline) -> tuple[torch.Tensor, torch.Tensor]:
    """(inputs, targets) of one pipeline over the whole dataset."""
    if pipeline == "mlp-xy":
        inputs = torch.tensor(normalise_features(dataset.detector_px, dataset.frame_size_px), dtype=torch.float32)
    else:
        inputs = images_to_tensor(dataset.images)
    if pipeline == "cnn-joints":
        if np.isnan(dataset.joints_rad).any():
            raise VisionError("cnn-joints needs joint labels: make the dataset with an IK solver, not --solver none")
        targets = torch.tensor(dataset.joints_rad, dtype=torch.float32)
    else:
        targets = torch.tensor(dataset.table_xy_m, dtype=torch.float32)
    return inputs, targets


ARCHITECTURES = ("paper", "keypoints")


def pipeline_keypoints(dataset: Dataset, pipeline: Pipeline, architecture: str) -> torch.Tensor | None:
    """The object's top and bottom in each picture, for a model that learns keypoints."""
    if model_kind(pipeline, architecture) != "keypoints":
        return None
    return object_keypoints(dataset.detector_px, dataset.frame_size_px)


def model_kind(pipeline: Pipeline, architecture: str = "paper") -> str:
    """The model a pipeline trains: the MLP, the paper's CNN, or for x, y from pictures the keypoint CNN.

    The end-to-end pipeline keeps the paper's CNN whatever `architecture` says: its failure is the result.
    """
    if architecture not in ARCHITECTURES:
        raise VisionError(f"unknown architecture {architecture!r}; choose {' or '.join(ARCHITECTURES)}")
    if pipeline == "mlp-xy":
        return "mlp"
    return "keypoints" if pipeline == "cnn-xy" and architecture == "keypoints" else "cnn"


@dataclass(frozen=True)
class Fitted:
    model: _Standardised
    result: TrainResult


def fit(
    pipeline: Pipeline,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    train_index: npt.NDArray[np.int64],
    config: TrainConfig,
    keypoints: torch.Tensor | None = None,
    on_epoch: Callable[[int, float, float], None] | None = None,
) -> Fitted:
    """Train on `train_index`, holding out the paper's 10 % of it for early stopping.

    `keypoints` (all samples' object keypoints, `pipeline_keypoints`) guide a keypoint CNN.
    """
    inner_train, inner_validation = validation_split(len(train_index), VALIDATION_FRACTION, config.seed)
    fit_index, stop_index = train_index[inner_train], train_index[inner_validation]
    model = build_model(model_kind(pipeline, config.architecture), targets.shape[1], config.seed)
    guide = keypoints[fit_index] if keypoints is not None else None
    result = train(
        model,
        inputs[fit_index],
        targets[fit_index],
        inputs[stop_index],
        targets[stop_index],
        config,
        train_keypoints=guide,
        on_epoch=on_epoch,
    )
    return Fitted(model, result)


def errors_m(pipeline: Pipeline, model: _Standardised, inputs: torch.Tensor, targets: torch.Tensor) -> FloatArray:
    """Per-sample error: Euclidean x, y error [m] for xy models, joint-space norm [rad] for the joints model."""
    predicted = predict_batched(model, inputs)
    errors: FloatArray = np.linalg.norm(predicted - targets.numpy().astype(np.float64), axis=1)
    return errors


def predict_batched(model: _Standardised, inputs: torch.Tensor, batch: int = 512) -> FloatArray:
    parts = [model.predict(inputs[start : start + batch]).numpy() for start in range(0, len(inputs), batch)]
    joined: FloatArray = np.concatenate(parts).astype(np.float64)
    return joined


def train_and_save(
    dataset: Dataset,
    dataset_path: Path,
    pipeline: Pipeline,
    config: TrainConfig,
    out: Path,
    command: str,
    test_fraction: float = 0.1,
    on_epoch: Callable[[int, float, float], None] | None = None,
) -> tuple[Fitted, dict[str, float]]:
    """Train one pipeline's model on all but a held-out test part, measure it there, save weights and card."""
    inputs, targets = pipeline_data(dataset, pipeline)
    train_index, test_index = validation_split(len(dataset), test_fraction, config.seed + 1)
    guide = pipeline_keypoints(dataset, pipeline, config.architecture)
    fitted = fit(pipeline, inputs, targets, train_index, config, guide, on_epoch)
    errors = errors_m(pipeline, fitted.model, inputs[test_index], targets[test_index])
    validation = {
        "test_samples": float(len(test_index)),
        "mean_error": float(errors.mean()),
        "median_error": float(np.median(errors)),
        "unit": 0.0 if pipeline == "cnn-joints" else 1.0,  # 1: metres (x, y); 0: radians (joints)
    }
    card = ModelCard(
        kind=model_kind(pipeline, config.architecture),
        target="joints" if pipeline == "cnn-joints" else "xy",
        outputs=int(targets.shape[1]),
        dataset={
            "path": dataset_path.name,
            "samples": len(dataset),
            "made_with": dataset.commands,
            **dataset.spec.to_json(),
        },
        train={**asdict(config), **{k: v for k, v in asdict(fitted.result).items() if not isinstance(v, list)}},
        command=command,
        trained_area_m={"x": AREA_X_M, "y": AREA_Y_M},
        validation=validation,
        frame_size_px=dataset.frame_size_px,
    )
    save_model(fitted.model, card, out)
    return fitted, validation
