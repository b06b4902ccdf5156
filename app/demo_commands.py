"""`nicol-app demo social`: NICOL's social cues in the simulator, written to files a person can look at and hear.

The robot looks up from the table at the person, greets them by voice while keeping its gaze on their face, and
cycles the seven expressions, morphing from one to the next. Out come the WAV file of each utterance, a snapshot
of the head per expression (a camera in front of the face, between the robot and the person) and a PNG strip of
the faces as the LED panel showed them. The seed places the person across the table; the same seed gives the
same run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from PIL import Image
from rich.console import Console

from nicol.app.sim_commands import load_sim_config
from nicol.face import FaceFrame, save_strip_png
from nicol.face.presets import EXPRESSION_NAMES
from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import CommandError
from nicol.hardware.model.parts import FACE_DISPLAY_LINK
from nicol.hardware.sim.config import CameraConfig, SimConfig, SpeakerConfig
from nicol.hardware.sim.parts import SimCamera
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.sim.speaker import SimSpeaker
from nicol.hardware.world import PersonConfig
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.gaze import FollowAction, GazeSolution
from nicol.skills.social import SocialSkills

demo_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, soft_wrap=True, emoji=False)  # paths stay whole on one line

GREETING = "Hello, I am NICOL"
TICK_S = 0.05  # the demo's control period [s]
STEP_TIMEOUT_S = 10.0  # sim seconds any one step of the demo may take before it counts as stuck
SNAPSHOT_DISTANCE_M = 0.55  # the snapshot camera sits this far out along the gaze ray, facing the head
SNAPSHOT_FOV_RAD = 0.55
PERSON_Y_RANGE_M = (-0.35, 0.35)
PERSON_Z_RANGE_M = (1.35, 1.6)
STRIP_LED_PITCH_PX = 5
MORPH_LED_PITCH_PX = 3


@dataclass
class SocialDemoReport:
    """What the demo did and wrote."""

    person_head_m: tuple[float, float, float]
    gaze: GazeSolution | None = None
    greeting_s: float = 0.0
    worst_follow_error_deg: float = 0.0
    wav_files: list[Path] = field(default_factory=list)
    head_snapshots: list[Path] = field(default_factory=list)
    faces_shown: list[FaceFrame] = field(default_factory=list)  # each expression as the panel showed it
    face_strip: Path | None = None
    morph_strip: Path | None = None
    sim_time_s: float = 0.0


def person_at(seed: int, base: PersonConfig) -> PersonConfig:
    """The person's head somewhere across the table, drawn from the seed."""
    rng = np.random.default_rng(seed)
    x = base.head_position_m[0]
    y = float(rng.uniform(*PERSON_Y_RANGE_M))
    z = float(rng.uniform(*PERSON_Z_RANGE_M))
    return base.model_copy(update={"head_position_m": (x, y, z), "enabled": True})


def _run(robot: SimRobot, until: SkillAction[Any], what: str, each_tick: Callable[[], None] | None = None) -> None:
    """Tick until `until` finishes, calling `each_tick` (the other running actions' polls) every tick."""
    deadline_s = robot.clock.now_s() + STEP_TIMEOUT_S
    while until.poll() is SkillStatus.RUNNING:
        if each_tick is not None:
            each_tick()
        if robot.clock.now_s() > deadline_s:
            raise CommandError(f"the demo got stuck: {what} did not finish within {STEP_TIMEOUT_S} s of sim time")
        robot.clock.advance(TICK_S)
    if until.status is not SkillStatus.SUCCEEDED:
        raise CommandError(f"the demo could not {what}: {until.reason or until.status.value}")


