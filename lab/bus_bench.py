"""`nicol-app bench bus`: the control loop on the emulated buses (period, bytes on the wire), and with `--fault`
what a fault costs: how soon it is an incident naming the part and stops the part, and the wall time of the ticks
after it."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from nicol.config.errors import ConfigError
from nicol.hardware.commands import CommandHandle, CommandStatus
from nicol.hardware.emulated.robot import EmulatedNicol, EmulatedRobot, build_emulated_robot
from nicol.hardware.interfaces import RobotEvent
from nicol.hardware.model.parts import HOME_ARM_RAD, SIDES
from nicol.hardware.real.config import JointConfig, default_robot_config
from nicol.hardware.real.dynamixel_bus import DEFAULT_BAUD_RATE
from nicol.hardware.real.servo_bus import JointServo, ServoBus

_console = Console(highlight=False, emoji=False)

BITS_PER_BYTE_8N1 = 10  # start bit, 8 data bits, stop bit
BENCH_SPEED_CAP_RAD_S = 0.6  # every servo's speed register in the bus bench (it times the bytes, not the motion)


@dataclass(frozen=True)
class BusBenchResult:
    """One control cycle (sync write of goals + sync read of state on every bus), measured on the emulators."""

    servos: int
    buses: int
    cycles: int
    median_period_s: float
    p95_period_s: float
    bytes_per_cycle: float  # both directions, all buses
    busiest_bus_bytes_per_cycle: float
    busiest_bus: str

    def wire_time_s(self, baud_rate: int = DEFAULT_BAUD_RATE) -> float:
        """Time the busiest bus's bytes take on the wire at `baud_rate` (8N1), the buses running side by side."""
        return self.busiest_bus_bytes_per_cycle * BITS_PER_BYTE_8N1 / baud_rate


def measure_bus_cycle(cycles: int, seed: int = 0) -> BusBenchResult:
    """Both arms and both hands (26 servos on 4 buses) streamed goals and read back, on the byte-level emulators."""
    config = default_robot_config()
    nicol = EmulatedNicol(config).start()
    try:
        wired = nicol.config
        joints: dict[str, list[JointConfig]] = {}
        for side in SIDES:
            for joint in [*wired.arms[side].joints, *wired.hands[side].dofs]:
                joints.setdefault(joint.bus, []).append(joint)
        buses = [
            ServoBus(name, wired.buses[name], [JointServo(joint) for joint in group]) for name, group in joints.items()
        ]
        caps = {joint.name: BENCH_SPEED_CAP_RAD_S for group in joints.values() for joint in group}
        for bus in buses:
            bus.connect(caps)
        rng = np.random.default_rng(seed)
        periods: list[float] = []
        per_bus_bytes = {bus.name: 0 for bus in buses}
        start_bytes = {bus.name: bus.bus.bytes_written + bus.bus.bytes_read for bus in buses}
        for _ in range(cycles):
            for bus in buses:
                for servo in bus.servos:
                    servo.goal_rad = servo.position_rad + float(rng.uniform(-0.01, 0.01))
            started = time.perf_counter()
            for bus in buses:
                bus.write_goals()
                bus.read_state()
            periods.append(time.perf_counter() - started)
            nicol.time.advance(0.01)
        for bus in buses:
            per_bus_bytes[bus.name] = bus.bus.bytes_written + bus.bus.bytes_read - start_bytes[bus.name]
            bus.disconnect()
    finally:
        nicol.stop()
    busiest = max(per_bus_bytes, key=lambda name: per_bus_bytes[name])
    return BusBenchResult(
        servos=sum(len(bus.servos) for bus in buses),
        buses=len(buses),
        cycles=cycles,
        median_period_s=float(np.median(periods)),
        p95_period_s=float(np.percentile(periods, 95)),
        bytes_per_cycle=sum(per_bus_bytes.values()) / cycles,
        busiest_bus_bytes_per_cycle=per_bus_bytes[busiest] / cycles,
        busiest_bus=busiest,
    )


