"""Position-controlled joints in the sim: a setpoint that moves toward the goal under the speed cap.

pybullet's position motors chase the setpoint; the setpoint itself never moves faster than the cap. A motor asks
for `gain * (target - position) / dt` of joint speed, so the target sent is kept within `speed * dt / gain` of
where the joint is: after a lag (a push, a heavy load) the joint catches up at the cap, never faster. Moves arrive
together (every joint scaled to the slowest one). A part at rest with its target sent costs no calls per step.
The safety the real driver applies applies here too: while the e-stop is engaged every command is refused, and an
arm command whose joint-space path would enter the workspace fence is refused with the real driver's words.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
import pybullet

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import ArmMove
from nicol.hardware.safety import JointGuard, JointTrajectory
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.workspace import EStop

PathCheck = Callable[[FloatArray, list[FloatArray]], str | None]  # (start, waypoints) -> why refused, or None

ARRIVAL_TOLERANCE_RAD = 0.01
SETTLE_TIMEOUT_S = 1.5  # after the setpoint arrives, how long the joints may take to follow before the move fails


class JointServo:
    """One part's joints (an arm, the head) under position control on one pybullet body.

    A command becomes a path of timed knots (now at the current setpoint, then the goal or the trajectory's
    waypoints); each step samples it. The per-step work is plain Python over a handful of floats: numpy's per-call
    cost would exceed the arithmetic at eight joints.
    """

    def __init__(
        self,
        world: SimWorld,
        guard: JointGuard,
        max_force_nm: Sequence[float],
        position_gain: float,
        *,
        estop: EStop | None = None,
        fence: PathCheck | None = None,
    ) -> None:
        self.world = world
        self.guard = guard
        self.estop = estop or EStop()
        self.fence = fence
        refs = [world.bodies.joint(name) for name in guard.joint_names]
        self.body = refs[0].body
        self.indices = [ref.index for ref in refs]
        self.max_force_nm = list(max_force_nm)
        self.position_gain = position_gain
        self._gains = [position_gain] * len(self.indices)
        self._setpoint: list[float] = self.read().tolist()
        self._goal: list[float] = list(self._setpoint)
        self._knot_times_s: list[float] = [world.time_s]
        self._knots: list[list[float]] = [list(self._setpoint)]
        self._segment = 0
        self._speed_rad_s = guard.speed_cap_rad_s
        self._sent: list[float] | None = None  # the motor target last sent; resent only when it changes
        self._sent_limited = False  # the target sent was held back toward the joint (it lags the setpoint)
        self._handle: CommandHandle[ArmMove] | CommandHandle[JointTrajectory] | None = None
        self._settle_s = 0.0
        world.add_controller(self._before_physics)
        world.add_controller(self._after_physics, after_physics=True)

    @property
    def setpoint(self) -> FloatArray:
        """Where the motors are being led now [rad]."""
        return np.array(self._setpoint)

    def read(self) -> FloatArray:
        states = pybullet.getJointStates(self.body, self.indices, physicsClientId=self.world.client_id)
        return np.array([state[0] for state in states])

    def _start_path(
        self,
        handle: CommandHandle[ArmMove] | CommandHandle[JointTrajectory],
        times_s: list[float],
        knots: list[list[float]],
    ) -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("superseded by a new command")
        self._handle = handle
        self._settle_s = 0.0
        now = self.world.time_s
        self._knot_times_s = [now, *(now + t for t in times_s)]
        self._knots = [list(self._setpoint), *knots]
        self._goal = list(knots[-1]) if knots else list(self._setpoint)
        self._segment = 0

    def _refusal(self, waypoints: list[FloatArray]) -> str | None:
        """Why a command is refused now: the e-stop, or its path entering the workspace fence."""
        reason = self.estop.refusal()
        if reason is None and self.fence is not None:
            reason = self.fence(np.array(self._setpoint), waypoints)
            if reason is not None:
                self.guard.report(f"refused: {reason}")
        return reason

    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None) -> CommandHandle[ArmMove]:
        guarded = self.guard.guard_targets(targets_rad)
        speed = self.guard.guard_speed(speed_rad_s)
        description = f"{self.guard.part} move"
        reason = self._refusal([guarded.targets_rad])
        if reason is not None:
            return CommandHandle.refused(description, ArmMove(guarded, speed), reason)
        handle: CommandHandle[ArmMove] = CommandHandle(description, ArmMove(guarded, speed), on_cancel=self.hold)
        goal = guarded.targets_rad.tolist()
        largest = max(abs(g - s) for g, s in zip(goal, self._setpoint, strict=True))
        self._speed_rad_s = speed
        self._start_path(handle, [largest / speed], [goal])
        return handle

    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        sent = self.guard.guard_trajectory(trajectory, self.setpoint)
        description = f"{self.guard.part} trajectory"
        reason = self._refusal(list(sent.positions_rad))
        if reason is not None:
            return CommandHandle.refused(description, sent, reason)
        handle: CommandHandle[JointTrajectory] = CommandHandle(description, sent, on_cancel=self.hold)
        self._speed_rad_s = self.guard.speed_cap_rad_s
        self._start_path(handle, sent.times_s.tolist(), sent.positions_rad.tolist())
        return handle

    def hold(self) -> None:
        """Freeze the setpoint where the joints are now."""
        self._setpoint = self.read().tolist()
        now = self.world.time_s
        self._knot_times_s, self._knots, self._segment = [now], [list(self._setpoint)], 0
        self._goal = list(self._setpoint)

    def stop(self) -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("stopped")
        self.hold()

    def halt(self, reason: str, *, cancel: bool = False) -> None:
        """Stop because of the e-stop: the running command fails (or is cancelled) with the reason."""
        if self._handle is not None:
            self._handle.end(reason, cancel=cancel)
        self.hold()

    def _sample(self, time_s: float) -> list[float]:
        """The path at `time_s`: linear between knots, held at the last one."""
        times = self._knot_times_s
        if time_s >= times[-1]:
            return self._goal
        while times[self._segment + 1] <= time_s:
            self._segment += 1
        t0, t1 = times[self._segment], times[self._segment + 1]
        alpha = (time_s - t0) / (t1 - t0)
        a, b = self._knots[self._segment], self._knots[self._segment + 1]
        return [x + (y - x) * alpha for x, y in zip(a, b, strict=True)]

    def _before_physics(self, dt: float) -> None:
        self._setpoint = self._sample(self.world.time_s + dt)
        if not self._sent_limited and self._sent == self._setpoint:
            return  # resting, or holding a target already sent: no call at all
        reach = self._speed_rad_s * dt / self.position_gain
        states = pybullet.getJointStates(self.body, self.indices, physicsClientId=self.world.client_id)
        target = []
        limited = False
        for state, wanted in zip(states, self._setpoint, strict=True):
            position = state[0]
            if wanted > position + reach:
                target.append(position + reach)
                limited = True
            elif wanted < position - reach:
                target.append(position - reach)
                limited = True
            else:
                target.append(wanted)
        self._sent_limited = limited
        self._sent = target
        pybullet.setJointMotorControlArray(
            self.body,
            self.indices,
            pybullet.POSITION_CONTROL,
            targetPositions=target,
            forces=self.max_force_nm,
            positionGains=self._gains,
            physicsClientId=self.world.client_id,
        )

    def _after_physics(self, dt: float) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        start_s, end_s = self._knot_times_s[0], self._knot_times_s[-1]
        now = self.world.time_s
        if now < end_s:
            handle.set_progress((now - start_s) / (end_s - start_s))
            return
        handle.set_progress(1.0)
        error = np.abs(self.read() - np.array(self._goal))
        if float(np.max(error)) <= ARRIVAL_TOLERANCE_RAD:
            handle.succeed()
            return
        self._settle_s += dt
        if self._settle_s > SETTLE_TIMEOUT_S:
            worst = int(np.argmax(error))
            name = self.guard.joint_names[worst]
            handle.fail(f"{name} stopped {error[worst]:.3f} rad short of its target (blocked?)")
            self.hold()
