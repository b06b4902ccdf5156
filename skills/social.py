"""Social cues as skills: show an expression (morphing over ticks), say something, look at and follow a target.

Each call returns a running `SkillAction` at once, over the robot's interfaces only, so the same skills drive the
simulator and the real robot. `SocialSkills` binds them to one robot.
"""

from __future__ import annotations

import numpy.typing as npt

from nicol.config.errors import NicolError
from nicol.face import FaceFrame, morph
from nicol.face.presets import PRESET_NAMES, PRESETS
from nicol.hardware.interfaces import FaceDisplay, Robot, Speaker, Utterance
from nicol.skills.action import CommandAction, SkillAction
from nicol.skills.gaze import (
    GazeConfig,
    GazeSolution,
    GazeSolver,
    GazeTarget,
    PersonFaceTarget,
    PersonHandTarget,
    as_target,
    follow,
    look_at,
)

DEFAULT_MORPH_STEPS = 4


class SkillInputError(NicolError):
    """A skill was asked for something that cannot exist (an unknown expression, empty text)."""


def expression_frame(expression: str | FaceFrame) -> FaceFrame:
    """A preset by name, or a frame as given."""
    if isinstance(expression, FaceFrame):
        return expression
    key = expression.strip().lower()
    if key not in PRESETS:
        raise SkillInputError(f"expression: unknown {expression!r}; choose one of {', '.join(PRESET_NAMES)}")
    return PRESETS[key]


class ShowExpressionAction(SkillAction[FaceFrame]):
    """Morph from the face shown now to the target, one frame per tick; succeeds once the target is shown."""

    def __init__(self, face: FaceDisplay, target: FaceFrame, morph_steps: int, label: str) -> None:
        super().__init__(f"show {label}")
        if isinstance(morph_steps, bool) or not isinstance(morph_steps, int) or morph_steps < 1:
            raise SkillInputError(f"morph_steps: at least 1 tick, got {morph_steps!r}")
        self.face = face
        self.target = target
        self.frames = morph(face.current, target, morph_steps + 1)[1:]  # the first frame is what is shown now
        self.shown = 0
        self._step()

    def _step(self) -> None:
        handle = self.face.show(self.frames[self.shown])
        if not handle.succeeded:
            self._fail(f"the face display refused the frame: {handle.reason}")
            return
        self.shown += 1
        self._set_progress(self.shown / len(self.frames))
        if self.shown == len(self.frames):
            self._succeed(self.target)


def show_expression(
    face: FaceDisplay, expression: str | FaceFrame, morph_steps: int = DEFAULT_MORPH_STEPS
) -> SkillAction[FaceFrame]:
    """Show a preset (by name) or a frame, morphing into it over `morph_steps` ticks (1: at once)."""
    label = "face frame" if isinstance(expression, FaceFrame) else expression.strip().lower()
    return ShowExpressionAction(face, expression_frame(expression), morph_steps, label)


def say(speaker: Speaker, text: str) -> SkillAction[Utterance]:
    """Start saying `text`; the action succeeds when the speech has finished and is cancelled by stopping it."""
    if not text.strip():
        raise SkillInputError("text: say needs something to say")
    handle = speaker.say(text)
    return CommandAction(f"say {text!r}", handle, value=handle.sent)


class SocialSkills:
    """The social skills over one robot's parts: head, face, speaker, human sensor and clock."""

    def __init__(self, robot: Robot, gaze: GazeConfig | None = None, solver: GazeSolver | None = None) -> None:
        self.robot = robot
        self.gaze = gaze or GazeConfig()
        self.solver = solver or GazeSolver()

    def person_face(self) -> GazeTarget:
        return PersonFaceTarget(self.robot.human_sensor)

    def person_hand(self, hand: str = "right") -> GazeTarget:
        return PersonHandTarget(self.robot.human_sensor, hand)

    def look_at(self, target: GazeTarget | npt.ArrayLike) -> SkillAction[GazeSolution]:
        return look_at(self.robot.head, as_target(target), self.solver, self.gaze)

    def follow(self, target: GazeTarget | npt.ArrayLike) -> SkillAction[GazeSolution]:
        return follow(self.robot.head, as_target(target), self.robot.clock, self.solver, self.gaze)

    def show_expression(
        self, expression: str | FaceFrame, morph_steps: int = DEFAULT_MORPH_STEPS
    ) -> SkillAction[FaceFrame]:
        return show_expression(self.robot.face, expression, morph_steps)

    def say(self, text: str) -> SkillAction[Utterance]:
        return say(self.robot.speaker, text)
