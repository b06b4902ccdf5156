"""Social skills on the simulator: expressions morphing tick by tick, speech that can be stopped, gaze by the facade."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from nicol.face import FaceFrame, morph
from nicol.face.presets import PRESETS
from nicol.hardware.commands import CommandStatus
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig, SpeakerConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.speech import SpokenUtterance
from nicol.skills.action import SkillStatus
from nicol.skills.social import SkillInputError, SocialSkills, show_expression

TICK_S = 0.05


@pytest.fixture
def robot(tmp_path: Path) -> Iterator[SimRobot]:
    small = CameraConfig(width_px=64, height_px=48, horizontal_fov_rad=2.5, near_m=0.03)
    config = SimConfig(
        cameras=CamerasConfig(left_eye=small, right_eye=small), speaker=SpeakerConfig(wav_dir=tmp_path / "wav")
    )
    with SimRobot(config) as sim_robot:
        yield sim_robot


def test_an_expression_morphs_in_one_frame_per_tick_on_the_face_display(robot: SimRobot) -> None:
    robot.face.show(PRESETS["neutral"])
    expected = morph(PRESETS["neutral"], PRESETS["happiness"], 5)[1:]
    action = show_expression(robot.face, "Happiness", morph_steps=4)
    shown = [robot.face.current]
    while action.status is SkillStatus.RUNNING:
        robot.clock.advance(TICK_S)
        action.poll()
        shown.append(robot.face.current)
    assert shown == expected  # every morph frame reached the display, one per tick
    assert action.status is SkillStatus.SUCCEEDED and action.value == PRESETS["happiness"]
    assert len({frame for frame in shown}) >= 3  # a morph, not a hard cut


def test_a_frame_can_be_shown_at_once_and_a_cancelled_morph_stays_where_it_was(robot: SimRobot) -> None:
    custom = FaceFrame(PRESETS["anger"].brow_left, PRESETS["sadness"].brow_right, PRESETS["surprise"].mouth)
    instant = show_expression(robot.face, custom, morph_steps=1)
    assert instant.status is SkillStatus.SUCCEEDED and robot.face.current == custom
    slow = show_expression(robot.face, "fear", morph_steps=6)
    slow.poll()
    midway = robot.face.current
    slow.cancel("interrupted")
    slow.poll()
    assert slow.status is SkillStatus.CANCELLED and robot.face.current == midway != PRESETS["fear"]


@pytest.mark.parametrize(
    ("expression", "steps", "message"), [("smirk", 3, "unknown 'smirk'"), ("fear", 0, "at least 1")]
)
def test_bad_expression_requests_are_refused_by_name(
    robot: SimRobot, expression: str, steps: int, message: str
) -> None:
    with pytest.raises(SkillInputError, match=message):
        show_expression(robot.face, expression, morph_steps=steps)


def test_say_returns_while_speaking_and_finishes_with_the_speech(robot: SimRobot) -> None:
    skills = SocialSkills(robot)
    action = skills.say("Hello, I am NICOL")
    assert action.status is SkillStatus.RUNNING  # non-blocking
    utterance = action.value
    assert utterance is None
    ticks = 0
    while action.poll() is SkillStatus.RUNNING:
        robot.clock.advance(TICK_S)
        ticks += 1
    assert action.status is SkillStatus.SUCCEEDED
    spoken = action.value
    assert isinstance(spoken, SpokenUtterance) and spoken.wav_path is not None and spoken.wav_path.exists()
    assert ticks == pytest.approx(spoken.duration_s / TICK_S, abs=1.5)


def test_cancelling_say_stops_the_speaker_mid_sentence(robot: SimRobot) -> None:
    skills = SocialSkills(robot)
    action = skills.say("Please put the red cup into my hand when you are ready.")
    robot.clock.advance(0.4)
    action.poll()
    action.cancel("person interrupted")
    assert action.status is SkillStatus.CANCELLED
    handle_events = [event.kind for event in robot.world.events if event.subject == "speaker"]
    assert handle_events == ["robot_said", "speech_stopped"]
    with pytest.raises(SkillInputError, match="text"):
        skills.say(" ")


def test_the_facade_looks_at_the_person_and_follows_their_hand(robot: SimRobot) -> None:
    skills = SocialSkills(robot)
    look = skills.look_at(skills.person_face())
    while look.poll() is SkillStatus.RUNNING:
        robot.clock.advance(TICK_S)
    assert look.status is SkillStatus.SUCCEEDED and look.value is not None and look.value.reachable
    hand = skills.follow(skills.person_hand("right"))
    for _ in range(40):
        hand.poll()
        robot.clock.advance(TICK_S)
    assert hand.status is SkillStatus.RUNNING
    hand.cancel()
    assert hand.status is SkillStatus.CANCELLED
    hand_position = robot.human_sensor.sense().hand_positions_m["right"]
    assert skills.solver.miss(*robot.head.read(), hand_position)[0] < 1.0
    assert robot.speaker.say("ok").status is CommandStatus.RUNNING