def run_social_demo(
    out_dir: Path,
    *,
    seed: int = 0,
    base_config: SimConfig | None = None,
    snapshot_px: tuple[int, int] = (480, 360),
    morph_steps: int = 4,
    hold_s: float = 0.5,
) -> SocialDemoReport:
    """Run the demo in the simulator and write its files under `out_dir`."""
    base = base_config or SimConfig()
    person = person_at(seed, base.person)
    config = base.model_copy(
        update={"seed": seed, "person": person, "speaker": SpeakerConfig(voice=base.speaker.voice, wav_dir=out_dir)}
    )
    report = SocialDemoReport(person_head_m=person.head_position_m)
    out_dir.mkdir(parents=True, exist_ok=True)
    with SimRobot(config) as robot:
        skills = SocialSkills(robot)
        look = skills.look_at(skills.person_face())
        _run(robot, look, "look at the person")
        report.gaze = look.value
        tracking = skills.follow(skills.person_face())
        assert isinstance(tracking, FollowAction)
        errors: list[float] = []

        def keep_looking() -> None:
            tracking.poll()
            errors.append(tracking.error_deg)

        started_s = robot.clock.now_s()
        _run(robot, skills.say(GREETING), "greet the person", keep_looking)
        report.greeting_s = robot.clock.now_s() - started_s
        camera = _snapshot_camera(robot, skills, snapshot_px)
        shown: list[FaceFrame] = [robot.face.current]

        def keep_looking_and_record() -> None:
            keep_looking()
            shown.append(robot.face.current)

        for name in EXPRESSION_NAMES:
            _run(robot, skills.show_expression(name, morph_steps=morph_steps), f"show {name}", keep_looking_and_record)
            shown.append(robot.face.current)
            for _ in range(round(hold_s / TICK_S)):
                keep_looking()
                robot.clock.advance(TICK_S)
            report.faces_shown.append(robot.face.current)
            snapshot = out_dir / f"head_{name}.png"
            Image.fromarray(camera.capture()).save(snapshot)
            report.head_snapshots.append(snapshot)
        tracking.cancel("demo over")
        report.worst_follow_error_deg = max(errors, default=0.0)
        report.sim_time_s = robot.clock.now_s()
        assert isinstance(robot.speaker, SimSpeaker)
        report.wav_files = [item.wav_path for item in robot.speaker.spoken if item.wav_path is not None]
    report.face_strip = save_strip_png(report.faces_shown, out_dir / "faces.png", led_pitch_px=STRIP_LED_PITCH_PX)
    changes = [frame for index, frame in enumerate(shown) if index == 0 or frame != shown[index - 1]]
    report.morph_strip = save_strip_png(changes, out_dir / "morphs.png", led_pitch_px=MORPH_LED_PITCH_PX)
    return report


def _snapshot_camera(robot: SimRobot, skills: SocialSkills, size_px: tuple[int, int]) -> SimCamera:
    """A fixed camera out along the gaze ray, looking back at the LED panel: how the person sees the face."""
    yaw, pitch = (float(value) for value in robot.head.read())
    _, direction, _ = skills.solver.ray(yaw, pitch)
    panel = robot.world.frame_pose(FACE_DISPLAY_LINK).position_m
    eye = panel + SNAPSHOT_DISTANCE_M * direction
    width, height = size_px
    config = CameraConfig(width_px=width, height_px=height, horizontal_fov_rad=SNAPSHOT_FOV_RAD, near_m=0.05)
    return SimCamera(
        robot.world,
        "head_snapshot",
        config,
        fixed_eye_m=_triple(eye),
        fixed_target_m=_triple(panel),
    )


def _triple(vector: FloatArray) -> tuple[float, float, float]:
    return float(vector[0]), float(vector[1]), float(vector[2])


@demo_app.command("social")
def social(
    out_dir: Annotated[Path, typer.Option("--out-dir", help="folder for the WAV files and pictures")] = Path(
        "out/social"
    ),
    seed: Annotated[int, typer.Option("--seed", help="places the person across the table; same seed, same run")] = 0,
    config: Annotated[Path | None, typer.Option("--config", help="sim configuration YAML")] = None,
    width: Annotated[int, typer.Option("--width", min=16, max=2048, help="head snapshot width [px]")] = 480,
    height: Annotated[int, typer.Option("--height", min=16, max=2048, help="head snapshot height [px]")] = 360,
    morph_steps: Annotated[int, typer.Option("--morph-steps", min=1, help="ticks per expression change")] = 4,
    hold_s: Annotated[float, typer.Option("--hold-s", min=0.0, help="how long each expression stays [s]")] = 0.5,
) -> None:
    """Look at the person, greet them by voice, cycle the seven expressions; write WAVs and pictures."""
    report = run_social_demo(
        out_dir,
        seed=seed,
        base_config=load_sim_config(config),
        snapshot_px=(width, height),
        morph_steps=morph_steps,
        hold_s=hold_s,
    )
    gaze = report.gaze
    x, y, z = report.person_head_m
    _console.print(f"person's head at ({x:.2f}, {y:.2f}, {z:.2f}) m")
    if gaze is not None:
        limit = f", held at the limit of {', '.join(gaze.clamped)}" if gaze.clamped else ""
        _console.print(
            f"looked at the face: yaw {np.degrees(gaze.yaw_rad):.1f} deg, pitch {np.degrees(gaze.pitch_rad):.1f} deg, "
            f"{gaze.error_deg:.2f} deg off{limit}"
        )
    _console.print(
        f"said {GREETING!r} in {report.greeting_s:.2f} s; followed the face, at most "
        f"{report.worst_follow_error_deg:.2f} deg off; {report.sim_time_s:.1f} s of sim time"
    )
    for path in report.wav_files:
        _console.print(f"wrote {path} (speech)")
    if not report.wav_files:
        _console.print("wrote no speech audio: espeak-ng is not installed (speech durations were estimated)")
    for path in report.head_snapshots:
        _console.print(f"wrote {path} (head snapshot)")
    for strip in (report.face_strip, report.morph_strip):
        if strip is not None:
            _console.print(f"wrote {strip}")