def measure_robot_tick(ticks: int, period_s: float = 0.02) -> tuple[float, float]:
    """The whole robot's control tick (5 buses, part updates, fence FK) with both arms moving: median, p95 [s]."""
    with build_emulated_robot() as robot:
        times: list[float] = []
        swing = 0
        while len(times) < ticks:
            moves = [
                robot.arms[side].move_to(np.array(HOME_ARM_RAD[side]) + (0.3 if swing % 2 else 0.0)) for side in SIDES
            ]
            swing += 1
            while len(times) < ticks:  # at least one tick per swing, so a refused move cannot stall the loop
                started = time.perf_counter()
                robot.clock.advance(period_s)
                times.append(time.perf_counter() - started)
                if all(move.done for move in moves):
                    break
    return float(np.median(times)), float(np.percentile(times, 95))


FAULT_BENCH_REACH_RAD = (1.2, 0.3, -0.2, 0.5, 0.2, 0.1, 0.1, -0.1)
FAULT_AT_S = 0.2


def _silent(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint2").silent = True


def _late(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint4").reply_delay_s = 0.3  # three times the emulated reply timeout


def _slow(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint5").reply_delay_s = 0.05  # within the reply timeout, over the control period


def _corrupt(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint3").corrupt_crc = True


def _finger_overload(robot: EmulatedRobot) -> None:
    robot.nicol.servo("index", "right").overload()


def _overload(robot: EmulatedRobot) -> None:
    robot.nicol.servo("r_joint5").overload()


def _head_unplugged(robot: EmulatedRobot) -> None:
    robot.nicol.buses["head"].unplug()


def _head_silent(robot: EmulatedRobot) -> None:
    robot.nicol.servo("joint_head_y").silent = True


def _face_unplugged(robot: EmulatedRobot) -> None:
    robot.nicol.face_board.unplug()


def _face_silent(robot: EmulatedRobot) -> None:
    robot.nicol.face_board.go_silent()


def _face_garbage(robot: EmulatedRobot) -> None:
    robot.nicol.face_board.reply_garbage()


BENCH_FAULTS: dict[str, Callable[[EmulatedRobot], None]] = {
    "silent": _silent,
    "late": _late,
    "slow": _slow,
    "corrupt": _corrupt,
    "overload": _overload,
    "finger-overload": _finger_overload,
    "head-unplugged": _head_unplugged,
    "head-silent": _head_silent,
    "face-unplugged": _face_unplugged,
    "face-silent": _face_silent,
    "face-garbage": _face_garbage,
}


@dataclass(frozen=True)
class FaultBenchResult:
    """One fault switched on mid-move: when the command it breaks ended, and the wall time the ticks took."""

    fault: str
    robot_s: float
    wall_s: float
    healthy_wall_s: float  # the same ticks without the fault
    detected_after_s: float | None  # robot time from the fault to the failed command; None: it never failed
    reason: str
    incident_after_s: float | None = None  # robot time from the fault to the part_fault incident; None: none came
    incident_subject: str = ""  # the part the incident names


def measure_fault(fault: str, robot_s: float = 4.0, period_s: float = 0.02) -> FaultBenchResult:
    """The right arm reaching and the right hand closing on the emulators; `fault` at 0.2 s; `robot_s` of ticks."""
    if fault not in BENCH_FAULTS:
        raise ConfigError(f"unknown fault {fault!r}; choose one of {', '.join(BENCH_FAULTS)}", field="--fault")
    healthy = _run_with_fault(None, robot_s, period_s)
    run = _run_with_fault(BENCH_FAULTS[fault], robot_s, period_s)
    incident = run.incident
    return FaultBenchResult(
        fault,
        robot_s,
        run.wall_s,
        healthy.wall_s,
        None if run.failed_at_s is None else run.failed_at_s - FAULT_AT_S,
        run.reason,
        None if incident is None else incident.time_s - FAULT_AT_S,
        "" if incident is None else incident.subject,
    )


@dataclass(frozen=True)
class _FaultRun:
    wall_s: float  # of the ticks
    failed_at_s: float | None  # robot time the first command failed
    reason: str  # why it failed
    incident: RobotEvent | None  # the first part_fault


def _run_with_fault(fault: Callable[[EmulatedRobot], None] | None, robot_s: float, period_s: float) -> _FaultRun:
    """The right arm reaching, the right hand closing and the head turning; `fault` switched on at `FAULT_AT_S`."""
    with build_emulated_robot() as robot:
        incidents: list[RobotEvent] = []
        robot.subscribe(lambda event: incidents.append(event) if event.kind == "part_fault" else None)
        handles: list[CommandHandle[object]] = [
            robot.arms["right"].move_to(FAULT_BENCH_REACH_RAD),  # type: ignore[list-item]
            robot.hands["right"].close(),  # type: ignore[list-item]
            robot.head.move_to(0.3, 0.6),  # type: ignore[list-item]
        ]
        started = time.perf_counter()
        failed_at_s: float | None = None
        for tick in range(round(robot_s / period_s)):
            if fault is not None and tick == round(FAULT_AT_S / period_s):
                fault(robot)
            robot.clock.advance(period_s)
            if failed_at_s is None and any(handle.status is CommandStatus.FAILED for handle in handles):
                failed_at_s = robot.clock.now_s()
        wall_s = time.perf_counter() - started
        reason = next((handle.reason for handle in handles if handle.status is CommandStatus.FAILED), "")
    return _FaultRun(wall_s, failed_at_s, reason, incidents[0] if incidents else None)


def bench_bus(
    cycles: Annotated[int, typer.Option("--cycles", help="control cycles to time")] = 1000,
    fault: Annotated[
        str | None, typer.Option("--fault", help=f"time a fault instead: {', '.join(BENCH_FAULTS)}")
    ] = None,
) -> None:
    """Control-loop period for both arms + hands on the emulated buses, and the bytes a cycle puts on the wire."""
    if cycles < 1:
        raise ConfigError(f"must be at least 1, got {cycles}", field="--cycles")
    if fault is not None:
        _print_fault(measure_fault(fault))
        return
    result = measure_bus_cycle(cycles)
    tick_median_s, tick_p95_s = measure_robot_tick(cycles)
    wire_s = result.wire_time_s()
    table = Table(title=f"nicol-app bench bus ({result.servos} servos on {result.buses} buses, {cycles} cycles)")
    table.add_column("measure")
    table.add_column("result", justify="right")
    table.add_row("cycle period on the emulators, median", f"{result.median_period_s * 1000:.2f} ms")
    table.add_row("cycle period on the emulators, 95th percentile", f"{result.p95_period_s * 1000:.2f} ms")
    table.add_row("bytes per cycle, all buses (both directions)", f"{result.bytes_per_cycle:.0f} B")
    table.add_row(f"bytes per cycle, busiest bus ({result.busiest_bus})", f"{result.busiest_bus_bytes_per_cycle:.0f} B")
    table.add_row("busiest bus on the wire at 1 Mbit/s (8N1)", f"{wire_s * 1000:.2f} ms")
    table.add_row("cycle rate 1 Mbit/s allows (wire time only)", f"{1.0 / wire_s:.0f} Hz")
    table.add_row("whole-robot control tick (5 buses, safety, parts), median", f"{tick_median_s * 1000:.2f} ms")
    table.add_row("whole-robot control tick, 95th percentile", f"{tick_p95_s * 1000:.2f} ms")
    _console.print(table)


def _print_fault(result: FaultBenchResult) -> None:
    table = Table(title=f"nicol-app bench bus --fault {result.fault} (switched on at {FAULT_AT_S:g} s, mid-move)")
    table.add_column("measure")
    table.add_column("result", justify="right")
    incident = "none" if result.incident_after_s is None else f"{result.incident_after_s:.2f} s"
    subject = f" ({result.incident_subject})" if result.incident_subject else ""
    table.add_row(f"robot time from the fault to the part_fault incident{subject}", incident)
    detected = "never" if result.detected_after_s is None else f"{result.detected_after_s:.2f} s"
    table.add_row("robot time from the fault to the failed command", detected)
    table.add_row(f"wall time of {result.robot_s:g} s of robot time, with the fault", f"{result.wall_s:.2f} s")
    table.add_row(f"wall time of {result.robot_s:g} s of robot time, no fault", f"{result.healthy_wall_s:.2f} s")
    _console.print(table)
    if result.reason:
        _console.print(f"the command failed with: {result.reason}", soft_wrap=True)
