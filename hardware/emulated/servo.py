"""One emulated DYNAMIXEL servo: its control table in memory, a position that follows the goal at the profile
velocity, the current it draws, an object it can close on, and the faults a real servo shows.

Or, driven by a plant (`plant_driven`: the simulator behind the emulators, `nicol.hardware.emulated.plant`), the
servo only holds registers: the plant reads what the driver asked (`goal_rad`, `speed_rad_s`, `driving`) and writes
back what it measured (`measure`), so the motion and the grip are the simulator's.

Registers come from `nicol.hardware.real.control_tables`, the same data the drivers use, so a register the driver
gets wrong reads wrong here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nicol.hardware.emulated.protocol import ERROR_ACCESS
from nicol.hardware.real.control_tables import STATUS_ALERT_BIT, ControlTable

HARDWARE_ERROR_OVERLOAD = 0x20
DEFAULT_FIRMWARE_VERSION = 45
DEFAULT_IDLE_CURRENT_MA = 12.0
DEFAULT_MOVING_CURRENT_MA = 60.0
DEFAULT_MAX_SPEED_RAD_S = 6.0  # how fast a servo runs when its speed register says "no limit"


@dataclass(frozen=True)
class RegisterWrite:
    """One value a servo received: when (emulated time), which register, the raw value, and where the servo was."""

    time_s: float
    register: str
    value: int
    position_tick: int


class EmulatedServo:
    """One servo: a control table in memory, a position that follows the goal, current, and switchable faults."""

    def __init__(
        self,
        dxl_id: int,
        table: ControlTable,
        *,
        position_rad: float = 0.0,
        model_number: int | None = None,
        firmware_version: int = DEFAULT_FIRMWARE_VERSION,
        max_speed_rad_s: float = DEFAULT_MAX_SPEED_RAD_S,
    ) -> None:
        self.dxl_id = dxl_id
        self.table = table
        self.memory = bytearray(table.size_bytes)
        self.max_speed_rad_s = max_speed_rad_s
        self._position_tick = float(table.ticks_from_rad(position_rad))
        self._velocity_tick_s = 0.0
        self._updated_s: float | None = None
        self._by_address = {register.address: name for name, register in table.registers.items()}
        self.writes: list[RegisterWrite] = []
        self.plant_driven = False  # position, speed and current come from `measure`, not from the model below
        self._measured_current_ma = 0.0
        # Faults
        self.silent = False  # answers nothing (unpowered, wrong ID, broken cable to it)
        self.corrupt_crc = False  # answers with a wrong CRC
        self.reply_delay_s = 0.0  # answers this late (wall time)
        self.late_replies: int | None = None  # how many of the next replies are late (None: all)
        # A grip: an object stops the motion at `contact_tick`; pressing on it draws current.
        self._contact_tick: float | None = None
        self._closing_sign = 1
        self._stiffness_ma_per_tick = 0.0
        self._extra_current_ma = 0.0
        self._set("model_number", model_number if model_number is not None else (table.model_number or 0))
        self._set("firmware_version", firmware_version)
        self._set("id", dxl_id)
        for name, value in table.eeprom_defaults.items():
            self._set(name, value)
        if table.has("max_position_limit"):
            self._set("max_position_limit", table.max_tick)
            self._set("min_position_limit", table.min_tick)
        if table.has("torque_limit"):
            self._set("torque_limit", 1023)
        self._set("goal_position", int(self._position_tick))
        self._refresh_present()

    # --- registers -----------------------------------------------------------------------------------------------
    def _set(self, name: str, value: int) -> None:
        register = self.table.register(name)
        self.memory[register.address : register.end] = register.encode(value)

    def get(self, name: str) -> int:
        """A register's raw value as the servo holds it now."""
        register = self.table.register(name)
        return register.decode(self.memory[register.address : register.end])

    @property
    def torque_enabled(self) -> bool:
        return bool(self.get("torque_enable"))

    @property
    def hardware_error(self) -> int:
        return self.get("hardware_error_status") if self.table.has("hardware_error_status") else 0

    @property
    def position_tick(self) -> float:
        return self._position_tick

    @property
    def position_rad(self) -> float:
        return self.table.rad_from_ticks(round(self._position_tick))

    @property
    def goal_rad(self) -> float:
        """The goal position the driver wrote, as a motor angle [rad]."""
        return self.table.rad_from_ticks(self.get("goal_position"))

    @property
    def speed_rad_s(self) -> float:
        """How fast the servo runs toward its goal: its speed register (profile velocity, moving speed) [rad/s]."""
        return self._speed_tick_s() * self.table.rad_per_tick

    @property
    def driving(self) -> bool:
        """Whether the motor drives toward the goal: torque on and no hardware error."""
        return self.torque_enabled and not self.hardware_error

    def measure(self, position_rad: float, velocity_rad_s: float, current_ma: float) -> None:
        """What the plant measured of the motor (angle [rad], speed [rad/s], current [mA]): the present registers."""
        self._position_tick = self.table.zero_tick + position_rad / self.table.rad_per_tick
        self._velocity_tick_s = velocity_rad_s / self.table.rad_per_tick
        self._measured_current_ma = current_ma
        self._refresh_present()

    def goal_writes(self) -> list[RegisterWrite]:
        return [write for write in self.writes if write.register == "goal_position"]

    # --- faults and the world ------------------------------------------------------------------------------------
    def overload(self) -> None:
        """The servo detects overload: it sets its Hardware Error Status, drops torque and flags every reply."""
        if self.table.has("hardware_error_status"):
            self._set("hardware_error_status", self.hardware_error | HARDWARE_ERROR_OVERLOAD)
        self._set("torque_enable", 0)

    def place_object(self, contact_rad: float, *, closing: int = 1, stiffness_ma_per_rad: float = 900.0) -> None:
        """Put an object in the way: motion in the `closing` direction (+1 more ticks) stops at `contact_rad`."""
        if self.plant_driven:
            raise ValueError(f"servo {self.dxl_id} is driven by a plant: put the object in the plant's world")
        if closing not in (1, -1):
            raise ValueError(f"closing is +1 or -1, got {closing}")
        self._contact_tick = float(self.table.ticks_from_rad(contact_rad))
        self._closing_sign = closing
        self._stiffness_ma_per_tick = stiffness_ma_per_rad * self.table.rad_per_tick
        self._extra_current_ma = 0.0

    def pull_object(self, drag_rad: float, extra_current_ma: float = 0.0) -> None:
        """Someone pulls the held object: the contact moves back by `drag_rad` and the current rises."""
        if self._contact_tick is None:
            raise ValueError(f"servo {self.dxl_id} holds no object to pull")
        self._contact_tick -= self._closing_sign * drag_rad / self.table.rad_per_tick
        self._extra_current_ma = extra_current_ma

    def remove_object(self) -> None:
        self._contact_tick = None
        self._extra_current_ma = 0.0

    # --- motion --------------------------------------------------------------------------------------------------
    def _speed_tick_s(self) -> float:
        raw = self.get(self.table.speed_register)
        if raw == 0:  # 0 means "no limit" (P / X profile velocity) or "full speed" (MX moving speed)
            speed_rad_s = self.max_speed_rad_s
        else:
            speed_rad_s = min(self.table.rad_s_from_speed_raw(raw), self.max_speed_rad_s)
        return speed_rad_s / self.table.rad_per_tick

    def advance_to(self, now_s: float) -> None:
        """Move toward the goal at the profile velocity for the time passed since the last update."""
        if self._updated_s is None:
            self._updated_s = now_s
        dt = now_s - self._updated_s
        self._updated_s = now_s
        if self.plant_driven:
            return  # the plant moves it (`measure`)
        before = self._position_tick
        if dt > 0 and self.torque_enabled and not self.hardware_error:
            goal = float(self.get("goal_position"))
            target = goal
            if self._contact_tick is not None:
                limit = self._contact_tick
                target = min(goal, limit) if self._closing_sign > 0 else max(goal, limit)
            step = self._speed_tick_s() * dt
            remaining = target - self._position_tick
            self._position_tick = (
                target if abs(remaining) <= step else self._position_tick + math.copysign(step, remaining)
            )
        if self._contact_tick is not None:  # dragged back by a pull even when not driving
            if self._closing_sign > 0:
                self._position_tick = min(self._position_tick, self._contact_tick)
            else:
                self._position_tick = max(self._position_tick, self._contact_tick)
        self._velocity_tick_s = (self._position_tick - before) / dt if dt > 0 else 0.0
        self._refresh_present()

    def _current_ma(self) -> float:
        if not self.torque_enabled:
            return 0.0
        if self.plant_driven:
            return self._measured_current_ma
        current = DEFAULT_MOVING_CURRENT_MA if self._velocity_tick_s else DEFAULT_IDLE_CURRENT_MA
        if self._contact_tick is not None:
            goal = float(self.get("goal_position"))
            pressing_ticks = max(0.0, self._closing_sign * (goal - self._contact_tick))
            current += self._stiffness_ma_per_tick * pressing_ticks + self._extra_current_ma
        return current

    def _refresh_present(self) -> None:
        tick = round(self._position_tick)
        self._set("present_position", max(self.table.min_tick, min(self.table.max_tick, tick)))
        current_register = self.table.register("present_current")
        raw_current = self.table.raw_from_current_ma(self._current_ma())
        bits = 8 * current_register.size
        low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if current_register.signed else (0, (1 << bits) - 1)
        self._set("present_current", max(low, min(high, raw_current)))
        goal = self.get("goal_position")
        self._set("moving", int(tick != goal and self.torque_enabled))
        if self.table.has("present_velocity"):
            rpm = self._velocity_tick_s * self.table.rad_per_tick * 60.0 / (2.0 * math.pi)
            self._set("present_velocity", round(rpm / self.table.speed_unit_rpm))

    # --- instructions --------------------------------------------------------------------------------------------
    def read_memory(self, address: int, length: int) -> bytes | None:
        if address < 0 or length <= 0 or address + length > len(self.memory):
            return None
        return bytes(self.memory[address : address + length])

    def write_memory(self, address: int, data: bytes, now_s: float) -> int:
        """Write bytes; returns a status error number (0: done)."""
        if address < 0 or address + len(data) > len(self.memory):
            return ERROR_ACCESS
        self.memory[address : address + len(data)] = data
        for name, register in self.table.registers.items():
            if address <= register.address and register.end <= address + len(data):
                self.writes.append(RegisterWrite(now_s, name, self.get(name), round(self._position_tick)))
        if self.torque_enabled and self.hardware_error:  # torque stays off until the servo is rebooted
            self._set("torque_enable", 0)
        self._refresh_present()
        return 0

    def reboot(self) -> None:
        if self.table.has("hardware_error_status"):
            self._set("hardware_error_status", 0)
        self._set("torque_enable", 0)
        self._refresh_present()

    def error_byte(self, error_number: int = 0) -> int:
        return error_number | (STATUS_ALERT_BIT if self.hardware_error else 0)
