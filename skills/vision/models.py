"""The networks in torch and their files (their training is the lab's: `nicol.lab.vision.learn`).

- `ImageCnn`: a 96 x 64 RGB picture (values in [0, 1]) -> 8 joint values (the end-to-end pipeline). The paper's
  hyperopt result: conv 32 filters 3x3, conv 8 filters 5x5, dense 256, dense 160. The paper gives no strides; each
  conv here is followed by 2x2 max pooling, without which the first dense layer alone would hold 10.7 M weights
  (43 MB) instead of 0.56 M, too big to ship with the code.
- `KeypointCnn`: a 96 x 64 picture -> the object's top and bottom in it, coarse then fine -> table x, y (see its class).
- `FeatureMlp`: the colour detector's 6 numbers -> one dense layer of 180 ReLU units -> table x, y.

Inputs and targets are standardised with statistics of the training split, kept in the model's buffers so a saved
model carries them. `build_model` seeds the initial weights, so a model is a function of its seed.
"""

from __future__ import annotations

import io
import json
import pickle
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from nicol.config.files import BYTES_PER_MIB, read_bounded_bytes, read_bounded_text
from nicol.skills.vision.detector import VisionError

IMAGE_SHAPE = (3, 64, 96)  # channels, height, width


class _Standardised(nn.Module):
    """Holds input and target mean / std as buffers; subclasses map standardised inputs to standardised targets."""

    input_mean: torch.Tensor
    input_std: torch.Tensor
    target_mean: torch.Tensor
    target_std: torch.Tensor

    def __init__(self, input_size: int, outputs: int) -> None:
        super().__init__()
        self.outputs = outputs
        self.register_buffer("input_mean", torch.zeros(input_size))
        self.register_buffer("input_std", torch.ones(input_size))
        self.register_buffer("target_mean", torch.zeros(outputs))
        self.register_buffer("target_std", torch.ones(outputs))

    def set_statistics(self, inputs: torch.Tensor | None, targets: torch.Tensor) -> None:
        with torch.no_grad():
            if inputs is not None:
                self.input_mean.copy_(inputs.mean(dim=0))
                self.input_std.copy_(inputs.std(dim=0).clamp_min(1e-6))
            self.target_mean.copy_(targets.mean(dim=0))
            self.target_std.copy_(targets.std(dim=0).clamp_min(1e-6))

    def standardise_targets(self, targets: torch.Tensor) -> torch.Tensor:
        return (targets - self.target_mean) / self.target_std

    def predict(self, inputs: torch.Tensor) -> torch.Tensor:
        """Targets in their own units (metres, radians)."""
        with torch.no_grad():
            result: torch.Tensor = self(inputs) * self.target_std + self.target_mean
        return result


