"""Datasets for the visuomotor experiments: eye pictures of the grasp object, its table x, y and a grasp's joints.

Layout of a dataset folder:

- `manifest.json`: the spec the data was made with, one entry per finished shard, and the totals.
- `shard_00000.npz` ...: `shard_size` accepted samples each (the last one fewer), NumPy arrays: `images` uint8 (N,
  64, 96, 3), the 96 x 64 eye picture; `table_xy_m` (N, 2); `joints_rad` (N, 8), the labelling solver's grasp
  solution to the spec's label tolerance (NaN when made without a solver); `ik_errors` (N, 2), its position [m] and
  orientation [deg] error; `detector_px` (N, 6), the colour detector's numbers on the full frame (top x, y, radius,
  bottom x, y, radius, in pixels of a `frame_size_px` frame: the full 640 x 480 frames are not stored, the
  detector's 6 numbers are all the colour pipeline uses); `scene` (N, 25), every random draw (`SCENE_ROW_FIELDS`);
  `sample_index` (N,); `rejected_xy_m` (M, 2) and `rejected_reason` (M,) for the positions drawn and refused (0: no
  IK solution, 1: the detector did not see the object).

Sample i is drawn from `SeedSequence([seed, i, attempt])`, so a dataset is the same for any worker count, and a
resumed run continues exactly where the interrupted one stopped: finished shards are kept, the rest are made.
(IK solvers stop at a time budget, so a label whose solve ran out of time can differ on a slower machine.)
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import zipfile
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from nicol.config.errors import one_line
from nicol.config.files import BYTES_PER_MIB, open_regular_file
from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.grasp_rotations import PAPER_GRASP_ROTATION_RIGHT
from nicol.hardware.sim.config import SimConfig
from nicol.lab.vision.scene import (
    OBJECT_MID_HEIGHT_Z_M,
    SCENE_ROW_FIELDS,
    Randomisation,
    VisionScene,
    downsample,
    draw_scene,
)
from nicol.skills.ik.base import IKSolver, IKTarget, IKTolerance, make_solver, solver_names
from nicol.skills.ik.gaikpy import NAME as GAIKPY_NAME
from nicol.skills.ik.gaikpy import GAIKPySolver
from nicol.skills.vision.detector import ColourDetector, VisionError
from nicol.skills.vision.models import read_json_file

MANIFEST = "manifest.json"
FORMAT_VERSION = 1
NO_SOLVER = "none"
REJECT_NO_IK = 0
REJECT_NOT_SEEN = 1
MAX_ATTEMPTS_PER_SAMPLE = 50
GRASP_QUATERNION_XYZW: tuple[float, float, float, float] = tuple(  # type: ignore[assignment]
    float(v) for v in Rotation.from_matrix(PAPER_GRASP_ROTATION_RIGHT).as_quat()
)


class DatasetError(VisionError):
    """A dataset folder that cannot be used or continued (a different spec, a damaged shard or manifest)."""


@dataclass(frozen=True)
class DatasetSpec:
    """What a dataset is made of; a resumed run must ask for the same spec."""

    samples: int
    seed: int = 0
    shard_size: int = 100
    active_joints: int = 8
    solver: str = "gaikpy"
    ik_budget_s: float = 1.0
    randomisation: Randomisation = field(default_factory=Randomisation)
    # A label must reach the grasp far inside the paper's 10 mm / 20 deg: a position the arm reaches only to 9 mm
    # would leave the vision error no room, so a grasp there fails whatever the locator does.
    label_tolerance_m: float = 0.001
    label_tolerance_deg: float = 1.0

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise DatasetError(f"samples must be at least 1, got {self.samples}")
        if self.shard_size < 1:
            raise DatasetError(f"shard_size must be at least 1, got {self.shard_size}")
        if self.active_joints not in (6, 7, 8):
            raise DatasetError(f"active_joints must be 6, 7 or 8 (as in the paper), got {self.active_joints}")
        if self.solver != NO_SOLVER and self.solver not in solver_names():
            known = ", ".join([*solver_names(), NO_SOLVER])
            raise DatasetError(f"unknown IK solver {self.solver!r} for the labels; known: {known}")
        if self.ik_budget_s <= 0:
            raise DatasetError(f"ik_budget_s must be positive, got {self.ik_budget_s}")
        if self.label_tolerance_m <= 0 or self.label_tolerance_deg <= 0:
            raise DatasetError(
                f"label tolerances must be positive, got {self.label_tolerance_m} m, {self.label_tolerance_deg} deg"
            )

    @property
    def shard_count(self) -> int:
        return (self.samples + self.shard_size - 1) // self.shard_size

    def shard_range(self, shard: int) -> range:
        start = shard * self.shard_size
        return range(start, min(self.samples, start + self.shard_size))

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> DatasetSpec:
        values = dict(data)
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values["randomisation"].items()}
        values["randomisation"] = Randomisation(**fields)
        return cls(**values)


@dataclass(frozen=True)
class ShardSummary:
    shard: int
    file: str
    samples: int
    rejected_no_ik: int
    rejected_not_seen: int
    seconds: float


def shard_name(shard: int) -> str:
    return f"shard_{shard:05d}.npz"


def grasp_target(table_xy_m: tuple[float, float]) -> IKTarget:
    """The paper's grasp: r_tool0 at the object's mid-height, fingers along +x, palm sideways."""
    return IKTarget("right", (table_xy_m[0], table_xy_m[1], OBJECT_MID_HEIGHT_Z_M), GRASP_QUATERNION_XYZW)


class GraspLabeller:
    """Grasp joints for a table position: a fresh solver per sample, seeded from that sample's stream."""

    def __init__(self, spec: DatasetSpec) -> None:
        self.spec = spec

    def solve(
        self, table_xy_m: tuple[float, float], rng: np.random.Generator
    ) -> tuple[FloatArray, float, float] | None:
        if self.spec.solver == NO_SOLVER:
            return np.full(8, np.nan), float("nan"), float("nan")
        solver = labelling_solver(self.spec.solver, self.spec.active_joints, rng)  # the sample's own stream
        tolerance = IKTolerance(self.spec.label_tolerance_m, self.spec.label_tolerance_deg)
        result = solver.solve(grasp_target(table_xy_m), budget_s=self.spec.ik_budget_s, tolerance=tolerance)
        if not result.reached or result.joints_rad is None:
            return None
        joints = np.zeros(8)
        joints[: len(result.joints_rad)] = result.joints_rad  # inactive joints stay at zero
        return joints, result.position_error_m, result.orientation_error_deg


