"""The names of the ways `locate` finds an object: one home, light enough for the scenario loader to import."""

from __future__ import annotations

from typing import Literal

LocatePipeline = Literal["describe", "cnn", "colour"]
LOCATE_PIPELINES: tuple[LocatePipeline, ...] = ("describe", "cnn", "colour")
DESCRIBE_PIPELINE: LocatePipeline = "describe"  # any declared object, by its shape, size and colours
# Trained on the paper's object (the red-and-blue cylinder), right half of the table.
LEARNED_PIPELINES: tuple[LocatePipeline, ...] = ("cnn", "colour")
