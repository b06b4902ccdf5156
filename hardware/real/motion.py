"""Position control of a part's joints on real servos, one setpoint per control tick.

The setpoint moves toward the goal no faster than the commanded speed (joints scaled to arrive together), or
follows a trajectory's samples; each tick it becomes the servos' goal positions, while the profile velocity set at
connect keeps the servos themselves under the part's speed cap. A command whose joint-space path would enter the
workspace fence is refused when it is given (the simulator's check, the same words); every tick the motion then
checks the part's buses: a bus error stops the part where it is and fails the running command with the error's
message, after the part's name (and the servo's, when it is the part's own: `right arm: r_joint4 is out of action:
...`, else the bus's: `right arm: bus right_hand stopped: index ...`); so does the e-stop, and a setpoint that would
enter the fence.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import ArmMove
from nicol.hardware.real.config import ControlConfig
from nicol.hardware.real.servo_bus import JointServo, ServoBus, set_goals
from nicol.hardware.safety import JointGuard, JointTrajectory
from nicol.hardware.workspace import EStop, WorkspaceFence


def bus_fault(buses: Sequence[ServoBus]) -> str | None:
    """The first fault among the buses a part uses."""
    for bus in buses:
        if bus.fault is not None:
            return bus.fault
        if not bus.connected:
            return f"bus {bus.port} is not connected"
    return None


def part_fault(part: str, servos: Sequence[JointServo], buses: Sequence[ServoBus]) -> str | None:
    """Why a part cannot move, in words that name it: the first fault among its buses after the part's name, and
    the servo's where the fault is one of the part's own servos (the bus's, where it is another part's)."""
    reason = bus_fault(buses)
    if reason is None:
        return None
    faulted = next((bus for bus in buses if bus.fault is not None), None)
    culprit = faulted.fault_servo if faulted is not None else None
    if culprit is None or faulted is None:
        return f"{part}: {reason}"
    if any(servo is culprit for servo in servos):
        return f"{part}: {culprit.name} is out of action: {reason}"
    return f"{part}: bus {faulted.name} stopped: {reason}"


class ServoMotion:
    """The joints of one part (an arm, the head): goals, trajectories, stop, and the per-tick update."""

    def __init__(
        self,
        guard: JointGuard,
        servos: Sequence[JointServo],
        buses: Sequence[ServoBus],
        control: ControlConfig,
        estop: EStop,
        fence: WorkspaceFence | None = None,
    ) -> None:
        self.guard = guard
        self.servos = list(servos)
        self.buses = list(buses)
        self.control = control
        self.estop = estop
        self.fence = fence
        self.setpoint = self.positions()
        self._goal = self.setpoint.copy()
        self._start = self.setpoint.copy()
        self._speed_rad_s = guard.speed_cap_rad_s
        self._trajectory: JointTrajectory | None = None
        self._trajectory_start_s: float | None = None
        self._handle: CommandHandle[ArmMove] | CommandHandle[JointTrajectory] | None = None
        self._settle_s = 0.0
        self._holding = True

    def positions(self) -> FloatArray:
        return np.array([servo.position_rad for servo in self.servos])

    def currents_ma(self) -> FloatArray:
        return np.array([servo.current_ma for servo in self.servos])

    def _blocked(self) -> str | None:
        return self.estop.refusal() or part_fault(self.guard.part, self.servos, self.buses)

    def _replace(self, handle: CommandHandle[ArmMove] | CommandHandle[JointTrajectory]) -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("superseded by a new command")
        self._handle = handle
        self._settle_s = 0.0
        self._holding = False

    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None) -> CommandHandle[ArmMove]:
        guarded = self.guard.guard_targets(targets_rad)
        speed = self.guard.guard_speed(speed_rad_s)
        description = f"{self.guard.part} move"
        sent = ArmMove(guarded, speed)
        reason = self._blocked() or self._fence_reason([guarded.targets_rad])
        if reason is not None:
            return CommandHandle.refused(description, sent, reason)
        handle: CommandHandle[ArmMove] = CommandHandle(description, sent, on_cancel=self.hold)
        self._replace(handle)
        self._trajectory = None
        self._start = self.setpoint.copy()
        self._goal = guarded.targets_rad.copy()
        self._speed_rad_s = speed
        return handle

    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        sent = self.guard.guard_trajectory(trajectory, self.setpoint)
        description = f"{self.guard.part} trajectory"
        reason = self._blocked() or self._fence_reason(list(sent.positions_rad))
        if reason is not None:
            return CommandHandle.refused(description, sent, reason)
        handle: CommandHandle[JointTrajectory] = CommandHandle(description, sent, on_cancel=self.hold)
        self._replace(handle)
        self._trajectory = sent
        self._trajectory_start_s = None  # set on the first tick
        self._speed_rad_s = self.guard.speed_cap_rad_s
        self._start = self.setpoint.copy()
        self._goal = sent.positions_rad[-1].copy()
        return handle

    def _fence_reason(self, waypoints: list[FloatArray]) -> str | None:
        """Why the path from the setpoint through the waypoints is refused by the workspace fence, or None."""
        if self.fence is None:
            return None
        reason = self.fence.path_refusal(self.setpoint, waypoints)
        if reason is not None:
            self.guard.report(f"refused: {reason}")
        return reason

    def hold(self, *, at_measured: bool = False) -> None:
        """Freeze the setpoint (written on the next tick).

        By default where the last goal went: the servos finish at most one tick's step and stop, never turning
        back. `at_measured` holds where the joints were read instead (a blocked joint must not be pushed on).
        """
        self._trajectory = None
        if at_measured:
            self.setpoint = self.positions()
        self._goal = self.setpoint.copy()
        self._holding = True
        set_goals(self.servos, self.setpoint)

    def stop(self, reason: str = "stopped") -> None:
        if self._handle is not None and not self._handle.done:
            self._handle.cancel(reason)
        self.hold()

    def halt(self, reason: str) -> None:
        """Stop because something went wrong: the running command fails with the reason."""
        if self._handle is not None and not self._handle.done:
            self._handle.fail(reason)
        self.hold()

    def update(self, now_s: float, dt_s: float) -> None:
        """One control tick, after the buses were read and before they are written."""
        reason = self._blocked()
        if reason is not None:
            if not self._holding or (self._handle is not None and not self._handle.done):
                self.halt(reason)
            return
        if self._holding:
            return
        previous = self.setpoint
        if self._trajectory is not None:
            if self._trajectory_start_s is None:
                self._trajectory_start_s = now_s - dt_s
            following = self._trajectory.sample(now_s - self._trajectory_start_s)
            if now_s - self._trajectory_start_s >= self._trajectory.duration_s:
                following = self._goal.copy()
            step_limit = self.guard.speed_cap_rad_s * dt_s
            following = previous + np.clip(following - previous, -step_limit, step_limit)
        else:
            remaining = self._goal - previous
            largest = float(np.max(np.abs(remaining))) if remaining.size else 0.0
            step = self._speed_rad_s * dt_s
            following = self._goal.copy() if largest <= step else previous + remaining * (step / largest)
        if self.fence is not None:
            violation = self.fence.step_refusal(previous, following)
            if violation is not None:
                self.guard.report(f"stopped: {violation}")
                self.halt(violation)
                return
        self.setpoint = np.clip(following, self.guard.lower_rad, self.guard.upper_rad)
        set_goals(self.servos, self.setpoint)
        self._progress(dt_s)

    def _progress(self, dt_s: float) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        total = float(np.max(np.abs(self._goal - self._start))) or 1.0
        left = float(np.max(np.abs(self._goal - self.setpoint)))
        handle.set_progress(1.0 - left / total)
        if left > 1e-12:
            return
        error = np.abs(self.positions() - self._goal)
        if float(np.max(error)) <= self.control.arrival_tolerance_rad:
            self._trajectory = None
            self._holding = True  # keep the goal as the setpoint; nothing moves until the next command
            handle.succeed()
            return
        self._settle_s += dt_s
        if self._settle_s > self.control.settle_timeout_s:
            worst = int(np.argmax(error))
            handle.fail(
                f"{self.guard.joint_names[worst]} stopped {error[worst]:.3f} rad short of its target (blocked?)"
            )
            self.hold()
