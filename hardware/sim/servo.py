"""Position-controlled joints in the sim: a setpoint that moves toward the goal under the speed cap.

pybullet's position motors chase the setpoint; the setpoint itself never moves faster than the cap, so the cap
holds whatever the motor gains. Moves arrive together (every joint scaled to the slowest one).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pybullet

from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import ArmMove
from nicol.hardware.safety import JointGuard, JointTrajectory
from nicol.hardware.sim.world import SimWorld

FloatArray = npt.NDArray[np.float64]

ARRIVAL_TOLERANCE_RAD = 0.01
SETTLE_TIMEOUT_S = 1.5  # after the setpoint arrives, how long the joints may take to follow before the move fails


class JointServo:
    """One part's joints (an arm, the head) under position control on one pybullet body."""

    def __init__(self, world: SimWorld, guard: JointGuard, max_force_nm: Sequence[float], position_gain: float) -> None:
        self.world = world
        self.guard = guard
        refs = [world.bodies.joint(name) for name in guard.joint_names]
        self.body = refs[0].body
        self.indices = [ref.index for ref in refs]
        self.max_force_nm = list(max_force_nm)
        self.position_gain = position_gain
        self.setpoint = self.read()
        self._sent: FloatArray | None = None  # the motor target last sent; resent only when it changes
        self._goal = self.setpoint.copy()
        self._speed_rad_s = guard.speed_cap_rad_s
        self._trajectory: JointTrajectory | None = None
        self._trajectory_start_s = 0.0
        self._start = self.setpoint.copy()
        self._handle: CommandHandle[ArmMove] | CommandHandle[JointTrajectory] | None = None
        self._settle_s = 0.0
        world.add_controller(self._before_physics)
        world.add_controller(self._after_physics, after_physics=True)

    def read(self) -> FloatArray:
        states = pybullet.getJointStates(self.body, self.indices, physicsClientId=self.world.client_id)
        return np.array([state[0] for state in states])

    def _replace(self, handle: CommandHandle[ArmMove] | CommandHandle[JointTrajectory]) -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("superseded by a new command")
        self._handle = handle
        self._settle_s = 0.0

    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None) -> CommandHandle[ArmMove]:
        guarded = self.guard.guard_targets(targets_rad)
        speed = self.guard.guard_speed(speed_rad_s)
        handle: CommandHandle[ArmMove] = CommandHandle(
            f"{self.guard.part} move", ArmMove(guarded, speed), on_cancel=self.hold
        )
        self._replace(handle)
        self._trajectory = None
        self._start = self.setpoint.copy()
        self._goal = guarded.targets_rad.copy()
        self._speed_rad_s = speed
        return handle

    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        sent = self.guard.guard_trajectory(trajectory, self.setpoint)
        handle: CommandHandle[JointTrajectory] = CommandHandle(
            f"{self.guard.part} trajectory", sent, on_cancel=self.hold
        )
        self._replace(handle)
        self._trajectory = sent
        self._speed_rad_s = self.guard.speed_cap_rad_s
        self._trajectory_start_s = self.world.time_s
        self._start = self.setpoint.copy()
        self._goal = sent.positions_rad[-1].copy()
        return handle

    def hold(self) -> None:
        """Freeze the setpoint where the joints are now."""
        self._trajectory = None
        self.setpoint = self.read()
        self._goal = self.setpoint.copy()

    def stop(self) -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("stopped")
        self.hold()

    def _before_physics(self, dt: float) -> None:
        if self._trajectory is not None:
            elapsed = self.world.time_s + dt - self._trajectory_start_s
            self.setpoint = self._trajectory.sample(elapsed)
        else:
            remaining = self._goal - self.setpoint
            largest = float(np.max(np.abs(remaining))) if remaining.size else 0.0
            step = self._speed_rad_s * dt
            self.setpoint = self._goal.copy() if largest <= step else self.setpoint + remaining * (step / largest)
        if self._sent is not None and np.array_equal(self._sent, self.setpoint):
            return
        self._sent = self.setpoint.copy()
        # The motor's own velocity limit keeps catch-up after a lag under the cap as well.
        for index, target, force in zip(self.indices, self.setpoint.tolist(), self.max_force_nm, strict=True):
            pybullet.setJointMotorControl2(
                self.body,
                index,
                pybullet.POSITION_CONTROL,
                targetPosition=target,
                force=force,
                positionGain=self.position_gain,
                maxVelocity=self._speed_rad_s,
                physicsClientId=self.world.client_id,
            )

    def _after_physics(self, dt: float) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        total = float(np.max(np.abs(self._goal - self._start))) or 1.0
        left = float(np.max(np.abs(self._goal - self.setpoint)))
        handle.set_progress(1.0 - left / total)
        if left > 0.0:
            return
        error = np.abs(self.read() - self._goal)
        if float(np.max(error)) <= ARRIVAL_TOLERANCE_RAD:
            self._trajectory = None
            handle.succeed()
            return
        self._settle_s += dt
        if self._settle_s > SETTLE_TIMEOUT_S:
            worst = int(np.argmax(error))
            name = self.guard.joint_names[worst]
            handle.fail(f"{name} stopped {error[worst]:.3f} rad short of its target (blocked?)")
            self.hold()
