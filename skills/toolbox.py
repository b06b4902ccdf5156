"""All of NICOL's skills over one robot: what a scenario's leaves call, one verb each.

Backend-agnostic: it sees only the `Robot` interface. The random generator and the executor for slow work are
injected, so a sim run is the same for the same seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor
from functools import cached_property
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from nicol.hardware.interfaces import Robot
from nicol.skills.action import FinishedAction, InlineExecutor, SkillAction
from nicol.skills.grasp import GraspSkills
from nicol.skills.motion import MotionConfig, MotionSkills
from nicol.skills.social import SocialSkills
from nicol.skills.vision.pipelines import DESCRIBE_PIPELINE, LocatePipeline

if TYPE_CHECKING:
    from nicol.skills.vision.locate import Location, Locator
    from nicol.skills.vision.looks import ObjectDeclaration


class SkillsConfig(BaseModel):
    """Choices a scenario or robot configuration may make about how skills work."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    ik_solver: str = Field("gaikpy", description="IK solver used by reach and grasp")
    ik_budget_s: float = Field(1.0, gt=0, description="time allowed per IK solve [s]")
    arm_speed_rad_s: float = Field(0.5, gt=0, description="largest joint speed of planned arm motions [rad/s]")
    vision_pipeline: LocatePipeline = Field(
        DESCRIBE_PIPELINE,
        description="how locate finds the object: describe (any declared object, by its shape, size and colours) "
        "or the paper's learned cnn / colour (the paper's object only, right half of the table)",
    )


class LocateAnswers(Protocol):
    """Where locate's answers come from instead of vision alone (a replay feeds the logged ones): given what was
    asked and the action vision started, the action the leaf polls."""

    def answer(self, object_name: str, looking: SkillAction[Location]) -> SkillAction[Location]: ...


class Skills:
    def __init__(
        self,
        robot: Robot,
        rng: np.random.Generator,
        executor: Executor | None = None,
        config: SkillsConfig | None = None,
        objects: Sequence[ObjectDeclaration] = (),
    ) -> None:
        """`objects`: the declared objects (`world.objects` entries), which `locate` finds by their description."""
        self.robot = robot
        self.objects = tuple(objects)
        self.rng = rng
        self.executor = executor or InlineExecutor()
        self.config = config or SkillsConfig()
        self.locate_answers: LocateAnswers | None = None  # None: what vision sees is the answer

    @cached_property
    def social(self) -> SocialSkills:
        """Gaze, face and voice."""
        return SocialSkills(self.robot)

    @cached_property
    def motion(self) -> MotionSkills:
        """Reach, lift, retract, hand over, point."""
        config = MotionConfig(
            ik_solver=self.config.ik_solver,
            ik_budget_s=self.config.ik_budget_s,
            speed_rad_s=self.config.arm_speed_rad_s,
        )
        return MotionSkills(self.robot, self.rng, self.executor, config)

    @cached_property
    def grasping(self) -> GraspSkills:
        """Grasp, release, place, pick up."""
        return GraspSkills(self.robot, self.motion)

    @cached_property
    def locator(self) -> Locator:
        """The shipped vision models, loaded on first use (torch is slow to import)."""
        from nicol.skills.vision.locate import Locator

        return Locator()

    def locate(
        self,
        object_name: str,
        pipeline: LocatePipeline | None = None,
        *,
        eye: Literal["left", "right"] = "left",
        near_xy_m: tuple[float, float] | None = None,
        region: Literal["table", "left", "right"] = "table",
    ) -> SkillAction[Location]:
        looking = self._locate(object_name, pipeline, eye=eye, near_xy_m=near_xy_m, region=region)
        return looking if self.locate_answers is None else self.locate_answers.answer(object_name, looking)

    def _locate(
        self,
        object_name: str,
        pipeline: LocatePipeline | None,
        *,
        eye: Literal["left", "right"],
        near_xy_m: tuple[float, float] | None,
        region: Literal["table", "left", "right"],
    ) -> SkillAction[Location]:
        from nicol.skills.vision.locate import DescribeRequest, locate
        from nicol.skills.vision.looks import ObjectLooks

        chosen = pipeline or self.config.vision_pipeline
        if chosen != DESCRIBE_PIPELINE:
            return locate(self.robot, object_name, self.locator, pipeline=chosen, executor=self.executor)
        declared = {item.name: item for item in self.objects}
        if object_name not in declared:
            listed = ", ".join(declared) or "none"
            return FinishedAction(
                f"locate {object_name}", failure=f"no object {object_name!r} is declared (world.objects: {listed})"
            )
        others = tuple(ObjectLooks.from_declaration(item) for name, item in declared.items() if name != object_name)
        request = DescribeRequest(
            ObjectLooks.from_declaration(declared[object_name]), others, eye=eye, near_xy_m=near_xy_m, region=region
        )
        return locate(
            self.robot, object_name, None, pipeline=DESCRIBE_PIPELINE, executor=self.executor, request=request
        )
