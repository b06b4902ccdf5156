"""Where a scenario runs: each backend builds a `Robot` and says what it can do, chosen by name from a registry.

A scenario is checked against the chosen backend's capabilities before anything moves, so a `locate` on a robot
without cameras is a line-numbered error, not a failure halfway through a study session.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from nicol.behaviors.scenario import WorldConfig
from nicol.config.errors import ConfigError
from nicol.hardware.interfaces import HumanSensor, HumanState, Robot
from nicol.hardware.sim.config import CamerasConfig, SimConfig, SpeakerConfig

if TYPE_CHECKING:
    from nicol.hardware.real.config import RobotConfig

# object_tracking: the backend knows where every declared object is and how it stands (`Robot.object_states()`).
SIM_CAPABILITIES = frozenset(
    {"arms", "hands", "head", "face", "speaker", "cameras", "human_sensor", "sim_person", "object_tracking"}
)
# The emulators model the buses and the face board; no camera, and a stand-in person (hardware/emulated/robot.py).
EMULATED_CAPABILITIES = frozenset({"arms", "hands", "head", "face", "speaker", "human_sensor"})
REAL_CAPABILITIES = frozenset({"arms", "hands", "head", "face", "speaker", "cameras", "human_sensor"})
HANDOVER_PULL_AFTER_S = 12.0  # the emulated partner pulls this long after the grasp (the offer takes ~8 s)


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
    if options.output_dir is not None:
        updates["speaker"] = SpeakerConfig(wav_dir=options.output_dir)
    return SimConfig.model_validate(updates)


def _build_sim(options: BackendOptions) -> Robot:
    from nicol.hardware.sim.robot import SimRobot

    return SimRobot(sim_config_for(options))


def _robot_config(options: BackendOptions) -> RobotConfig | None:
    from nicol.hardware.real.config import load_robot_config

    return None if options.robot_config is None else load_robot_config(options.robot_config)


def _build_emulated(options: BackendOptions) -> Robot:
    """The real driver stack on the bus and face-board emulators, a stand-in person and a handover partner."""
    from nicol.hardware.emulated.emulated_time import EmulatedTime
    from nicol.hardware.emulated.robot import HandoverPartner, StandInPerson, build_emulated_robot

    time = EmulatedTime()
    robot = build_emulated_robot(_robot_config(options), human_sensor=StandInPerson(time), time=time)
    partner = HandoverPartner(robot.nicol, "right", pull_after_s=HANDOVER_PULL_AFTER_S)
    robot.add_ticker(partner.tick)
    robot.subscribe(partner.on_event)
    return robot


class _EyeHumanSensor(HumanSensor):
    """The face detector on the left eye, built once the robot is connected (the camera opens at connect)."""

    def __init__(self) -> None:
        self.robot: Robot | None = None
        self._sensor: HumanSensor | None = None

    def sense(self) -> HumanState:
        if self._sensor is None:
            from nicol.hardware.real.human_sensor import CameraHumanSensor, CameraHumanSensorConfig

            assert self.robot is not None
            camera = self.robot.cameras.get("left_eye")
            if camera is None:
                raise ConfigError(
                    "the real backend sees people through a camera named left_eye: add it to the robot configuration"
                )
            config = CameraHumanSensorConfig(camera="left_eye")  # the camera's own view, from its data
            self._sensor = CameraHumanSensor(camera, self.robot.head, config)
        return self._sensor.sense()


def _build_real(options: BackendOptions) -> Robot:
    from nicol.hardware.real.robot import build_real_robot

    config = _robot_config(options)
    if config is None:
        raise ConfigError(
            "the real backend needs the robot's configuration: --robot-config robot.yaml "
            "(`nicol-app config example` writes one to start from)",
            field="--robot-config",
        )
    sensor = _EyeHumanSensor()
    robot = build_real_robot(config, human_sensor=sensor)
    sensor.robot = robot
    return robot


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
register_backend(
    Backend(
        "emulated", "the real drivers on byte-level bus emulators (no cameras)", EMULATED_CAPABILITIES, _build_emulated
    )
)
register_backend(Backend("real", "NICOL itself, from --robot-config", REAL_CAPABILITIES, _build_real))