def labelling_solver(name: str, active_joints: int, rng: np.random.Generator) -> IKSolver:
    """The paper held the joints past `active_joints` at zero; of the solvers only GAIKPy can be told to."""
    if active_joints == 8:
        return make_solver(name, "right", rng)
    if name == GAIKPY_NAME:
        return GAIKPySolver("right", rng, active_joints=active_joints)
    raise DatasetError(f"only {GAIKPY_NAME} labels with {active_joints} active joints; {name!r} moves all 8")


# One scene per worker process, reused across its shards (building the world is the slow part of a first sample).
_SCENES: dict[int, VisionScene] = {}


def _scene() -> VisionScene:
    pid = os.getpid()
    if pid not in _SCENES:
        _SCENES[pid] = VisionScene()
    return _SCENES[pid]


def _forget_scene() -> None:
    """Drop this process's scene: a task stopped mid-draw (Ray's cancel interrupts it) may leave it half rebuilt."""
    scene = _SCENES.pop(os.getpid(), None)
    if scene is not None:
        with contextlib.suppress(Exception):
            scene.close()


def _draw_samples(
    spec: DatasetSpec, shard: int, scene: VisionScene
) -> tuple[dict[str, list[Any]], list[tuple[float, float]], list[int]]:
    """The accepted samples of one shard (column by column), and the positions refused on the way with why."""
    detector = ColourDetector()
    labeller = GraspLabeller(spec)
    columns: dict[str, list[Any]] = {
        k: [] for k in ("images", "table_xy_m", "joints_rad", "ik_errors", "detector_px", "scene", "sample_index")
    }
    rejected_xy: list[tuple[float, float]] = []
    rejected_reason: list[int] = []
    for index in spec.shard_range(shard):
        for attempt in range(MAX_ATTEMPTS_PER_SAMPLE):
            rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index, attempt]))
            draw = draw_scene(rng, spec.randomisation, scene.config)
            label = labeller.solve(draw.table_xy_m, rng)  # before rendering: a refused position costs no picture
            if label is None:
                rejected_xy.append(draw.table_xy_m)
                rejected_reason.append(REJECT_NO_IK)
                continue
            frame = scene.render(draw)
            detection = detector.detect(frame)
            if detection is None:
                rejected_xy.append(draw.table_xy_m)
                rejected_reason.append(REJECT_NOT_SEEN)
                continue
            joints, position_error_m, orientation_error_deg = label
            columns["images"].append(downsample(frame))
            columns["table_xy_m"].append(draw.table_xy_m)
            columns["joints_rad"].append(joints)
            columns["ik_errors"].append((position_error_m, orientation_error_deg))
            columns["detector_px"].append(detection.features())
            columns["scene"].append(draw.as_row())
            columns["sample_index"].append(index)
            break
        else:
            raise DatasetError(f"sample {index}: no usable position in {MAX_ATTEMPTS_PER_SAMPLE} draws")
    return columns, rejected_xy, rejected_reason


