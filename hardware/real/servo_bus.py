"""The servos of one bus as a unit: connected together, read together and written together, once per tick.

A `ServoBus` owns a `DynamixelBus` and the joints on it. Parts (arms, hands, head) set goals in joint radians on
their `JointServo`s; each tick the bus sends every changed goal in one Sync Write per goal register and reads every
servo's position and current in one Sync Read per state layout. Joint radians become motor ticks here, with each
joint's offset and direction, so nothing above this layer sees a tick.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from nicol.hardware.real.config import BusConfig, JointConfig
from nicol.hardware.real.control_tables import ControlTable, Register
from nicol.hardware.real.dynamixel_bus import BusError, DeviceError, DynamixelBus, ServoLabel

log = logging.getLogger("nicol.dynamixel")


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
        self._written_tick: int | None = None

    # joint <-> motor: motor_rad = direction * joint_rad + offset_rad
    def goal_tick(self, joint_rad: float) -> int:
        return self.table.ticks_from_rad(self.config.direction * joint_rad + self.config.offset_rad)

    def joint_rad_from_tick(self, tick: int) -> float:
        return (self.table.rad_from_ticks(tick) - self.config.offset_rad) * self.config.direction

    @property
    def limits_rad(self) -> tuple[float, float]:
        """The joint range the motor's tick range allows."""
        ends = sorted(self.joint_rad_from_tick(tick) for tick in (self.table.min_tick, self.table.max_tick))
        return ends[0], ends[1]


@dataclass(frozen=True)
class _StateLayout:
    start: int
    length: int
    position: Register
    current: Register


class ServoBus:
    """Every servo on one serial port; `fault` holds the last tick's error on it (None while healthy)."""

    def __init__(self, name: str, config: BusConfig, servos: Iterable[JointServo]) -> None:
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
        self.connected = False
        self._state_layouts = self._layouts()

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

    def read_state(self) -> None:
        """One Sync Read per state layout: every servo's present position [rad] and current [mA]."""
        for layout, servos in self._state_layouts:
            replies = self.bus.sync_read(layout.start, layout.length, [servo.dxl_id for servo in servos])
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
                try:
                    self.read_state()
                    self.hold()
                    self.write_goals()
                    self.read_state()  # a Sync Write has no reply: a round trip shows the holds have arrived
                    if torque_off:
                        for servo in self.servos:
                            self.bus.write(servo.dxl_id, servo.table.register("torque_enable"), 0)
                except BusError as error:
                    log.warning("bus %s: could not leave the servos holding: %s", self.port, error)
        finally:
            self.bus.close()
            self.connected = False

    def _layouts(self) -> list[tuple[_StateLayout, list[JointServo]]]:
        grouped: dict[_StateLayout, list[JointServo]] = {}
        for servo in self.servos:
            start, length = servo.table.state_span
            layout = _StateLayout(
                start, length, servo.table.register("present_position"), servo.table.register("present_current")
            )
            grouped.setdefault(layout, []).append(servo)
        return list(grouped.items())
