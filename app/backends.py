"""Where a scenario runs: each backend builds a `Robot` and says what it can do, chosen by name from a registry.

A scenario is checked against the chosen backend's capabilities before anything moves, so a `locate` on a robot
without cameras is a line-numbered error, not a failure halfway through a study session.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from nicol.behaviors.scenario import WorldConfig
from nicol.hardware.errors import ConfigError
from nicol.hardware.interfaces import Robot
from nicol.hardware.sim.config import CamerasConfig, SimConfig

SIM_CAPABILITIES = frozenset({"arms", "hands", "head", "face", "speaker", "cameras", "human_sensor", "sim_person"})


@dataclass(frozen=True)
class BackendOptions:
    """What the command line adds to a scenario: the seed, a robot configuration, where outputs go."""

    seed: int
    world: WorldConfig
    robot_config: Path | None = None
    output_dir: Path | None = None
    cameras: CamerasConfig | None = None  # smaller renders for tests


@dataclass(frozen=True)
class Backend:
    name: str
    summary: str
    capabilities: frozenset[str]
    build: Callable[[BackendOptions], Robot]


def sim_config_for(options: BackendOptions) -> SimConfig:
    """The simulator's configuration for a scenario's world, seed and camera choice."""
    updates: dict[str, object] = {"seed": options.seed}
    if options.world.objects is not None:
        updates["objects"] = list(options.world.objects)
    if options.world.person is not None:
        updates["person"] = options.world.person
    if options.cameras is not None:
        updates["cameras"] = options.cameras
    return SimConfig.model_validate(updates)


def _build_sim(options: BackendOptions) -> Robot:
    from nicol.hardware.sim.robot import SimRobot

    return SimRobot(sim_config_for(options))


_BACKENDS: dict[str, Backend] = {}


def register_backend(backend: Backend) -> None:
    if backend.name in _BACKENDS:
        raise ConfigError(f"a backend named {backend.name!r} is already registered")
    _BACKENDS[backend.name] = backend


def backend_named(name: str) -> Backend:
    found = _BACKENDS.get(name)
    if found is None:
        raise ConfigError(f"unknown backend {name!r}; choose one of {', '.join(sorted(_BACKENDS))}", field="--backend")
    return found


def backend_names() -> list[str]:
    return sorted(_BACKENDS)


register_backend(Backend("sim", "pybullet simulator, headless (the default)", SIM_CAPABILITIES, _build_sim))
