"""A run's set-up: what it was asked for (`RunOptions`: its outputs, its log header's fields, its backend's
options), its skill settings, and the parts that exist only once the set-up succeeded (`LiveRun`)."""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour
from pydantic import ValidationError

from nicol.app.backends import BackendOptions
from nicol.app.operator import TreeRow
from nicol.app.run_output import claim_output_dir, fresh_output_dir
from nicol.app.study_log import LogHeader, StudyFields, StudyTrial, package_version
from nicol.behaviors.context import Blackboard, ScenarioContext
from nicol.behaviors.scenario import Scenario, WorldConfig
from nicol.config.errors import ConfigError
from nicol.config.loader import validation_message
from nicol.hardware.interfaces import Robot
from nicol.hardware.sim.config import CamerasConfig
from nicol.skills.toolbox import Skills, SkillsConfig


def skills_with(base: SkillsConfig, overrides: dict[str, Any]) -> SkillsConfig:
    """The scenario's skill settings with a study condition's overrides, checked as the file's are."""
    if not overrides:
        return base
    try:
        return SkillsConfig.model_validate({**base.model_dump(), **overrides})
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        raise ConfigError(validation_message(first), field=f"skills.{where}") from None


@dataclass(frozen=True)
class LiveRun:
    """What a run drives once its set-up succeeded: the robot, its skills, the blackboard, the context the leaves
    read, and the tree with its node table. It exists whole or not at all (`ScenarioRun.live`)."""

    robot: Robot
    blackboard: Blackboard
    skills: Skills
    context: ScenarioContext
    tree: py_trees.trees.BehaviourTree
    nodes: tuple[TreeRow, ...]

    @property
    def root(self) -> Behaviour:
        return self.tree.root


@dataclass(frozen=True)
class RunOptions:
    """What a run was asked for besides its scenario: where its outputs go and what its log header says."""

    world: WorldConfig
    cameras: CamerasConfig | None = None
    robot_config: Path | None = None
    output_dir: Path | None = None  # the folder asked for (refused when it holds an earlier run's WAVs)
    output_root: Path | None = None  # or a fresh folder of the run's own under this one
    log_path: Path | None = None
    overwrite: bool = False
    study: StudyFields = field(default_factory=StudyFields)
    trial: StudyTrial | None = None
    log_fields: dict[str, Any] = field(default_factory=dict)
    blackboard_overrides: dict[str, Any] = field(default_factory=dict)
    executor: Executor | None = None

    def claim_output_dir(self, scenario: str, started_utc: datetime) -> Path | None:
        """The run's output folder, made or claimed now (None: the backend's own temporary one)."""
        if self.output_root is not None:
            return fresh_output_dir(self.output_root, scenario, started_utc)
        if self.output_dir is not None:
            return claim_output_dir(self.output_dir, overwrite=self.overwrite)
        return None

    def backend_options(self, seed: int, output_dir: Path | None) -> BackendOptions:
        return BackendOptions(
            seed=seed, world=self.world, robot_config=self.robot_config, output_dir=output_dir, cameras=self.cameras
        )

    def log_header(
        self,
        scenario: Scenario,
        seed: int,
        backend: str,
        started_utc: datetime,
        output_dir: Path | None,
        skills: SkillsConfig,
    ) -> LogHeader:
        return LogHeader(
            started_utc=started_utc,
            scenario=scenario.name,
            scenario_file=str(scenario.path),
            scenario_file_absolute="" if scenario.path is None else str(scenario.path.resolve()),
            scenario_sha256=scenario.sha256,
            version=package_version(),
            seed=seed,
            backend=backend,
            participant=self.study.participant,
            session=self.study.session,
            condition=self.study.condition,
            tick_rate_hz=scenario.header.tick_rate_hz,
            output_dir=None if output_dir is None else str(output_dir),
            blackboard_overrides=self.blackboard_overrides,
            skills=skills.model_dump(),
            study=self.trial,
            log_fields=self.log_fields,
        )