def make_shard(spec: DatasetSpec, shard: int, out_dir: str) -> ShardSummary:
    """Make one shard and write it atomically; the worker function for the process pool and for Ray alike."""
    started = time.perf_counter()
    try:
        columns, rejected_xy, rejected_reason = _draw_samples(spec, shard, _scene())
    except BaseException:
        _forget_scene()  # the next task in this worker builds a whole one
        raise
    arrays = {
        "images": np.stack(columns["images"]).astype(np.uint8),
        "table_xy_m": np.asarray(columns["table_xy_m"], dtype=np.float64),
        "joints_rad": np.asarray(columns["joints_rad"], dtype=np.float64),
        "ik_errors": np.asarray(columns["ik_errors"], dtype=np.float64),
        "detector_px": np.asarray(columns["detector_px"], dtype=np.float64),
        "scene": np.asarray(columns["scene"], dtype=np.float64),
        "sample_index": np.asarray(columns["sample_index"], dtype=np.int64),
        "rejected_xy_m": np.asarray(rejected_xy, dtype=np.float64).reshape(-1, 2),
        "rejected_reason": np.asarray(rejected_reason, dtype=np.int8),
    }
    folder = Path(out_dir)
    final = folder / shard_name(shard)
    partial = folder / f".{shard_name(shard)}.{os.getpid()}.partial.npz"
    np.savez_compressed(partial, **arrays)  # type: ignore[arg-type]
    os.replace(partial, final)  # a shard is there complete or not at all
    return ShardSummary(
        shard,
        final.name,
        len(columns["images"]),
        rejected_reason.count(REJECT_NO_IK),
        rejected_reason.count(REJECT_NOT_SEEN),
        time.perf_counter() - started,
    )


# --- the manifest -----------------------------------------------------------------------------------------------


MAX_MANIFEST_BYTES = 16 * BYTES_PER_MIB  # a manifest of 10,000 samples is ~50 KiB
MAX_SHARD_FILE_BYTES = 4096 * BYTES_PER_MIB  # a shard of 100 samples is ~2 MiB; the bound is for what is not one


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    path = folder / MANIFEST
    if not path.exists():
        return None
    data = read_json_file(path, MAX_MANIFEST_BYTES, "dataset manifest", DatasetError)
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: not a dataset manifest (expected a JSON object, got {type(data).__name__})")
    if data.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{path}: format_version {data.get('format_version')!r}, expected {FORMAT_VERSION}")
    return data


def _write_manifest(folder: Path, data: dict[str, Any]) -> None:
    path = folder / MANIFEST
    partial = folder / f".{MANIFEST}.partial"
    partial.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(partial, path)


