"""The real RH8D hand: five actuated DoF on the hand's bus, grasping by motor current.

`close()` drives the fingers toward closed at the speed cap; a finger whose current reaches the grip threshold has
met the object and stops advancing, so its setpoint stays where the threshold was reached and the grip holds with
that force instead of crushing. With `min_gripping_fingers` stopped that way the hand holds something. While it
holds, a finger dragged open by `pull_opening_rad`, or a current risen by `pull_current_rise_ma` above the grip,
means someone pulls the object (the handover's cue that the person has taken it): `pulled` turns true.
A finger that has not followed its setpoint `finger_settle_timeout_s` after the setpoint arrived (an overloaded
actuator that shut down, a jammed finger) fails the command, naming the finger and what its servo says.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.hand import RH8DHand
from nicol.hardware.interfaces import UNKNOWN_HELD_OBJECT
from nicol.hardware.model.parts import HAND_CLOSED_RAD, HAND_DOF_NAMES, HAND_OPEN_RAD, Side
from nicol.hardware.real.config import ControlConfig, HandConfig
from nicol.hardware.real.motion import part_fault
from nicol.hardware.real.servo_bus import JointServo, ServoBus, set_goals
from nicol.hardware.safety import ClipReport, GuardedTargets
from nicol.hardware.workspace import EStop

HELD_OBJECT = UNKNOWN_HELD_OBJECT  # the real hand feels that it holds something, not what
EventSink = Callable[[str, str, str], None]  # kind, subject, detail


class RealHand(RH8DHand):
    def __init__(
        self,
        side: Side,
        servos: list[JointServo],
        bus: ServoBus,
        config: HandConfig,
        *,
        speed_cap_rad_s: float,
        control: ControlConfig,
        estop: EStop,
        events: EventSink | None = None,
        on_clip: ClipReport | None = None,
    ) -> None:
        super().__init__(side, speed_cap_rad_s, on_clip)
        self.servos = servos
        self.bus = bus
        self.config = config
        self.control = control
        self.estop = estop
        self.events = events
        for servo in servos:
            servo.joint_limits_rad = (HAND_OPEN_RAD, HAND_CLOSED_RAD)
        self.setpoint = self.read()
        self._goal = self.setpoint.copy()
        self._blocked = np.zeros(len(HAND_DOF_NAMES), dtype=bool)
        self._until_contact = False
        self._moving = False
        self._settle_s = 0.0
        self._holding = False
        self._grip_positions: FloatArray | None = None
        self._grip_currents: FloatArray | None = None
        self.pulled = False

    # --- the Hand interface ------------------------------------------------------------------------------------
    def read(self) -> FloatArray:
        return np.array([servo.position_rad for servo in self.servos])

    def read_currents_ma(self) -> FloatArray:
        return np.array([abs(servo.current_ma) for servo in self.servos])

    def holding(self) -> str | None:
        return HELD_OBJECT if self._holding else None

    def stop(self) -> None:
        self.halt("stopped", cancel=True)

    # --- commands ------------------------------------------------------------------------------------------------
    def _blocked_reason(self) -> str | None:
        return self.estop.refusal() or part_fault(f"{self.side} hand", self.servos, [self.bus])

    def _commanded_rad(self) -> FloatArray:
        return self.setpoint

    def _command(self, goal: FloatArray, until_contact: bool, description: str) -> CommandHandle[GuardedTargets]:
        guarded = self.guard.guard_targets(goal)
        reason = self._blocked_reason()
        if reason is not None:
            return CommandHandle.refused(description, guarded, reason)
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("superseded by a new command")
        self._goal = guarded.targets_rad.copy()
        self._blocked[:] = False
        self._until_contact = until_contact
        self._settle_s = 0.0
        if until_contact:
            self.pulled = False
        self._moving = True
        handle: CommandHandle[GuardedTargets] = CommandHandle(description, guarded, on_cancel=self._hold)
        self._handle = handle
        return handle

    def _release(self) -> None:
        if self._holding and self.events is not None:
            self.events("released", HELD_OBJECT, f"{self.side} hand")
        self._holding = False
        self._grip_positions = self._grip_currents = None
        self.pulled = False

    def _hold(self) -> None:
        """Stop where the last goals went (at most one tick's step on), as the arms do."""
        self._goal = self.setpoint.copy()
        self._moving = False
        set_goals(self.servos, self.setpoint)

    # --- the control tick ------------------------------------------------------------------------------------------
    def update(self, now_s: float, dt_s: float) -> None:
        reason = self._blocked_reason()
        if reason is not None:
            if self._moving:
                self.halt(reason)
            return
        currents = self.read_currents_ma()
        if self._holding:
            self._watch_grip(currents)
        if not self._moving:
            return
        if self._until_contact:
            touching = (currents >= self.config.grip_current_ma) & ~self._blocked
            self._blocked |= touching
        step = self.guard.speed_cap_rad_s * dt_s
        delta = np.clip(self._goal - self.setpoint, -step, step)
        self.setpoint = np.where(self._blocked, self.setpoint, self.setpoint + delta)
        set_goals(self.servos, self.setpoint)
        if self._handle is not None and not self._handle.done:
            self._progress(self._handle, dt_s)

    def _progress(self, handle: CommandHandle[GuardedTargets], dt_s: float) -> None:
        arrived = np.abs(self._goal - self.setpoint) < 1e-9
        free = ~self._blocked
        if np.all(arrived | self._blocked):
            lag = np.abs(self.read() - self.setpoint)
            lagging = (lag > self.control.arrival_tolerance_rad) & free
            if np.any(lagging):  # the setpoint is there; the fingers still follow, for a while
                self._settle_s += dt_s
                if self._settle_s > self.control.finger_settle_timeout_s + 1e-9:
                    self._unsettled(lag, lagging)
                return
            self._moving = False
            if self._until_contact and int(np.sum(self._blocked)) >= self.config.min_gripping_fingers:
                self._holding = True
                self._grip_positions = self.read()
                self._grip_currents = self.read_currents_ma()
                if self.events is not None:
                    gripping = ", ".join(name for name, hit in zip(HAND_DOF_NAMES, self._blocked, strict=True) if hit)
                    self.events("grasped", HELD_OBJECT, f"{self.side} hand ({gripping} at the grip current)")
            handle.succeed()
            return
        span = float(np.max(np.abs(handle.sent.targets_rad - HAND_OPEN_RAD))) or 1.0
        left = float(np.max(np.abs(self._goal - self.setpoint)[free])) if np.any(free) else 0.0
        handle.set_progress(1.0 - left / span)

    def _unsettled(self, lag: FloatArray, lagging: npt.NDArray[np.bool_]) -> None:
        """Fail the command naming the finger that lags most and what its servo says, and stop the hand."""
        worst = int(np.argmax(np.where(lagging, lag, -1.0)))
        why = self.bus.diagnose(self.servos[worst])
        self.setpoint = self.read()  # hold where the fingers are: a jammed finger is not pushed on
        self.halt(
            f"{self.side} hand: {HAND_DOF_NAMES[worst]} is {lag[worst]:.2f} rad short of its setpoint "
            f"{self.control.finger_settle_timeout_s:g} s after it arrived: {why}"
        )

    def _watch_grip(self, currents: FloatArray) -> None:
        if self.pulled or self._grip_positions is None or self._grip_currents is None:
            return
        gripping = self._blocked
        opened = (self._grip_positions - self.read())[gripping]
        rise = (currents - self._grip_currents)[gripping]
        if np.any(opened >= self.config.pull_opening_rad) or np.any(rise >= self.config.pull_current_rise_ma):
            self.pulled = True
            if self.events is not None:
                self.events(
                    "pulled",
                    HELD_OBJECT,
                    f"{self.side} hand: fingers opened by up to {float(np.max(opened, initial=0.0)):.2f} rad, "
                    f"current up by {float(np.max(rise, initial=0.0)):.0f} mA",
                )
