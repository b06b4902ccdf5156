"""Training the vision networks: Adam on the MSE of standardised targets, batch 35, early stopping; and the splits.

Training is seeded and deterministic on the CPU (one seeded generator for the initial weights, another for the
batch order, deterministic kernels).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from nicol.skills.vision.detector import VisionError
from nicol.skills.vision.models import FeatureMlp, KeypointCnn, _Standardised

EpochReport = Callable[[int, float, float], None]
VALIDATION_CHUNK = 512  # validation samples per forward pass


@dataclass(frozen=True)
class TrainConfig:
    """The paper's optimiser settings; `patience` epochs without a better validation loss stop the training."""

    learning_rate: float = 1e-4
    batch_size: int = 35
    max_epochs: int = 200
    patience: int = 10
    seed: int = 0
    threads: int = 1
    # After `plateau_patience` epochs without a better validation loss the step shrinks by `plateau_factor`
    # (0: a constant step, the paper's).
    plateau_patience: int = 0
    plateau_factor: float = 0.3
    # The step falls along a half cosine from `learning_rate` to zero over `max_epochs`, batch by batch, and the
    # last epoch's weights are kept: the step ends settled there, whereas the best validation MSE can be an early
    # epoch's, picked by the one or two validation pictures whose object the coarse map missed.
    cosine: bool = False
    keypoint_loss: float = 10.0  # weight of the keypoint CNN's object-keypoint loss
    # The picture -> x, y model: the paper's CNN or the keypoint CNN (the end-to-end pipeline always uses the paper's).
    architecture: str = "paper"


@dataclass
class TrainResult:
    epochs: int
    best_epoch: int
    best_validation_loss: float
    seconds: float
    final_learning_rate: float = 0.0
    train_loss: list[float] = field(default_factory=list)
    validation_loss: list[float] = field(default_factory=list)


def seed_torch(seed: int, threads: int) -> torch.Generator:
    """Deterministic CPU torch: the global seed for weight initialisation, a generator for the batch order."""
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(threads)
    generator = torch.Generator()
    generator.manual_seed(seed)
    return generator


def _loss(model: nn.Module, inputs: torch.Tensor, targets: torch.Tensor) -> float:
    """Mean squared error per target value, without gradients, in chunks of `VALIDATION_CHUNK`."""
    model.eval()
    total = 0.0
    with torch.no_grad():
        for start in range(0, len(inputs), VALIDATION_CHUNK):
            prediction = model(inputs[start : start + VALIDATION_CHUNK])
            chunk = targets[start : start + VALIDATION_CHUNK]
            total += float(nn.functional.mse_loss(prediction, chunk, reduction="sum"))
    return total / (len(inputs) * targets.shape[1])


@dataclass
class _Optimiser:
    """Adam with the step schedules a `TrainConfig` asks for: shrink on a plateau, or a half cosine per batch."""

    adam: torch.optim.Adam
    plateau: torch.optim.lr_scheduler.ReduceLROnPlateau | None
    cosine: torch.optim.lr_scheduler.CosineAnnealingLR | None

    @classmethod
    def of(cls, model: nn.Module, config: TrainConfig, batches: int) -> _Optimiser:
        adam = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
        plateau = (
            torch.optim.lr_scheduler.ReduceLROnPlateau(
                adam, factor=config.plateau_factor, patience=config.plateau_patience
            )
            if config.plateau_patience > 0
            else None
        )
        cosine = (
            torch.optim.lr_scheduler.CosineAnnealingLR(adam, T_max=config.max_epochs * batches)
            if config.cosine
            else None
        )
        return cls(adam, plateau, cosine)


@dataclass
class _Batches:
    """The training split (standardised targets, the keypoints a `KeypointCnn` learns from) and its batch order."""

    inputs: torch.Tensor
    targets: torch.Tensor
    keypoints: torch.Tensor | None
    generator: torch.Generator