def _totals(shards: Sequence[dict[str, Any]]) -> dict[str, float]:
    samples = sum(int(s["samples"]) for s in shards)
    no_ik = sum(int(s["rejected_no_ik"]) for s in shards)
    not_seen = sum(int(s["rejected_not_seen"]) for s in shards)
    worker_s = sum(float(s["seconds"]) for s in shards)
    drawn = samples + no_ik + not_seen
    return {
        "samples": samples,
        "rejected_no_ik": no_ik,
        "rejected_not_seen": not_seen,
        "rejection_rate": (no_ik + not_seen) / drawn if drawn else 0.0,
        "worker_seconds": worker_s,
    }


@dataclass
class GenerationReport:
    """What a `make_dataset` call did: shards made now and before, wall time, samples per second."""

    folder: Path
    made_shards: int
    kept_shards: int
    samples_made: int
    wall_s: float
    totals: dict[str, float]

    @property
    def samples_per_s(self) -> float:
        return self.samples_made / self.wall_s if self.wall_s > 0 else 0.0


ProgressCallback = Callable[[ShardSummary], None]


def _pending_shards(spec: DatasetSpec, folder: Path) -> tuple[dict[str, Any], list[int]]:
    manifest = _read_manifest(folder)
    if manifest is None:
        eye = SimConfig().cameras.left_eye
        manifest = {
            "format_version": FORMAT_VERSION,
            "spec": spec.to_json(),
            "frame_size_px": [eye.width_px, eye.height_px],
            "shards": {},
            "runs": [],
        }
    elif DatasetSpec.from_json(manifest["spec"]) != spec:
        raise DatasetError(
            f"{folder / MANIFEST}: spec: the folder holds a dataset made with {manifest['spec']}; "
            "use the same options to continue it, or another --out"
        )
    done = {int(k) for k, entry in manifest["shards"].items() if (folder / entry["file"]).exists()}
    manifest["shards"] = {k: v for k, v in manifest["shards"].items() if int(k) in done}
    return manifest, [shard for shard in range(spec.shard_count) if shard not in done]


def make_dataset(
    spec: DatasetSpec,
    out_dir: Path,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    on_shard: ProgressCallback | None = None,
    stop_after_shards: int | None = None,
    command: str | None = None,
) -> GenerationReport:
    """Make the missing shards of `spec` in `out_dir` (a new folder, or one an interrupted run left).

    `stop_after_shards` ends the run early after that many new shards, as an interruption would.
    """
    if workers < 1:
        raise DatasetError(f"workers must be at least 1, got {workers}")
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    manifest, pending = _pending_shards(spec, folder)
    kept = spec.shard_count - len(pending)
    if stop_after_shards is not None:
        pending = pending[:stop_after_shards]
    _write_manifest(folder, manifest)
    started = time.perf_counter()
    made: list[ShardSummary] = []

    def record(summary: ShardSummary) -> None:
        manifest["shards"][str(summary.shard)] = asdict(summary)
        manifest["totals"] = _totals(list(manifest["shards"].values()))
        _write_manifest(folder, manifest)
        made.append(summary)
        if on_shard is not None:
            on_shard(summary)

    if ray_address is not None:
        _run_on_ray(spec, pending, folder, ray_address, record)
    elif workers == 1:
        for shard in pending:
            record(make_shard(spec, shard, str(folder)))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(make_shard, spec, shard, str(folder)) for shard in pending]
            for future in as_completed(futures):
                record(future.result())
    wall_s = time.perf_counter() - started
    manifest["totals"] = _totals(list(manifest["shards"].values()))
    run = {"shards_made": len(made), "wall_s": wall_s, "workers": workers, "ray": ray_address, "command": command}
    manifest["runs"].append(run)
    manifest["complete"] = len(manifest["shards"]) == spec.shard_count
    _write_manifest(folder, manifest)
    return GenerationReport(folder, len(made), kept, sum(s.samples for s in made), wall_s, manifest["totals"])


