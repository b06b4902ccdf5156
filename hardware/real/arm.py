"""The real arms and head: DYNAMIXEL position control behind the `Arm` and `Head` interfaces.

An arm's joints 1-6 are the OpenManipulator-P's DYNAMIXEL-P servos on the arm's bus; joints 7-8 are the RH8D wrist
actuators on the hand's bus, so one arm spans two buses and stops on both when either fails. Limits come from the
robot model, narrowed to what each motor's tick range can reach; the workspace fence guards every arm goal.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import Arm, ArmMove, Head
from nicol.hardware.model.parts import HEAD_JOINTS, Side, arm_joint_names
from nicol.hardware.model.table import load_table
from nicol.hardware.real.config import ControlConfig
from nicol.hardware.real.motion import ServoMotion
from nicol.hardware.real.servo_bus import JointServo, ServoBus
from nicol.hardware.safety import ClipReport, JointGuard, JointTrajectory
from nicol.hardware.workspace import EStop, WorkspaceConfig, WorkspaceFence


def joint_guard(
    part: str, servos: list[JointServo], speed_cap_rad_s: float, on_clip: ClipReport | None = None
) -> JointGuard:
    """The model's joint limits, narrowed to each servo's reachable range (and given to the servos, so their goal
    ticks round toward the inside)."""
    names = [servo.name for servo in servos]
    lower, upper = load_table().limits(names)
    reach = np.array([servo.limits_rad for servo in servos])
    guard = JointGuard(
        part, names, np.maximum(lower, reach[:, 0]), np.minimum(upper, reach[:, 1]), speed_cap_rad_s, on_clip
    )
    for servo, low, high in zip(servos, guard.lower_rad, guard.upper_rad, strict=True):
        servo.joint_limits_rad = (float(low), float(high))
    return guard


def _buses_of(servos: list[JointServo], buses: dict[str, ServoBus]) -> list[ServoBus]:
    names = list(dict.fromkeys(servo.config.bus for servo in servos))
    return [buses[name] for name in names]


class RealArm(Arm):
    """One arm; `update()` is called by the robot's control loop every tick."""

    def __init__(
        self,
        side: Side,
        servos: list[JointServo],
        buses: dict[str, ServoBus],
        *,
        speed_cap_rad_s: float,
        control: ControlConfig,
        workspace: WorkspaceConfig,
        estop: EStop,
        on_clip: ClipReport | None = None,
    ) -> None:
        self.side = side
        self.joint_names = arm_joint_names(side)
        self.servos = servos
        self.guard = joint_guard(f"{side} arm", servos, speed_cap_rad_s, on_clip)
        self.fence = WorkspaceFence.from_config(side, workspace)
        self.motion = ServoMotion(self.guard, servos, _buses_of(servos, buses), control, estop, self.fence)

    def read_positions(self) -> FloatArray:
        return self.motion.positions()

    def read_currents_ma(self) -> FloatArray:
        """Motor currents [mA], joint1..joint8 (a load figure the sim does not have)."""
        return self.motion.currents_ma()

    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        return self.motion.move_to(targets_rad, speed_rad_s)

    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        return self.motion.follow(trajectory)

    def stop(self) -> None:
        self.motion.stop()

    def update(self, now_s: float, dt_s: float) -> None:
        self.motion.update(now_s, dt_s)


class RealHead(Head):
    """The head's two servos (yaw, pitch), from configuration (NICO's MX-64 by default)."""

    def __init__(
        self,
        servos: list[JointServo],
        buses: dict[str, ServoBus],
        *,
        speed_cap_rad_s: float,
        control: ControlConfig,
        estop: EStop,
        on_clip: ClipReport | None = None,
    ) -> None:
        self.joint_names = HEAD_JOINTS
        self.servos = servos
        self.guard = joint_guard("head", servos, speed_cap_rad_s, on_clip)
        self.motion = ServoMotion(self.guard, servos, _buses_of(servos, buses), control, estop)

    def read(self) -> FloatArray:
        return self.motion.positions()

    def move_to(self, yaw_rad: float, pitch_rad: float, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        return self.motion.move_to([yaw_rad, pitch_rad], speed_rad_s)

    def stop(self) -> None:
        self.motion.stop()

    def update(self, now_s: float, dt_s: float) -> None:
        self.motion.update(now_s, dt_s)
