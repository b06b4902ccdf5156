"""The servos of one bus as a unit: connected together, read together and written together, once per tick.

A `ServoBus` owns a `DynamixelBus` and the joints on it. Parts (arms, hands, head) set goals in joint radians on
their `JointServo`s; each tick the bus sends every changed goal in one Sync Write per goal register and reads every
servo's position and current in one Sync Read per state layout. Joint radians become motor ticks here, with each
joint's offset and direction, so nothing above this layer sees a tick; a goal tick is rounded toward the inside of
the joint's limits, never past them.

Health (`tick_read` / `tick_write`, once per control tick): a transfer error marks the bus faulted (`fault` holds the
reason, its parts stop and refuse commands). A faulted bus is not re-read with full retries every tick: it is
probed with a single attempt, one tick later, then at doubling intervals up to `FAULT_PROBE_MAX_INTERVAL_S`, so a
dead bus costs the other buses' control period almost nothing, and it recovers on the first clean probe. A bus
whose reads overrun the control period for `overrun_limit_s` in a row (a servo answering late) is faulted too. A
model without a Hardware Error Status (the RH8D's actuators) flags no overload in its replies, only drops its
torque: its Torque Enable is read every `TORQUE_CHECK_INTERVAL_S`, and a servo found with its torque off faults the
bus as an alert would. `fault_servo` is the servo a fault names, when it names one.
Every outcome goes to `events(kind, detail)`: `bus_error` (rate-limited to one per `BUS_ERROR_EVENT_INTERVAL_S`
per bus, the rest counted), `bus_fault`, `bus_recovered`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from nicol.hardware.real.config import BusConfig, JointConfig
from nicol.hardware.real.control_tables import ControlTable, Register, describe_hardware_error
from nicol.hardware.real.dynamixel_bus import BusError, DeviceError, DynamixelBus, ServoLabel

log = logging.getLogger("nicol.dynamixel")
FAULT_PROBE_MAX_INTERVAL_S = 1.0  # a faulted bus is probed at least this often [s of robot time]
BUS_ERROR_EVENT_INTERVAL_S = 1.0  # at most one bus_error event per bus in this long [s of robot time]
TORQUE_CHECK_INTERVAL_S = 0.1  # how often the torque of servos without a Hardware Error Status is read [s]
TORQUE_OFF = "its torque is off: the actuator shut itself down (overload or overheating)"
BusEvents = Callable[[str, str], None]  # (kind, detail): the robot publishes them with the bus's port


class JointServo:
    """One joint's servo: its configuration, the latest reading, and the goal parts ask for (joint radians)."""

    def __init__(self, config: JointConfig) -> None:
        self.config = config
        self.name = config.name
        self.dxl_id = config.id
        self.table: ControlTable = config.table
        self.position_rad = 0.0
        self.current_ma = 0.0
        self.goal_rad: float | None = None  # None: no goal set yet (nothing is written)
        self.joint_limits_rad: tuple[float, float] | None = None  # the part's limits (its guard's), when known
        self._written_tick: int | None = None

    # joint <-> motor: motor_rad = direction * joint_rad + offset_rad
    def goal_tick(self, joint_rad: float) -> int:
        """The motor tick nearest the joint angle that is within the joint's limits (rounding never crosses them)."""
        tick = self.table.ticks_from_rad(self.config.direction * joint_rad + self.config.offset_rad)
        if self.joint_limits_rad is None:
            return tick
        lower, upper = self.joint_limits_rad
        inward = 0
        if self.joint_rad_from_tick(tick) > upper:
            inward = -self.config.direction
        elif self.joint_rad_from_tick(tick) < lower:
            inward = self.config.direction
        if inward and self.table.min_tick <= tick + inward <= self.table.max_tick:
            tick += inward
        return tick

    def joint_rad_from_tick(self, tick: int) -> float:
        return (self.table.rad_from_ticks(tick) - self.config.offset_rad) * self.config.direction

    @property
    def limits_rad(self) -> tuple[float, float]:
        """The joint range the motor's tick range allows."""
        ends = sorted(self.joint_rad_from_tick(tick) for tick in (self.table.min_tick, self.table.max_tick))
        return ends[0], ends[1]


def set_goals(servos: Sequence[JointServo], goals_rad: Iterable[float]) -> None:
    """Ask each servo for its joint's goal (written to the bus on the next tick), one value per servo."""
    for servo, value in zip(servos, goals_rad, strict=True):
        servo.goal_rad = float(value)


