"""All of NICOL's skills over one robot: what a scenario's leaves call, one verb each.

Backend-agnostic: it sees only the `Robot` interface. The random generator and the executor for slow work are
injected, so a sim run is the same for the same seed.
"""

from __future__ import annotations

from concurrent.futures import Executor
from functools import cached_property

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.interfaces import Robot
from nicol.skills.action import InlineExecutor
from nicol.skills.social import SocialSkills


class SkillsConfig(BaseModel):
    """Choices a scenario or robot configuration may make about how skills work."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    ik_solver: str = Field("gaikpy", description="IK solver used by reach and grasp")
    ik_budget_s: float = Field(1.0, gt=0, description="time allowed per IK solve [s]")


class Skills:
    def __init__(
        self,
        robot: Robot,
        rng: np.random.Generator,
        executor: Executor | None = None,
        config: SkillsConfig | None = None,
    ) -> None:
        self.robot = robot
        self.rng = rng
        self.executor = executor or InlineExecutor()
        self.config = config or SkillsConfig()

    @cached_property
    def social(self) -> SocialSkills:
        """Gaze, face and voice."""
        return SocialSkills(self.robot)
