"""DYNAMIXEL control tables as data, one per motor model, with the conversions between raw units and SI.

Register addresses and raw units (pulses, 0.01 rpm, mA steps) stay in `hardware/real` and the emulators that
mirror it; everything above speaks radians, rad/s and mA. Sources:
- DYNAMIXEL-P (PH54-200-S500-R, PH54-100-S500-R, PH42-020-S300-R): https://emanual.robotis.com/docs/en/dxl/p/
- MX-64 (Protocol 2.0 firmware): https://emanual.robotis.com/docs/en/dxl/mx/mx-64-2/
- RH8D actuators (MX-style low addresses served over Protocol 2.0): Seed Robotics RH8D user manual.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from nicol.config.errors import ConfigError

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)

# Bits of the Hardware Error Status register (DYNAMIXEL-P / X / MX 2.0).
HARDWARE_ERROR_BITS: Mapping[int, str] = MappingProxyType(
    {
        0x01: "input voltage error",
        0x04: "overheating",
        0x08: "motor encoder error",
        0x10: "electrical shock",
        0x20: "overload",
    }
)
# Protocol 2.0 status packet error byte: bit 7 is the alert flag, the low 7 bits an error number.
STATUS_ALERT_BIT = 0x80
STATUS_ERRORS: Mapping[int, str] = MappingProxyType(
    {
        1: "result fail",
        2: "instruction error",
        3: "CRC error",
        4: "data range error",
        5: "data length error",
        6: "data limit error",
        7: "access error",
    }
)


def describe_hardware_error(status: int) -> str:
    """`0x24` -> `overheating, overload`: the words for each bit set."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if status & bit]
    unknown = status & ~sum(HARDWARE_ERROR_BITS)
    if unknown:
        names.append(f"unknown bits 0x{unknown:02X}")
    return ", ".join(names) or "no hardware error"


@dataclass(frozen=True)
class Register:
    """One control-table entry: where it is, how wide, and whether it holds a two's-complement number."""

    address: int
    size: int  # bytes: 1, 2 or 4
    signed: bool = False

    def __post_init__(self) -> None:
        if self.size not in (1, 2, 4):
            raise ValueError(f"a register is 1, 2 or 4 bytes wide, got {self.size}")

    @property
    def end(self) -> int:
        return self.address + self.size

    def encode(self, value: int) -> bytes:
        """Little-endian bytes for a raw value (range-checked, so a bug cannot wrap a goal around)."""
        bits = 8 * self.size
        low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.signed else (0, (1 << bits) - 1)
        if not low <= value <= high:
            raise ValueError(f"{value} does not fit a {self.size}-byte {'signed' if self.signed else 'unsigned'} field")
        return int(value).to_bytes(self.size, "little", signed=self.signed)

    def decode(self, data: bytes | bytearray) -> int:
        return int.from_bytes(bytes(data[: self.size]), "little", signed=self.signed)