class ImageCnn(_Standardised):
    def __init__(self, outputs: int) -> None:
        super().__init__(1, outputs)  # images are already in [0, 1]: no input statistics
        channels, height, width = IMAGE_SHAPE
        self.features = nn.Sequential(
            nn.Conv2d(channels, 32, 3),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(32, 8, 5),
            nn.ReLU(),
            nn.MaxPool2d(2),
        )
        flat = 8 * (((height - 2) // 2 - 4) // 2) * (((width - 2) // 2 - 4) // 2)
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(flat, 256),
            nn.ReLU(),
            nn.Linear(256, 160),
            nn.ReLU(),
            nn.Linear(160, outputs),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.head(self.features(images))
        return result


class KeypointCnn(_Standardised):
    """A 96 x 64 picture -> table x, y through the object's top and bottom in the picture, found coarse then fine.

    Why not the paper's CNN for x, y: its pooling and dense layers must learn where things are from scratch, and the
    object is 1-3 pixels wide; it stays at 4-5 mm. Here the work is split the way a keypoint detector splits it:
    1. `coarse`: a full-resolution map (conv 3x3, 8 filters, conv 1x1) whose highest pixel is the object's top,
       trained as a choice among the picture's 6,144 pixels;
    2. `fine`: a 16 x 16 crop around that pixel through a small CNN (conv 3x3 twice, pooling, conv 3x3, dense 128)
       that places the top and the bottom to a few hundredths of a pixel, trained on where the colour detector found
       them in the full frame; during training the crop is shifted at random by up to 3 pixels, so the fine CNN never
       relies on the coarse one being exact;
    3. `head`: an MLP (dense 160, 160) from the two keypoints to the table.
    Outside training the fine CNN looks at nine crops, shifted by a pixel each way, and the keypoints are their mean:
    its errors differ from crop to crop, and in trials the mean took 0.3-0.4 mm off the median error.
    """

    CROP_PX = 16
    CROP_JITTER_PX = 3
    CROP_SHIFTS_PX = tuple((dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1))

    def __init__(self, outputs: int, channels: int = 32) -> None:
        super().__init__(1, outputs)
        _, height, width = IMAGE_SHAPE
        crop = self.CROP_PX
        self.coarse = nn.Sequential(nn.Conv2d(IMAGE_SHAPE[0], 8, 3, padding=1), nn.ReLU(), nn.Conv2d(8, 1, 1))
        self.fine = nn.Sequential(
            nn.Conv2d(IMAGE_SHAPE[0], channels, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(channels * (crop // 2) ** 2, 128),
            nn.ReLU(),
            nn.Linear(128, 4),
        )
        self.head = nn.Sequential(nn.Linear(4, 160), nn.ReLU(), nn.Linear(160, 160), nn.ReLU(), nn.Linear(160, outputs))
        self.register_buffer("picture_centre_px", torch.tensor([width / 2, height / 2] * 2), persistent=False)
        self.register_buffer("crop_offsets", torch.arange(crop), persistent=False)

    picture_centre_px: torch.Tensor
    crop_offsets: torch.Tensor

    def coarse_logits(self, images: torch.Tensor) -> torch.Tensor:
        """(N, height * width): how much each pixel looks like the object's top."""
        logits: torch.Tensor = self.coarse(images).flatten(1)
        return logits

    def top_pixel(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 2) integer x, y of the coarse map's highest pixel."""
        width = IMAGE_SHAPE[2]
        index = self.coarse_logits(images).argmax(1)
        return torch.stack([index % width, index // width], 1)

    def refine(self, images: torch.Tensor, around_px: torch.Tensor) -> torch.Tensor:
        """(N, S, 2, 2) top and bottom x, y [picture pixels] from crops centred on `around_px` (N, S, 2 integers)."""
        half = self.CROP_PX // 2
        padded = nn.functional.pad(images, (half, half, half, half), mode="replicate").permute(0, 2, 3, 1)
        origin = around_px - half  # each crop's top-left pixel in the picture
        # Beyond the padding (a shifted crop at the border) the outermost padded pixel repeats.
        columns = (origin[..., 0:1] + half + self.crop_offsets).clamp(0, padded.shape[2] - 1)[:, :, None, :]
        rows = (origin[..., 1:2] + half + self.crop_offsets).clamp(0, padded.shape[1] - 1)[:, :, :, None]
        sample = torch.arange(len(images), device=images.device)[:, None, None, None]
        patches = padded[sample, rows, columns]  # N, S, crop, crop, channels
        crops = patches.flatten(0, 1).permute(0, 3, 1, 2)
        offsets: torch.Tensor = self.fine(crops).reshape(*around_px.shape[:2], 2, 2)  # -1 .. 1 across the crop
        return origin[:, :, None, :].float() + (offsets + 1.0) * half

    def keypoints(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 2, 2): the object's top and bottom x, y in picture pixels (pixel centres at .5), the mean of 9 crops."""
        shifts = torch.tensor(self.CROP_SHIFTS_PX, device=images.device)
        return self.refine(images, self.top_pixel(images)[:, None, :] + shifts).mean(1)

    def table_xy(self, keypoints_px: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.head((keypoints_px.flatten(1) - self.picture_centre_px) / (IMAGE_SHAPE[1] / 2))
        return result

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.table_xy(self.keypoints(images))

    def guided_loss(
        self,
        images: torch.Tensor,
        keypoints_px: torch.Tensor,
        standardised_targets: torch.Tensor,
        keypoint_weight: float,
        generator: torch.Generator,
    ) -> torch.Tensor:
        """The three stages' losses: the top's pixel, both keypoints from a shifted crop, the table x, y."""
        _, height, width = IMAGE_SHAPE
        top = keypoints_px[:, 0].floor().long()
        top = torch.stack([top[:, 0].clamp(0, width - 1), top[:, 1].clamp(0, height - 1)], 1)
        coarse = nn.functional.cross_entropy(self.coarse_logits(images), top[:, 1] * width + top[:, 0])
        shift = torch.randint(-self.CROP_JITTER_PX, self.CROP_JITTER_PX + 1, top.shape, generator=generator)
        found = self.refine(images, (top + shift)[:, None, :])[:, 0]
        fine = nn.functional.smooth_l1_loss(found, keypoints_px, beta=0.05)
        table = nn.functional.mse_loss(self.table_xy(found), standardised_targets)
        return coarse + keypoint_weight * fine + table


def object_keypoints(detector_px: npt.ArrayLike, frame_size_px: tuple[int, int]) -> torch.Tensor:
    """The detector's top and bottom centres (N, 6 numbers in full-frame pixels) in 96 x 64 picture pixels (N, 2, 2).

    Both are continuous coordinates whose pixel centres sit at .5, as area averaging maps one frame onto the other.
    """
    numbers = torch.tensor(np.asarray(detector_px, dtype=np.float32))
    width, height = frame_size_px
    scale = torch.tensor([IMAGE_SHAPE[2] / width, IMAGE_SHAPE[1] / height], dtype=torch.float32)
    centres = torch.stack([numbers[:, 0:2], numbers[:, 3:5]], dim=1)
    return (centres + 0.5) * scale


class FeatureMlp(_Standardised):
    def __init__(self, inputs: int = 6, outputs: int = 2, hidden: int = 180) -> None:
        super().__init__(inputs, outputs)
        self.layers = nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = self.layers((features - self.input_mean) / self.input_std)
        return result


def images_to_tensor(images: npt.NDArray[np.uint8]) -> torch.Tensor:
    """(N, 64, 96, 3) uint8 -> (N, 3, 64, 96) float32 in [0, 1]."""
    if images.ndim != 4 or images.shape[1:] != (IMAGE_SHAPE[1], IMAGE_SHAPE[2], IMAGE_SHAPE[0]):
        raise VisionError(f"expected images of shape (N, 64, 96, 3), got {images.shape}")
    return torch.from_numpy(np.ascontiguousarray(images.transpose(0, 3, 1, 2))).float() / 255.0


def build_model(kind: str, outputs: int, seed: int) -> _Standardised:
    """A freshly initialised model, its weights a function of `seed` alone."""
    torch.manual_seed(seed)
    if kind == "cnn":
        return ImageCnn(outputs)
    if kind == "mlp":
        return FeatureMlp(outputs=outputs)
    if kind == "keypoints":
        return KeypointCnn(outputs)
    raise VisionError(f"unknown model kind {kind!r}; choose cnn, keypoints or mlp")


# --- files ------------------------------------------------------------------------------------------------------

MAX_WEIGHTS_FILE_BYTES = 64 * BYTES_PER_MIB  # the shipped CNN's state dict is 1.2 MiB
MAX_MODEL_CARD_BYTES = 1 * BYTES_PER_MIB  # a card is ~2 KiB of JSON
_REASON_MAX_CHARS = 100  # torch's and json's messages are cut to this (torch's run to several paragraphs)


@dataclass(frozen=True)
class ModelCard:
    """What a weights file is and how it was made, written next to it as JSON."""

    kind: str  # cnn or mlp
    target: str  # xy or joints
    outputs: int
    dataset: dict[str, Any]
    train: dict[str, Any]
    command: str
    trained_area_m: dict[str, tuple[float, float]]
    validation: dict[str, float]
    frame_size_px: tuple[int, int] = (640, 480)


def save_model(model: _Standardised, card: ModelCard, path: Path) -> None:
    """`path` (.pt, the state dict) and `path` with .json (the card)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), path)
    path.with_suffix(".json").write_text(json.dumps(asdict(card), indent=2) + "\n")


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _card_problem(raw: object) -> str | None:
    """What makes a parsed card unusable (the fields a locator reads), or None."""
    if not isinstance(raw, dict):
        return f"expected a JSON object, got {type(raw).__name__}"
    for name, kind in (("kind", str), ("target", str), ("outputs", int)):
        if not isinstance(raw.get(name), kind) or isinstance(raw.get(name), bool):
            return f"{name!r} must be {'text' if kind is str else 'a whole number'}"
    area = raw.get("trained_area_m")
    if not isinstance(area, dict) or not all(
        isinstance(area.get(axis), list | tuple) and len(area[axis]) == 2 and all(map(_is_number, area[axis]))
        for axis in ("x", "y")
    ):
        return "'trained_area_m' must give x and y as [low, high] in metres"
    size = raw.get("frame_size_px", [640, 480])
    if not (isinstance(size, list | tuple) and len(size) == 2 and all(isinstance(v, int) and v > 0 for v in size)):
        return "'frame_size_px' must be [width, height] in pixels"
    return None


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return text if len(text) <= _REASON_MAX_CHARS else text[: _REASON_MAX_CHARS - 3] + "..."


def read_json_file(path: Path, max_bytes: int, what: str, error: type[VisionError] = VisionError) -> Any:
    """The JSON a file holds, read bounded (`max_bytes`); `error` naming the file (and line) when it is not JSON or
    is nested deeper than the parser recurses."""
    text = read_bounded_text(path, max_bytes, what=f"a {what}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as bad:
        raise error(f"{path}:{bad.lineno}: not a {what} (invalid JSON: {bad.msg})") from None
    except RecursionError:
        raise error(f"{path}: not a {what} (nested too deeply)") from None


def load_card(card_path: Path) -> ModelCard:
    """A model card, read bounded (`MAX_MODEL_CARD_BYTES`) and checked; VisionError naming the file otherwise."""
    raw = read_json_file(card_path, MAX_MODEL_CARD_BYTES, "model card")
    problem = _card_problem(raw)
    if problem is not None:
        raise VisionError(f"{card_path}: not a model card ({problem})")
    try:
        return ModelCard(**raw)
    except TypeError as error:
        raise VisionError(f"{card_path}: not a model card ({_first_line(error)})") from None


def load_model(path: Path) -> tuple[_Standardised, ModelCard]:
    """A saved model and its card; tensors only (`weights_only`), nothing fetched from anywhere.

    Both files are read bounded (`MAX_WEIGHTS_FILE_BYTES`, `MAX_MODEL_CARD_BYTES`) and must be regular files, so a
    weights folder a user names cannot hang or flood the locator; a damaged file is one VisionError naming it.
    """
    card_path = path.with_suffix(".json")
    if not path.exists() or not card_path.exists():
        raise VisionError(f"{path}: model weights or their card ({card_path.name}) missing")
    card = load_card(card_path)
    model = build_model(card.kind, card.outputs, seed=0)
    weights = read_bounded_bytes(path, MAX_WEIGHTS_FILE_BYTES, what="a weights file")
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError, KeyError, AttributeError) as error:
        raise VisionError(f"{path}: not a weights file ({_first_line(error)})") from None
    try:
        model.load_state_dict(state)
    except (RuntimeError, TypeError, ValueError, AttributeError, KeyError) as error:
        raise VisionError(
            f"{path}: weights do not fit a {card.kind} with {card.outputs} outputs ({_first_line(error)})"
        ) from None
    model.eval()
    return model, card