@dataclass(frozen=True)
class _StateLayout:
    start: int
    length: int
    position: Register
    current: Register


class ServoBus:
    """Every servo on one serial port; `fault` says why the bus is faulted (None while healthy)."""

    def __init__(
        self,
        name: str,
        config: BusConfig,
        servos: Iterable[JointServo],
        *,
        control_period_s: float = 0.02,
        overrun_limit_s: float = 0.5,
        events: BusEvents | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name = name
        self.config = config
        self.servos = list(servos)
        labels = {servo.dxl_id: ServoLabel(servo.name, servo.table) for servo in self.servos}
        self.bus = DynamixelBus(
            config.port,
            config.baud_rate,
            reply_timeout_s=config.reply_timeout_s,
            retries=config.retries,
            servos=labels,
        )
        self.fault: str | None = None
        self.fault_error: BusError | None = None
        self.fault_servo: JointServo | None = None
        self.connected = False
        self.control_period_s = control_period_s
        self.overrun_limit_s = overrun_limit_s
        self.events = events
        self.wall_clock = wall_clock
        self.last_read_s = 0.0  # how long the last read took [s, wall]
        self.probes = 0  # single-attempt reads of the faulted bus since it faulted
        self._probe_at_s = 0.0
        self._probe_interval_s = 0.0
        self._overrun_since_s: float | None = None
        self._faulted_late = False  # the fault is replies arriving late (not a failed transfer)
        self._last_error_event_s: float | None = None
        self._errors_unreported = 0
        self._state_layouts = self._layouts()
        self._torque_watched = [
            servo
            for servo in self.servos
            if not servo.table.has("hardware_error_status") and servo.table.has("torque_enable")
        ]
        self._torque_checked_s: float | None = None

    @property
    def port(self) -> str:
        return self.config.port

    def connect(self, speed_caps_rad_s: dict[str, float]) -> None:
        """Open the port, check every servo's model, set position mode and the speed cap, hold, torque on."""
        self.bus.open()
        try:
            for servo in self.servos:
                self._prepare(servo, speed_caps_rad_s[servo.name])
        except BaseException:
            self.bus.close()
            raise
        self.connected = True

    def _prepare(self, servo: JointServo, speed_cap_rad_s: float) -> None:
        table, bus, dxl_id = servo.table, self.bus, servo.dxl_id
        model_number = bus.ping(dxl_id)
        if table.model_number is not None and model_number != table.model_number:
            raise DeviceError(
                f"{servo.name} (ID {dxl_id} on {self.port}) answers as model number {model_number}, "
                f"but the configuration says {table.model} ({table.model_number})",
                port=self.port,
                dxl_id=dxl_id,
                joint=servo.name,
            )
        bus.write(dxl_id, table.register("torque_enable"), 0)  # EEPROM (the operating mode) is writable only so
        if (
            table.position_mode is not None
            and bus.read(dxl_id, table.register("operating_mode")) != table.position_mode
        ):
            bus.write(dxl_id, table.register("operating_mode"), table.position_mode)
        bus.write(dxl_id, table.register(table.speed_register), table.speed_raw_from_rad_s(speed_cap_rad_s))
        present = bus.read(dxl_id, table.register("present_position"))
        servo.position_rad = servo.joint_rad_from_tick(present)
        bus.write(dxl_id, table.register("goal_position"), present)  # hold where it is: no jump at torque on
        servo._written_tick = present
        servo.goal_rad = servo.position_rad
        bus.write(dxl_id, table.register("torque_enable"), 1)

    def read_state(self, *, retries: int | None = None) -> None:
        """One Sync Read per state layout: every servo's present position [rad] and current [mA]."""
        for layout, servos in self._state_layouts:
            ids = [servo.dxl_id for servo in servos]
            replies = self.bus.sync_read(layout.start, layout.length, ids, retries=retries)
            for servo in servos:
                data = replies[servo.dxl_id]
                position = layout.position.decode(data[layout.position.address - layout.start :])
                current = layout.current.decode(data[layout.current.address - layout.start :])
                servo.position_rad = servo.joint_rad_from_tick(position)
                servo.current_ma = servo.table.current_ma_from_raw(current)

    def write_goals(self) -> int:
        """One Sync Write per goal register of every goal that changed; returns how many servos got one."""
        groups: dict[Register, dict[int, int]] = {}
        changed: list[tuple[JointServo, int]] = []
        for servo in self.servos:
            if servo.goal_rad is None:
                continue
            tick = servo.goal_tick(servo.goal_rad)
            if tick == servo._written_tick:
                continue
            groups.setdefault(servo.table.register("goal_position"), {})[servo.dxl_id] = tick
            changed.append((servo, tick))
        for register, values in groups.items():
            self.bus.sync_write(register, values)
        for servo, tick in changed:
            servo._written_tick = tick
        return len(changed)

    # --- health, once per control tick ---------------------------------------------------------------------------
    def tick_read(self, now_s: float) -> None:
        """Read the state (healthy), or probe the faulted bus once when a probe is due."""
        if self.fault is not None and now_s + 1e-9 < self._probe_at_s:
            return
        probing = self.fault is not None
        started_s = self.wall_clock()
        try:
            self.read_state(retries=0 if probing else None)
            self._check_torque(now_s, retries=0 if probing else None, due=probing)
        except BusError as error:
            self.last_read_s = self.wall_clock() - started_s
            self._failed(now_s, error)
            return
        self.last_read_s = took_s = self.wall_clock() - started_s
        if probing:
            # A clean probe answers within the reply timeout; after late replies, within the control period.
            allowed_s = self.control_period_s if self._faulted_late else self.config.reply_timeout_s
            if took_s <= allowed_s:
                self._recovered(now_s)
            else:
                self._failed(now_s, None, f"{self._slowest_reply()}: the probe took {took_s:.3f} s")
            return
        self._watch_overrun(now_s, took_s)

    def tick_write(self, now_s: float) -> bool:
        """Send the changed goals (a faulted bus too: a Sync Write needs no reply, so servos that still listen get
        their hold goals); False when this write faulted a healthy bus."""
        try:
            self.write_goals()
        except BusError as error:
            if self.fault is not None:  # known: reported (rate-limited), the probes go on as planned
                self._report_error(now_s, str(error))
                return True
            self._failed(now_s, error)
            return False
        return True

    def _check_torque(self, now_s: float, *, retries: int | None, due: bool) -> None:
        """Read the Torque Enable of the servos that flag no hardware error (when `due`, or once the interval has
        passed); DeviceError for the first found with its torque off."""
        if not self._torque_watched:
            return
        last = self._torque_checked_s
        if not due and last is not None and now_s - last < TORQUE_CHECK_INTERVAL_S - 1e-9:
            return
        self._torque_checked_s = now_s
        grouped: dict[Register, list[JointServo]] = {}
        for servo in self._torque_watched:
            grouped.setdefault(servo.table.register("torque_enable"), []).append(servo)
        for register, servos in grouped.items():
            ids = [servo.dxl_id for servo in servos]
            replies = self.bus.sync_read(register.address, register.size, ids, retries=retries)
            for servo in servos:
                if not register.decode(replies[servo.dxl_id]):
                    raise DeviceError(
                        f"{servo.name} (ID {servo.dxl_id} on {self.port}): {TORQUE_OFF}",
                        port=self.port,
                        dxl_id=servo.dxl_id,
                        joint=servo.name,
                    )

    def _watch_overrun(self, now_s: float, took_s: float) -> None:
        if took_s <= self.control_period_s:
            self._overrun_since_s = None
            return
        if self._overrun_since_s is None:
            self._overrun_since_s = now_s
        if now_s - self._overrun_since_s + self.control_period_s >= self.overrun_limit_s - 1e-9:
            self._failed(
                now_s,
                None,
                f"{self._slowest_reply()}: replies arrive late, the bus's reads took up to {took_s:.3f} s, over the "
                f"{self.control_period_s:g} s control period for {self.overrun_limit_s:g} s",
            )

    def _slowest_id(self) -> int | None:
        waits = self.bus.reply_waits_s
        return max(waits, key=lambda key: waits[key]) if waits else None

    def _servo_with_id(self, dxl_id: int | None) -> JointServo | None:
        return next((servo for servo in self.servos if servo.dxl_id == dxl_id), None) if dxl_id is not None else None

    def _slowest_reply(self) -> str:
        dxl_id = self._slowest_id()
        if dxl_id is None:
            return f"bus {self.port}"
        servo = self._servo_with_id(dxl_id)
        return f"{servo.name} (ID {dxl_id} on {self.port})" if servo else f"ID {dxl_id} on {self.port}"

    def _failed(self, now_s: float, error: BusError | None, message: str | None = None) -> None:
        """A transfer failed (or overran): report it, mark the bus faulted, schedule the next probe."""
        reason = str(error) if error is not None else str(message)
        self._report_error(now_s, reason)
        self._overrun_since_s = None
        if self.fault is None:
            self._faulted_late = error is None
            log.error("bus %s: %s", self.name, reason)
            self.fault, self.fault_error = reason, error
            self.fault_servo = self._servo_with_id(error.dxl_id if error is not None else self._slowest_id())
            self.probes = 0
            self._probe_interval_s = 0.0
            if self.events is not None:
                self.events("bus_fault", f"bus {self.name} faulted: {reason}")
        else:
            self.probes += 1
        self._probe_interval_s = min(
            FAULT_PROBE_MAX_INTERVAL_S, max(self.control_period_s, 2.0 * self._probe_interval_s)
        )
        self._probe_at_s = now_s + self._probe_interval_s

    def _report_error(self, now_s: float, reason: str) -> None:
        last = self._last_error_event_s
        if last is not None and now_s - last < BUS_ERROR_EVENT_INTERVAL_S - 1e-9:
            self._errors_unreported += 1
            return
        more = f" ({self._errors_unreported} more since the last report)" if self._errors_unreported else ""
        self._last_error_event_s = now_s
        self._errors_unreported = 0
        if self.events is not None:
            self.events("bus_error", f"bus {self.name}: {reason}{more}")

    def _recovered(self, now_s: float) -> None:
        log.warning("bus %s answers again after: %s", self.name, self.fault)
        if self.events is not None:
            self.events("bus_recovered", f"bus {self.name}: {self.fault}")
        self.fault = self.fault_error = self.fault_servo = None
        self._probe_interval_s = 0.0

    def diagnose(self, servo: JointServo) -> str:
        """What a servo that does not follow its goal says about itself: its hardware error, or its torque off."""
        table, dxl_id = servo.table, servo.dxl_id
        try:
            if table.has("hardware_error_status"):
                status = self.bus.read(dxl_id, table.register("hardware_error_status"), retries=0, check_alert=False)
                if status:
                    return f"it reports {describe_hardware_error(status)}"
            if not self.bus.read(dxl_id, table.register("torque_enable"), retries=0, check_alert=False):
                return TORQUE_OFF
        except BusError as error:
            return f"it could not be asked why: {error}"
        return "it reports no error (blocked?)"

    def hold(self, servos: Sequence[JointServo] | None = None) -> None:
        """Goals at the latest measured positions (sent on the next write)."""
        for servo in servos if servos is not None else self.servos:
            servo.goal_rad = servo.position_rad

    def disconnect(self, *, torque_off: bool = False) -> None:
        """Hold every servo where it is (or drop torque), then close the port; safe to call twice or when gone."""
        if not self.bus.is_open:
            self.connected = False
            return
        try:
            if self.connected:
                self._leave_holding(torque_off=torque_off)
        finally:
            self.bus.close()
            self.connected = False

    def _leave_holding(self, *, torque_off: bool) -> None:
        """Hold goals for every servo, sent whatever else fails: where each was read now, else the goals already
        given (a stopped part's, at most one tick's step on), so a dead servo does not cost the others their holds."""
        try:
            self.read_state(retries=0 if self.fault is not None else None)
            self.hold()
        except BusError as error:
            log.warning("bus %s: holding at the last goals, the servos could not be read: %s", self.port, error)
            self.hold([servo for servo in self.servos if servo.goal_rad is None])
        for servo in self.servos:
            servo._written_tick = None  # resend every hold: an interrupted tick may have left goals unsent
        try:
            self.write_goals()
            self.read_state(retries=0)  # a Sync Write has no reply: a round trip shows the holds have arrived
        except BusError as error:
            log.warning("bus %s: the hold goals may not all have arrived: %s", self.port, error)
        if torque_off:
            for servo in self.servos:
                try:
                    self.bus.write(servo.dxl_id, servo.table.register("torque_enable"), 0)
                except BusError as error:
                    log.warning("bus %s: torque of %s left on: %s", self.port, servo.name, error)

    def _layouts(self) -> list[tuple[_StateLayout, list[JointServo]]]:
        grouped: dict[_StateLayout, list[JointServo]] = {}
        for servo in self.servos:
            start, length = servo.table.state_span
            layout = _StateLayout(
                start, length, servo.table.register("present_position"), servo.table.register("present_current")
            )
            grouped.setdefault(layout, []).append(servo)
        return list(grouped.items())