@dataclass(frozen=True)
class ControlTable:
    """One motor model: its registers and raw units.

    Position: `pulses_per_rev` pulses per turn, `zero_tick` at 0 rad, valid `min_tick..max_tick`. Speed: the
    register named by `speed_register` in `speed_unit_rpm` per step (0.01 rpm on DYNAMIXEL-P); where
    `zero_speed_is_max` a 0 means "as fast as possible", so the driver never writes it. Current: raw steps of
    `current_unit_ma`, offset by `current_zero_raw`.
    """

    model: str
    model_number: int | None  # what a ping answers; None where the maker does not publish it (not checked)
    pulses_per_rev: int
    zero_tick: int
    min_tick: int
    max_tick: int
    speed_unit_rpm: float
    current_unit_ma: float
    registers: Mapping[str, Register]
    speed_register: str = "profile_velocity"
    position_mode: int | None = 3  # Operating Mode value for position control; None: the model has no such register
    current_zero_raw: int = 0
    zero_speed_is_max: bool = False
    max_speed_raw: int = 32767
    manual: str = ""
    eeprom_defaults: Mapping[str, int] = field(default_factory=dict)

    def register(self, name: str) -> Register:
        try:
            return self.registers[name]
        except KeyError:
            raise ConfigError(f"{self.model} has no {name.replace('_', ' ')} register") from None

    def has(self, name: str) -> bool:
        return name in self.registers

    @property
    def size_bytes(self) -> int:
        """Bytes of memory the emulator needs for this table."""
        return max(register.end for register in self.registers.values())

    # --- position ----------------------------------------------------------------------------------------------
    @property
    def rad_per_tick(self) -> float:
        return 2.0 * math.pi / self.pulses_per_rev

    def ticks_from_rad(self, motor_rad: float) -> int:
        """The goal tick for a motor angle, clipped into the model's range."""
        tick = self.zero_tick + round(motor_rad / self.rad_per_tick)
        return max(self.min_tick, min(self.max_tick, tick))

    def rad_from_ticks(self, tick: int) -> float:
        return (tick - self.zero_tick) * self.rad_per_tick

    # --- speed ---------------------------------------------------------------------------------------------------
    def speed_raw_from_rad_s(self, speed_rad_s: float) -> int:
        """The speed register value that never exceeds `speed_rad_s` (rounded down), and never 0 where 0 means max."""
        if speed_rad_s <= 0 or not math.isfinite(speed_rad_s):
            raise ValueError(f"speed must be a positive number of rad/s, got {speed_rad_s}")
        raw = math.floor(speed_rad_s * RPM_PER_RAD_S / self.speed_unit_rpm + 1e-9)
        return max(1, min(self.max_speed_raw, raw))

    def rad_s_from_speed_raw(self, raw: int) -> float:
        return raw * self.speed_unit_rpm / RPM_PER_RAD_S

    # --- current -------------------------------------------------------------------------------------------------
    def current_ma_from_raw(self, raw: int) -> float:
        return (raw - self.current_zero_raw) * self.current_unit_ma

    def raw_from_current_ma(self, current_ma: float) -> int:
        return self.current_zero_raw + round(current_ma / self.current_unit_ma)

    # --- the state read every tick -------------------------------------------------------------------------------
    @property
    def state_span(self) -> tuple[int, int]:
        """(start address, length) of one sync read that covers present position and present current."""
        wanted = [self.register(name) for name in ("present_position", "present_current")]
        start = min(register.address for register in wanted)
        return start, max(register.end for register in wanted) - start


def _dynamixel_p(model: str, model_number: int, half_range_ticks: int) -> ControlTable:
    registers = {
        "model_number": Register(0, 2),
        "firmware_version": Register(6, 1),
        "id": Register(7, 1),
        "baud_rate": Register(8, 1),
        "operating_mode": Register(11, 1),
        "current_limit": Register(38, 2),
        "velocity_limit": Register(44, 4),
        "max_position_limit": Register(48, 4, signed=True),
        "min_position_limit": Register(52, 4, signed=True),
        "torque_enable": Register(512, 1),
        "hardware_error_status": Register(518, 1),
        "profile_acceleration": Register(556, 4),
        "profile_velocity": Register(560, 4),
        "goal_position": Register(564, 4, signed=True),
        "moving": Register(570, 1),
        "present_current": Register(574, 2, signed=True),
        "present_velocity": Register(576, 4, signed=True),
        "present_position": Register(580, 4, signed=True),
        "present_input_voltage": Register(592, 2),
        "present_temperature": Register(594, 1),
    }
    return ControlTable(
        model=model,
        model_number=model_number,
        pulses_per_rev=2 * half_range_ticks,
        zero_tick=0,
        min_tick=-half_range_ticks,
        max_tick=half_range_ticks,
        speed_unit_rpm=0.01,
        current_unit_ma=1.0,
        registers=MappingProxyType(registers),
        manual="https://emanual.robotis.com/docs/en/dxl/p/",
        eeprom_defaults=MappingProxyType({"operating_mode": 3, "baud_rate": 3}),  # 3: 1 Mbps
    )


