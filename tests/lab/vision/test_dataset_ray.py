"""Datasets on Ray: the same tasks on a local Ray instance make the same samples as the worker processes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import psutil
import pytest

from nicol.lab.vision.dataset import DatasetError, DatasetSpec, load_dataset, make_dataset, shard_name

ray = pytest.importorskip("ray", reason="Ray comes with the dev extra: pip install -e '.[dev]'")

TINY = DatasetSpec(samples=6, seed=5, shard_size=2, solver="none")
RAY_CPUS = 2
# Ray's servers listen on every interface, so its tests run in a network namespace of their own that has only the
# loopback interface: the outer run starts this module again inside one (`unshare --net`, as root).
LOOPBACK_ONLY_ENV = "NICOL_TEST_LOOPBACK_ONLY"
INSIDE_OWN_NETWORK = os.environ.get(LOOPBACK_ONLY_ENV) == "1"
INNER_RUN_TIMEOUT_S = 240
UNSHARE, IP = shutil.which("unshare"), shutil.which("ip")
CAN_MAKE_OWN_NETWORK = UNSHARE is not None and IP is not None and os.geteuid() == 0
inside_own_network = pytest.mark.skipif(
    not INSIDE_OWN_NETWORK,
    reason="runs inside a loopback-only network, through test_the_ray_tests_pass_on_a_loopback_only_network",
)
PROCESS_EXIT_TIMEOUT_S = 20.0


def _alive(process: psutil.Process) -> bool:
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _wait_until_gone(processes: list[psutil.Process], timeout_s: float) -> list[psutil.Process]:
    """The processes still alive after up to `timeout_s` (Ray's processes exit a moment after `shutdown`)."""
    deadline = time.monotonic() + timeout_s
    alive = [p for p in processes if _alive(p)]
    while alive and time.monotonic() < deadline:
        psutil.wait_procs(alive, timeout=0.2)
        alive = [p for p in alive if _alive(p)]
    return alive


def _processes_of(session_root: Path) -> list[psutil.Process]:
    """This process's children that belong to the Ray instance under `session_root`, and all of theirs.

    Ray's servers name their session folder on their command line; its workers are their children. Other children
    of the test process (a process pool's helpers) are left out.
    """
    found: list[psutil.Process] = []
    for child in psutil.Process().children(recursive=True):
        try:
            if str(session_root) in " ".join(child.cmdline()):
                found += [child, *child.children(recursive=True)]
        except psutil.Error:
            continue
    return list({process.pid: process for process in found}.values())


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """A small Ray instance on this machine only, for this module; stopped with every process it started.

    Its session files go to pytest's temporary folder (a short path: Ray's sockets live there), not /tmp/ray.
    """
    session_root = tmp_path_factory.mktemp("ray")
    ray.init(
        address="local",
        num_cpus=RAY_CPUS,
        include_dashboard=False,
        log_to_driver=False,
        _node_ip_address="127.0.0.1",
        _temp_dir=str(session_root),
    )
    try:
        yield
    finally:
        started = _processes_of(session_root)  # the Ray servers and their workers
        assert {"gcs_server", "raylet"} <= {process.name() for process in started}  # its own processes, found
        ray.shutdown()
        left = _wait_until_gone(started, PROCESS_EXIT_TIMEOUT_S)
        assert not left, f"Ray left processes behind: {[(p.pid, p.name()) for p in left]}"


def _shards(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    shards: dict[str, dict[str, np.ndarray]] = {}
    for path in sorted(folder.glob("shard_*.npz")):
        with np.load(path) as data:
            shards[path.name] = {key: data[key] for key in data.files}
    return shards


@inside_own_network
def test_ray_tasks_make_the_same_dataset_as_worker_processes(tmp_path: Path, local_ray: None) -> None:
    report = make_dataset(TINY, tmp_path / "ray", ray_address="unused: the process is already connected")
    make_dataset(TINY, tmp_path / "pool", workers=2)
    assert (report.made_shards, report.samples_made) == (3, 6)
    on_ray, in_pool = _shards(tmp_path / "ray"), _shards(tmp_path / "pool")
    assert list(on_ray) == [shard_name(i) for i in range(3)] == list(in_pool)
    for name, arrays in on_ray.items():  # every array of every shard, value for value (NaN labels included)
        assert arrays.keys() == in_pool[name].keys()
        for key, values in arrays.items():
            assert values.dtype == in_pool[name][key].dtype, (name, key)
            assert np.array_equal(values, in_pool[name][key], equal_nan=values.dtype.kind == "f"), (name, key)
    loaded = load_dataset(tmp_path / "ray", complete_only=True)
    assert np.array_equal(loaded.sample_index, np.arange(6)) and loaded.images.shape == (6, 64, 96, 3)
    manifest = json.loads((tmp_path / "ray" / "manifest.json").read_text())
    assert manifest["complete"] and manifest["runs"][-1]["ray"] is not None
    assert ray.is_initialized()  # a connection the caller made is the caller's to close


@inside_own_network
def test_a_failing_task_raises_the_workers_own_exception_as_the_process_pool_does(
    tmp_path: Path, local_ray: None
) -> None:
    raised: list[type[BaseException]] = []
    for folder, options in (("ray", {"ray_address": "unused"}), ("pool", {"workers": 2})):
        (tmp_path / folder / shard_name(1)).mkdir(parents=True)  # shard 1 cannot be put in place: its task fails
        with pytest.raises(OSError) as caught:
            make_dataset(TINY, tmp_path / folder, **options)
        raised.append(type(caught.value))
    assert raised[0] is raised[1] is IsADirectoryError
    assert make_dataset(TINY, tmp_path / "after", ray_address="unused").made_shards == 3  # Ray is still usable


def test_no_ray_cluster_at_the_address_is_a_one_line_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def no_cluster(**kwargs: object) -> None:
        raise ConnectionError("Could not find any running Ray instance.\nPlease specify the one to connect to.")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)  # a process not yet connected
    monkeypatch.setattr(ray, "init", no_cluster)  # and no cluster there, as `ray.init("auto")` finds on this machine
    with pytest.raises(
        DatasetError, match=r"^--ray auto: no Ray cluster to use there \(Could not find any running Ray instance.\)$"
    ):
        make_dataset(TINY, tmp_path, ray_address="auto")


def test_ray_without_the_extra_says_how_to_install_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(DatasetError, match=r"nicol-app\[ray\]"):
        make_dataset(TINY, tmp_path, ray_address="auto")


@pytest.mark.skipif(INSIDE_OWN_NETWORK, reason="this is the run inside the loopback-only network")
@pytest.mark.skipif(not CAN_MAKE_OWN_NETWORK, reason="a network namespace needs root, util-linux's unshare and ip")
def test_the_ray_tests_pass_on_a_loopback_only_network() -> None:
    """The local Ray instance's tests, in a network namespace whose only interface is the loopback."""
    assert UNSHARE is not None and IP is not None
    inner = f'{IP} link set lo up && exec "$0" -m pytest -p no:cacheprovider "$1" -k "not loopback_only"'
    completed = subprocess.run(
        [UNSHARE, "--net", "sh", "-c", inner, sys.executable, __file__],
        env={**os.environ, LOOPBACK_ONLY_ENV: "1"},
        capture_output=True,
        text=True,
        timeout=INNER_RUN_TIMEOUT_S,
        check=False,
    )
    report = completed.stdout + completed.stderr
    assert completed.returncode == 0, report[-3000:]
    assert "4 passed" in report and "skipped" not in report, report[-3000:]