def _train_epoch(model: _Standardised, data: _Batches, optimiser: _Optimiser, config: TrainConfig) -> float:
    """One pass over the training split in a seeded order; the mean training loss."""
    model.train()
    order = torch.randperm(len(data.inputs), generator=data.generator)
    running = 0.0
    for start in range(0, len(order), config.batch_size):
        batch = order[start : start + config.batch_size]
        optimiser.adam.zero_grad()
        if isinstance(model, KeypointCnn) and data.keypoints is not None:
            loss = model.guided_loss(
                data.inputs[batch], data.keypoints[batch], data.targets[batch], config.keypoint_loss, data.generator
            )
        else:
            loss = nn.functional.mse_loss(model(data.inputs[batch]), data.targets[batch])
        loss.backward()  # type: ignore[no-untyped-call]
        optimiser.adam.step()
        if optimiser.cosine is not None:
            optimiser.cosine.step()
        running += float(loss.detach()) * len(batch)
    return running / len(order)


def train(
    model: _Standardised,
    train_inputs: torch.Tensor,
    train_targets: torch.Tensor,
    validation_inputs: torch.Tensor,
    validation_targets: torch.Tensor,
    config: TrainConfig,
    *,
    clock: Callable[[], float] = time.perf_counter,
    on_epoch: EpochReport | None = None,
    train_keypoints: torch.Tensor | None = None,
) -> TrainResult:
    """Adam on the MSE of standardised targets; keeps the weights of the best validation epoch (the last with `cosine`).

    `train_keypoints` (N, 2, 2, `object_keypoints`) teach a `KeypointCnn` where the object's top and bottom are.
    """
    generator = seed_torch(config.seed, config.threads)
    if isinstance(model, KeypointCnn) and train_keypoints is None:
        raise VisionError("the keypoint CNN learns from the object's keypoints: give train_keypoints")
    model.set_statistics(train_inputs if isinstance(model, FeatureMlp) else None, train_targets)
    data = _Batches(train_inputs, model.standardise_targets(train_targets), train_keypoints, generator)
    y_validation = model.standardise_targets(validation_targets)
    optimiser = _Optimiser.of(model, config, -(-len(train_inputs) // config.batch_size))
    started = clock()
    best_loss = float("inf")
    best_state = {k: v.clone() for k, v in model.state_dict().items()}
    best_epoch = 0
    result = TrainResult(0, 0, best_loss, 0.0)
    for epoch in range(1, config.max_epochs + 1):
        train_loss = _train_epoch(model, data, optimiser, config)
        validation = _loss(model, validation_inputs, y_validation)
        if optimiser.plateau is not None:
            optimiser.plateau.step(validation)
        result.train_loss.append(train_loss)
        result.validation_loss.append(validation)
        result.epochs = epoch
        if on_epoch is not None:
            on_epoch(epoch, train_loss, validation)
        if config.cosine:
            continue  # the whole schedule runs; its last epoch is kept
        if validation < best_loss:
            best_loss, best_epoch = validation, epoch
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        elif epoch - best_epoch >= config.patience:
            break
    if config.cosine:
        best_loss, best_epoch = result.validation_loss[-1], result.epochs
        best_state = model.state_dict()
    model.load_state_dict(best_state)
    model.eval()
    result.best_epoch, result.best_validation_loss = best_epoch, best_loss
    result.final_learning_rate = float(optimiser.adam.param_groups[0]["lr"])
    result.seconds = clock() - started
    return result


def kfold_splits(count: int, folds: int, seed: int) -> list[tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]]:
    """(train, test) index pairs of a shuffled k-fold split; every sample is tested exactly once."""
    if folds < 2 or folds > count:
        raise VisionError(f"folds must be between 2 and the sample count ({count}), got {folds}")
    order = np.random.default_rng(seed).permutation(count)
    parts = np.array_split(order, folds)
    return [(np.concatenate([p for j, p in enumerate(parts) if j != i]), parts[i]) for i in range(folds)]


def validation_split(count: int, fraction: float, seed: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """The paper's 90/10 split (fraction = 0.1): (train, validation) indices."""
    order = np.random.default_rng(seed).permutation(count)
    cut = max(1, round(count * fraction))
    return order[cut:], order[:cut]