PH54_200_S500_R = _dynamixel_p("PH54-200-S500-R", 2020, 501_923)
PH54_100_S500_R = _dynamixel_p("PH54-100-S500-R", 2010, 501_923)
PH42_020_S300_R = _dynamixel_p("PH42-020-S300-R", 2000, 303_750)

MX_64_2 = ControlTable(
    model="MX-64-2.0",
    model_number=311,
    pulses_per_rev=4096,
    zero_tick=2048,
    min_tick=0,
    max_tick=4095,
    speed_unit_rpm=0.229,
    current_unit_ma=3.36,
    registers=MappingProxyType(
        {
            "model_number": Register(0, 2),
            "firmware_version": Register(6, 1),
            "id": Register(7, 1),
            "baud_rate": Register(8, 1),
            "operating_mode": Register(11, 1),
            "torque_enable": Register(64, 1),
            "hardware_error_status": Register(70, 1),
            "profile_acceleration": Register(108, 4),
            "profile_velocity": Register(112, 4),
            "goal_position": Register(116, 4, signed=True),
            "moving": Register(122, 1),
            "present_current": Register(126, 2, signed=True),
            "present_velocity": Register(128, 4, signed=True),
            "present_position": Register(132, 4, signed=True),
            "present_input_voltage": Register(144, 2),
            "present_temperature": Register(146, 1),
        }
    ),
    manual="https://emanual.robotis.com/docs/en/dxl/mx/mx-64-2/",
    eeprom_defaults=MappingProxyType({"operating_mode": 3, "baud_rate": 3}),
)

# The RH8D's actuators keep the MX (Protocol 1.0) layout; speed is MX "moving speed", 0.114 rpm per step, where 0
# means full speed; current follows the MX-64 convention, 4.5 mA per step around 2048.
RH8D_ACTUATOR = ControlTable(
    model="RH8D-actuator",
    model_number=None,
    pulses_per_rev=4096,
    zero_tick=2048,
    min_tick=0,
    max_tick=4095,
    speed_unit_rpm=0.114,
    current_unit_ma=4.5,
    current_zero_raw=2048,
    registers=MappingProxyType(
        {
            "model_number": Register(0, 2),
            "firmware_version": Register(2, 1),
            "id": Register(3, 1),
            "baud_rate": Register(4, 1),
            "torque_enable": Register(24, 1),
            "goal_position": Register(30, 2),
            "target_speed": Register(32, 2),
            "torque_limit": Register(34, 2),
            "present_position": Register(36, 2),
            "present_speed": Register(38, 2),
            "present_temperature": Register(43, 1),
            "moving": Register(46, 1),
            "present_current": Register(68, 2),
        }
    ),
    speed_register="target_speed",
    position_mode=None,
    zero_speed_is_max=True,
    max_speed_raw=1023,
    manual="Seed Robotics RH8D user manual (actuator control table)",
    eeprom_defaults=MappingProxyType({"baud_rate": 1}),  # 1: 1 Mbps in the MX numbering
)

CONTROL_TABLES: Mapping[str, ControlTable] = MappingProxyType(
    {table.model: table for table in (PH54_200_S500_R, PH54_100_S500_R, PH42_020_S300_R, MX_64_2, RH8D_ACTUATOR)}
)
MODEL_NAMES: tuple[str, ...] = tuple(CONTROL_TABLES)


def control_table(model: str) -> ControlTable:
    """The table of a model by name; unknown names list the known ones."""
    try:
        return CONTROL_TABLES[model]
    except KeyError:
        raise ConfigError(f"unknown motor model {model!r}; known models: {', '.join(MODEL_NAMES)}") from None


def model_by_number(model_number: int) -> ControlTable | None:
    """The table whose ping answer is `model_number`, if one is known."""
    for table in CONTROL_TABLES.values():
        if table.model_number == model_number:
            return table
    return None
