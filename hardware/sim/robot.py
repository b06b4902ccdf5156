"""NICOL on the simulator: every part over one `SimWorld`, built from a `SimConfig`.

The safety is the real robot's: the same joint limits and speed caps, the same workspace fence over the sim's table
(`WorkspaceFence`, the same words), changes published as `clipped` events, and the same latching e-stop
(`Robot.stop_all`), acted on before every period the clock advances.
"""

from __future__ import annotations

from nicol.hardware.errors import SimulationError
from nicol.hardware.interfaces import Arm, Camera, Hand, ObjectState, Robot, RobotEvent
from nicol.hardware.model.camera import EyeModel
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, FACE_DISPLAY_LINK, SIDES, TABLE_CAMERA_FRAME, Side
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.hand import SimHand
from nicol.hardware.sim.parts import (
    OVERVIEW_EYE_M,
    OVERVIEW_TARGET_M,
    SimArm,
    SimCamera,
    SimClock,
    SimFace,
    SimFisheyeEye,
    SimHead,
    SimHumanSensor,
)
from nicol.hardware.sim.person import SimPerson
from nicol.hardware.sim.speaker import SimSpeaker
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.workspace import WorkspaceConfig

CAMERA_NAMES = ("left_eye", "right_eye", "table", "overview", "face")


class SimRobot(Robot):
    """`connect()` builds the world; `disconnect()` stops everything and closes the physics client."""

    backend = "sim"

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = config or SimConfig()
        self._world: SimWorld | None = None

    @property
    def world(self) -> SimWorld:
        if self._world is None:
            raise SimulationError("the simulated robot is not connected: call connect() first")
        return self._world

    def connect(self) -> None:
        if self._world is not None:
            return
        config = self.config
        world = SimWorld(config)
        self._world = world
        world.on_event(self.publish)
        caps, estop = config.speed_caps, self.estop
        estop.release()  # a new session
        workspace = WorkspaceConfig(table_top_z_m=TABLE_TOP_Z_M)
        self.clock = SimClock(world, before_advance=self.enforce_estop)
        self.sim_arms = {
            side: SimArm(world, side, caps.arm_speed_rad_s, estop=estop, workspace=workspace, on_clip=self._clipped)
            for side in SIDES
        }
        self.arms: dict[Side, Arm] = dict(self.sim_arms)
        self.sim_hands = {
            side: SimHand(world, side, caps.hand_speed_rad_s, config.grasp, estop=estop, on_clip=self._clipped)
            for side in SIDES
        }
        self.hands: dict[Side, Hand] = dict(self.sim_hands)
        self.sim_head = SimHead(world, caps.head_speed_rad_s, estop=estop, on_clip=self._clipped)
        self.head = self.sim_head
        self.face = SimFace(world)
        self.speaker = SimSpeaker(world, config.speaker)
        self.speaker.estop = estop
        self.person = SimPerson(world, config.person) if config.person.enabled else None
        self.human_sensor = SimHumanSensor(world, self.person)
        cameras = config.cameras
        self.cameras: dict[str, Camera] = {
            eye: self._eye_camera(world, eye, cameras) for eye in ("left_eye", "right_eye")
        }
        self.cameras |= {
            "table": SimCamera(world, "table", cameras.table, link=TABLE_CAMERA_FRAME),
            "overview": SimCamera(
                world, "overview", cameras.overview, fixed_eye_m=OVERVIEW_EYE_M, fixed_target_m=OVERVIEW_TARGET_M
            ),
            "face": SimCamera(world, "face", cameras.face, facing=FACE_DISPLAY_LINK),
        }

    @staticmethod
    def _eye_camera(world: SimWorld, eye: str, cameras: CamerasConfig) -> Camera:
        """An eye as its data says: a pinhole render, or a fisheye render rectified to the eye's view."""
        model = cameras.eye_model(eye, EyeModel())
        config: CameraConfig = getattr(cameras, eye)
        if model.lens is not None:
            return SimFisheyeEye(world, eye, config, EYE_CAMERA_FRAMES[eye], model)
        camera = SimCamera(world, eye, config, link=EYE_CAMERA_FRAMES[eye])
        camera.camera_model = model
        return camera

    def _clipped(self, part: str, detail: str) -> None:
        self.publish(RobotEvent(self.world.time_s, "clipped", part, detail))

    def halt_all(self, reason: str, *, cancel: bool = False) -> None:
        """Every arm, hand and the head hold where they are, their running commands ending with `reason`."""
        for arm in self.sim_arms.values():
            arm.servo.halt(reason, cancel=cancel)
        for hand in self.sim_hands.values():
            hand.halt(reason, cancel=cancel)
        self.sim_head.servo.halt(reason, cancel=cancel)
        self.speaker.stop()

    def camera(self, name: str) -> Camera:
        found = self.cameras.get(name)
        if found is None:
            raise SimulationError(f"no camera named {name!r}; the sim has {', '.join(CAMERA_NAMES)}")
        return found

    def object_states(self) -> dict[str, ObjectState]:
        """Every declared object, as the world sees it after the last physics step."""
        return self.world.object_states()

    def __enter__(self) -> SimRobot:
        self.connect()
        return self

    def disconnect(self) -> None:
        if self._world is None:
            return
        try:
            for arm in self.sim_arms.values():
                arm.stop()
            self.head.stop()
            self.speaker.stop()
        finally:
            self._world.close()
            self._world = None
