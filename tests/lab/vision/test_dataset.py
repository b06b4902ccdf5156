"""Datasets: the same seed gives the same samples for any worker count, and an interrupted run resumes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from nicol.hardware.model.batch_fk import ChainFK
from nicol.hardware.model.grasp_rotations import PAPER_GRASP_ROTATION_RIGHT
from nicol.hardware.sim.world import SimObject, SimWorld
from nicol.hardware.world import ObjectConfig
from nicol.lab.vision import dataset as dataset_module
from nicol.lab.vision.dataset import (
    REJECT_NO_IK,
    DatasetError,
    DatasetSpec,
    load_dataset,
    make_dataset,
    shard_name,
)
from nicol.lab.vision.scene import AREA_X_M, AREA_Y_M, OBJECT_MID_HEIGHT_Z_M
from nicol.skills.ik.base import IKSolver, IKTolerance

TINY = DatasetSpec(samples=6, seed=5, shard_size=3, solver="none")


def test_a_dataset_is_the_same_for_any_worker_count(tmp_path: Path) -> None:
    make_dataset(TINY, tmp_path / "one", workers=1)
    make_dataset(TINY, tmp_path / "two", workers=2)
    one, two = load_dataset(tmp_path / "one", complete_only=True), load_dataset(tmp_path / "two", complete_only=True)
    assert len(one) == 6
    assert np.array_equal(one.images, two.images)
    assert np.array_equal(one.table_xy_m, two.table_xy_m)
    assert np.array_equal(one.detector_px, two.detector_px)
    assert one.images.shape == (6, 64, 96, 3) and one.images.dtype == np.uint8
    x, y = one.table_xy_m[:, 0], one.table_xy_m[:, 1]
    assert ((AREA_X_M[0] <= x) & (x <= AREA_X_M[1]) & (AREA_Y_M[0] <= y) & (y <= AREA_Y_M[1])).all()
    assert np.isnan(one.joints_rad).all()  # made without a solver: no labels
    assert len(np.unique(one.scene[:, 18])) == 6  # the lighting differs per sample


def test_an_interrupted_run_keeps_its_shards_and_resumes(tmp_path: Path) -> None:
    folder = tmp_path / "resumed"
    first = make_dataset(TINY, folder, stop_after_shards=1)
    assert first.made_shards == 1
    manifest = json.loads((folder / "manifest.json").read_text())
    assert list(manifest["shards"]) == ["0"] and not manifest["complete"]
    with pytest.raises(DatasetError, match="shards made"):
        load_dataset(folder, complete_only=True)
    kept_bytes = (folder / shard_name(0)).read_bytes()
    second = make_dataset(TINY, folder)
    assert (second.kept_shards, second.made_shards) == (1, 1)
    assert (folder / shard_name(0)).read_bytes() == kept_bytes  # not made again
    make_dataset(TINY, tmp_path / "whole")
    resumed, whole = load_dataset(folder, complete_only=True), load_dataset(tmp_path / "whole")
    assert np.array_equal(resumed.images, whole.images)
    assert np.array_equal(resumed.sample_index, np.arange(6))


def test_continuing_with_another_spec_is_refused(tmp_path: Path) -> None:
    make_dataset(TINY, tmp_path, stop_after_shards=1)
    other = DatasetSpec(samples=6, seed=6, shard_size=3, solver="none")
    with pytest.raises(DatasetError, match=r"manifest.json: spec"):
        make_dataset(other, tmp_path)


def test_a_damaged_manifest_names_the_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "manifest.json").write_text('{\n  "format_version": 1,\n  oops\n}')
    with pytest.raises(DatasetError, match=r"manifest.json:3"):
        load_dataset(tmp_path)


def test_gaikpy_labels_reach_the_grasp(tmp_path: Path) -> None:
    spec = DatasetSpec(samples=3, seed=2, shard_size=3, solver="gaikpy", ik_budget_s=0.05)
    make_dataset(spec, tmp_path)
    data = load_dataset(tmp_path)
    fk = ChainFK("r_tool0")
    poses = fk.forward(data.joints_rad)
    wanted = np.column_stack([data.table_xy_m, np.full(3, OBJECT_MID_HEIGHT_Z_M)])
    assert (np.linalg.norm(poses[:, :3, 3] - wanted, axis=1) < 0.0011).all()  # the label tolerance, 1 mm / 1 deg
    angles = [
        np.degrees(np.arccos(np.clip((np.trace(PAPER_GRASP_ROTATION_RIGHT.T @ p[:3, :3]) - 1) / 2, -1, 1)))
        for p in poses
    ]
    assert max(angles) < 1.1
    assert (data.joints_rad >= fk.lower - 1e-9).all() and (data.joints_rad <= fk.upper + 1e-9).all()


def test_draws_without_an_ik_solution_are_redrawn_and_recorded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, scripted_solver: type[IKSolver]
) -> None:
    solver = scripted_solver(lambda target, tolerance: target.position_m[0] < 0.5)  # near targets only
    monkeypatch.setattr(dataset_module, "labelling_solver", lambda name, active_joints, rng: solver)
    spec = DatasetSpec(samples=6, seed=1, shard_size=6, solver="kdl", label_tolerance_m=0.002, label_tolerance_deg=3.0)
    make_dataset(spec, tmp_path)  # in this process
    assert set(solver.asked) == {IKTolerance(0.002, 3.0)}  # every label is asked for the spec's tolerance
    data = load_dataset(tmp_path)
    assert (data.table_xy_m[:, 0] < 0.5).all()
    refused = data.rejected_xy_m[data.rejected_reason == REJECT_NO_IK]
    assert len(refused) >= 1 and (refused[:, 0] >= 0.5).all()
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["totals"]["rejected_no_ik"] == len(refused)


def test_six_active_joints_hold_the_wrist_at_zero(tmp_path: Path) -> None:
    spec = DatasetSpec(samples=2, seed=4, shard_size=2, solver="gaikpy", ik_budget_s=0.1, active_joints=6)
    make_dataset(spec, tmp_path)
    assert (load_dataset(tmp_path).joints_rad[:, 6:] == 0.0).all()


def test_bad_specs_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="active_joints"):
        DatasetSpec(samples=5, active_joints=5)
    with pytest.raises(DatasetError, match="unknown IK solver 'nope'"):
        DatasetSpec(samples=5, solver="nope")
    with pytest.raises(DatasetError, match="label tolerances must be positive"):
        DatasetSpec(samples=5, label_tolerance_m=0.0)
    with pytest.raises(DatasetError, match="only gaikpy labels with 7"):
        make_dataset(DatasetSpec(samples=1, solver="kdl", active_joints=7), tmp_path)


def test_a_task_interrupted_mid_scene_leaves_the_worker_a_whole_scene_for_its_next(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ray's cancel interrupts a worker's task wherever it is: here between taking the object off and putting it
    back with new shades. The worker's next task must not find the half-rebuilt scene."""
    real_add = SimWorld.add_object
    interrupted: list[bool] = []

    def add_once_interrupted(self: SimWorld, item: ObjectConfig) -> SimObject:
        if not interrupted:
            interrupted.append(True)
            raise KeyboardInterrupt
        return real_add(self, item)

    (tmp_path / "out").mkdir()
    dataset_module.make_shard(TINY, 0, str(tmp_path / "out"))  # this process's scene, built and kept
    monkeypatch.setattr(SimWorld, "add_object", add_once_interrupted)
    with pytest.raises(KeyboardInterrupt):
        dataset_module.make_shard(TINY, 1, str(tmp_path / "out"))
    summary = dataset_module.make_shard(TINY, 1, str(tmp_path / "out"))
    assert summary.samples == 3 and (tmp_path / "out" / shard_name(1)).is_file()