def _run_on_ray(spec: DatasetSpec, shards: list[int], folder: Path, address: str, record: ProgressCallback) -> None:
    """The same worker function as Ray tasks; the output folder must be shared storage every node can write to.

    A process already connected to Ray (`ray.init` called by the user's script or a test) keeps its connection and
    `address` is not used; otherwise this connects to `address` and disconnects when done, so a local instance it
    started ("local") stops with it.
    """
    try:
        import ray
    except ImportError:
        raise DatasetError(
            "--ray needs Ray, an optional extra: pip install 'nicol-app[ray]' (or leave --ray out)"
        ) from None
    connected_here = not ray.is_initialized()
    if connected_here:
        try:
            ray.init(address=address, log_to_driver=False)
        except (ConnectionError, ValueError) as error:
            reason = one_line(error)
            raise DatasetError(f"--ray {address}: no Ray cluster to use there ({reason})") from None
    try:
        remote = ray.remote(make_shard)
        pending = [remote.remote(spec, shard, str(folder)) for shard in shards]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            try:
                summary: ShardSummary = ray.get(finished[0])
            except ray.exceptions.RayTaskError as error:
                for task in pending:
                    ray.cancel(task)
                if isinstance(error.cause, DatasetError):
                    raise error.cause from None  # the worker's own one-line error, as the process pool gives it
                if isinstance(error.cause, Exception):
                    raise error.cause from error  # the worker's exception, as the process pool raises it
                raise
            record(summary)
    finally:
        if connected_here:
            ray.shutdown()


# --- reading -----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Dataset:
    """A loaded dataset: every shard's arrays concatenated, in sample order."""

    spec: DatasetSpec
    frame_size_px: tuple[int, int]
    images: npt.NDArray[np.uint8]
    table_xy_m: FloatArray
    joints_rad: FloatArray
    ik_errors: FloatArray
    detector_px: FloatArray
    scene: FloatArray
    sample_index: npt.NDArray[np.int64]
    rejected_xy_m: FloatArray
    rejected_reason: npt.NDArray[np.int8]
    commands: tuple[str, ...] = ()  # the command line of each run that made shards

    def __len__(self) -> int:
        return len(self.table_xy_m)


def load_dataset(folder: Path, *, complete_only: bool = False) -> Dataset:
    """Every finished shard in a dataset folder; `complete_only` refuses a folder with shards still to make."""
    folder = Path(folder)
    manifest = _read_manifest(folder)
    if manifest is None:
        raise DatasetError(f"{folder}: no {MANIFEST}: not a dataset folder (make one with `nicol-app dataset make`)")
    spec = DatasetSpec.from_json(manifest["spec"])
    entries = sorted(manifest["shards"].values(), key=lambda entry: int(entry["shard"]))
    if complete_only and len(entries) != spec.shard_count:
        raise DatasetError(f"{folder}: {len(entries)} of {spec.shard_count} shards made; continue the run first")
    if not entries:
        raise DatasetError(f"{folder / MANIFEST}: shards: no finished shard yet")
    parts: dict[str, list[npt.NDArray[Any]]] = {}
    for entry in entries:
        path = folder / entry["file"]
        try:
            shard = open_regular_file(path, MAX_SHARD_FILE_BYTES, what="a dataset shard")
            with shard, np.load(shard) as data:
                for key in data.files:
                    parts.setdefault(key, []).append(data[key])
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
            raise DatasetError(f"{path}: unreadable shard ({error})") from None
    joined = {key: np.concatenate(values) for key, values in parts.items()}
    width, height = manifest.get("frame_size_px", (640, 480))
    if joined["scene"].shape[1] != len(SCENE_ROW_FIELDS):
        raise DatasetError(
            f"{folder}: scene rows have {joined['scene'].shape[1]} fields, expected {len(SCENE_ROW_FIELDS)}"
        )
    return Dataset(
        spec,
        (int(width), int(height)),
        joined["images"],
        joined["table_xy_m"],
        joined["joints_rad"],
        joined["ik_errors"],
        joined["detector_px"],
        joined["scene"],
        joined["sample_index"],
        joined["rejected_xy_m"],
        joined["rejected_reason"],
        tuple(str(run["command"]) for run in manifest.get("runs", []) if run.get("command") and run.get("shards_made")),
    )
