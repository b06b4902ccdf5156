"""The simulated world: NICOL's bodies, the table's objects, the person, and the fixed-step physics clock.

Time advances only in `step()`, called by the sim clock when the tick runner advances it: a run is a function of
its configuration and seed. Per step the world runs every registered controller (arms, head, hands, person),
steps the physics, then checks grasps, pulls and drops, recording each as an event.

Incidents (each reported once per occurrence, as the study log needs them):
- `off_table`: an object no one holds has left the table top: its centre is outside the table's extent, or its
  lowest point is more than `OFF_TABLE_DROP_M` below the top. Reported again only after it was back on the table.
- `knocked_over`: an object no hand holds tips past `TIP_ANGLE_RAD`, or, resting upright, is moved more than
  `KNOCK_DISTANCE_M` across the table. One disturbance is one report: the next needs the object to come to rest
  first; a tipped object, however it rolls, is watched only for leaving the table until it stands upright again.
Held objects are never incidents; neither is one released on the table (placed) while it settles, nor one the
person has taken, until it rests on the table again. A dropped object's fall and landing are the drop's incident.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
from PIL import Image
from pybullet_utils.bullet_client import BulletClient

from nicol.hardware.arrays import FloatArray
from nicol.hardware.errors import SimulationError
from nicol.hardware.interfaces import ObjectState, RobotEvent
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import HOME_ARM_RAD, SIDES, arm_base_frame, arm_joint_names
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M
from nicol.hardware.model.urdf import cached_text_file
from nicol.hardware.native_output import quiet_native_output
from nicol.hardware.sim.board import board_obj, chessboard_texture
from nicol.hardware.sim.bodies import OBJECT_GROUP, Pose, RobotBodies, matrix_to_quaternion
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.world import ObjectConfig

DROP_SPEED_M_S = 0.3  # an unheld object falling faster than this, clear of the table, has been dropped
DROP_CLEARANCE_M = 0.03
TIP_ANGLE_RAD = math.radians(30.0)  # an object leaning further than this from upright has tipped over
UPRIGHT_AGAIN_RAD = math.radians(10.0)  # a tipped object standing this straight again may tip anew
KNOCK_DISTANCE_M = 0.02  # a resting object no one holds moved this far across the table has been knocked
SETTLED_SPEED_M_S = 0.01  # an object slower than this, turning slower than SETTLED_SPIN_RAD_S, for SETTLE_S
SETTLED_SPIN_RAD_S = 0.2  # has come to rest (a rocking object is slow for a moment at each turn)
SETTLE_S = 0.25
ON_TABLE_TOLERANCE_M = 0.01  # an object whose lowest point is this close to the table top stands on it
OFF_TABLE_DROP_M = 0.02  # an object whose lowest point is this far below the table top has left the table


@dataclass
class SimObject:
    config: ObjectConfig
    body: int
    held_by: str | None = None  # "right" / "left" hand, or "person"
    was_held_by_robot: bool = False
    off_table: bool = False  # reported off the table (and not back on it since)
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # where it was after the last step (a cheap look-up)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # its quaternion (x, y, z, w) then
    push_n: tuple[float, float, float] | None = None  # a force [N, world] applied every step until cleared
    rest_xy_m: tuple[float, float] | None = None  # where it came to rest, unheld (None: held, or still moving)
    disturbed: bool = False  # a knock was reported and the object has not come to rest since
    tipped: bool = False  # reported tipped over (and not upright since)
    with_person: bool = False  # the person took it: theirs until it rests on the table again
    still_s: float = 0.0  # how long it has been still, while watched for coming to rest

    def __post_init__(self) -> None:
        self.reach_m = self.config.bounding_radius_m  # cached: the hands ask every step


Controller = Callable[[float], None]


class SimWorld:
    """pybullet on its own DIRECT client, NICOL at the table, objects and the person."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        with quiet_native_output((1,)):  # pybullet prints its argv on connect
            self.client = BulletClient(pybullet.DIRECT)
        self.client_id: int = self.client._client  # for the hot per-step calls, which skip the wrapper
        self.client.setTimeStep(config.timestep_s)
        self.client.setGravity(0.0, 0.0, -9.81)
        # At 120 Hz, 20 sweeps keep every joint within its speed cap (at 10 the eight coupled motors of an arm
        # overshoot it by up to 15 %), and 3 inner sweeps for the non-contact rows hold a gripped object (a fixed
        # constraint at the end of the arm's chain of motors) to 0.3 mm; with 1 it sags by 6 mm, with 10 x 1 by 14 mm.
        self.client.setPhysicsEngineParameter(
            numSolverIterations=config.solver_iterations,
            numNonContactInnerIterations=config.joint_iterations,
            deterministicOverlappingPairs=1,
        )
        self.time_s = 0.0
        self.step_count = 0
        self.events: list[RobotEvent] = []
        self._event_listeners: list[Callable[[RobotEvent], None]] = []
        self._pre_step: list[Controller] = []
        self._post_step: list[Controller] = []
        self._before_render: list[Callable[[], None]] = []
        self.kinematics = Kinematics()
        mounts = {side: self.kinematics.frame_pose(arm_base_frame(side)) for side in SIDES}
        self.bodies = RobotBodies(self.client, mounts)
        for side in SIDES:
            self.reset_joints(dict(zip(arm_joint_names(side), HOME_ARM_RAD[side], strict=True)))
        yaw, pitch = config.look_at_table_head_rad
        self.reset_joints({"joint_head_z": yaw, "joint_head_y": pitch})
        self.objects: dict[str, SimObject] = {}
        for item in config.objects:
            self.add_object(item)

    # --- joints and frames -------------------------------------------------------------------------------------
    def reset_joints(self, values: dict[str, float]) -> None:
        """Teleport joints (set-up only: no physics between)."""
        for name, value in values.items():
            ref = self.bodies.joint(name)
            self.client.resetJointState(ref.body, ref.index, float(value))

    def frame_pose(self, name: str) -> Pose:
        return self.bodies.frame_pose(name)

    # --- objects -------------------------------------------------------------------------------------------------
    def add_object(self, item: ObjectConfig) -> SimObject:
        if item.name in self.objects:
            raise SimulationError(f"an object named {item.name!r} is already on the table")
        body = _create_object_body(self.client, item)
        self.client.setCollisionFilterGroupMask(body, -1, OBJECT_GROUP, 0xFFFF)
        position, orientation = self.client.getBasePositionAndOrientation(body)
        sim_object = SimObject(item, body, position_m=(position[0], position[1], position[2]))
        sim_object.orientation = (orientation[0], orientation[1], orientation[2], orientation[3])
        sim_object.rest_xy_m = (position[0], position[1])
        self.objects[item.name] = sim_object
        return sim_object

    def remove_object(self, name: str) -> None:
        sim_object = self.get_object(name)
        self.client.removeBody(sim_object.body)
        del self.objects[name]

    def get_object(self, name: str) -> SimObject:
        found = self.objects.get(name)
        if found is None:
            known = ", ".join(self.objects) or "none"
            raise SimulationError(f"no object named {name!r} in the scene (objects: {known})")
        return found

    def object_pose(self, name: str) -> Pose:
        position, orientation = self.client.getBasePositionAndOrientation(self.get_object(name).body)
        rotation = np.array(self.client.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return Pose(np.array(position), rotation)

    def move_object(self, name: str, position_xy_m: tuple[float, float]) -> None:
        """Put an object upright at a table position (set-up, e.g. a snapshot's --object-at)."""
        sim_object = self.get_object(name)
        height = sim_object.config.object_height_m
        position = [position_xy_m[0], position_xy_m[1], TABLE_TOP_Z_M + height / 2.0]
        self.client.resetBasePositionAndOrientation(sim_object.body, position, [0.0, 0.0, 0.0, 1.0])
        self.client.resetBaseVelocity(sim_object.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        sim_object.position_m = (position[0], position[1], position[2])
        sim_object.orientation = (0.0, 0.0, 0.0, 1.0)
        sim_object.rest_xy_m = (position[0], position[1])  # set up anew: nothing about it is an incident
        sim_object.disturbed = sim_object.tipped = sim_object.off_table = sim_object.with_person = False

    def push_object(self, name: str, force_n: tuple[float, float, float] | None) -> None:
        """Apply a steady force [N, world axes] at the object's centre every step (None stops it): a knock, a tug."""
        self.get_object(name).push_n = force_n

    def object_state(self, name: str) -> ObjectState:
        """Where an object is, whether it stands upright on the table, and which hand holds it."""
        sim_object = self.get_object(name)
        x, y, z = sim_object.position_m
        hand = next((side for side in SIDES if side == sim_object.held_by), None)  # the person holds with no hand
        return ObjectState(
            name=name,
            position_m=(float(x), float(y), float(z)),
            upright=_tilt_rad(sim_object.orientation) < TIP_ANGLE_RAD,
            on_table=_on_table(sim_object),
            held_by=hand,
            shape=sim_object.config.shape,
            size_m=_size_m(sim_object.config),
            yaw_rad=_yaw_rad(sim_object.orientation),
        )

    def object_states(self) -> dict[str, ObjectState]:
        return {name: self.object_state(name) for name in self.objects}

    # --- stepping and events -------------------------------------------------------------------------------------
    def add_controller(self, controller: Controller, *, after_physics: bool = False) -> None:
        """A callback run every physics step with the step length [s], before (default) or after the physics."""
        (self._post_step if after_physics else self._pre_step).append(controller)

    def before_render(self, callback: Callable[[], None]) -> None:
        """A callback run before any camera renders (parts that sync their looks lazily)."""
        self._before_render.append(callback)

    def prepare_render(self) -> None:
        for callback in self._before_render:
            callback()

    def on_event(self, listener: Callable[[RobotEvent], None]) -> None:
        self._event_listeners.append(listener)

    def emit(self, kind: str, subject: str, detail: str = "") -> RobotEvent:
        event = RobotEvent(self.time_s, kind, subject, detail)
        self.events.append(event)
        for listener in self._event_listeners:
            listener(event)
        return event

    def step(self) -> None:
        """One physics step of `timestep_s`."""
        dt = self.config.timestep_s
        for controller in self._pre_step:
            controller(dt)
        for sim_object in self.objects.values():
            if sim_object.push_n is not None:
                pybullet.applyExternalForce(
                    sim_object.body,
                    -1,
                    sim_object.push_n,
                    sim_object.position_m,
                    pybullet.WORLD_FRAME,
                    physicsClientId=self.client_id,
                )
        pybullet.stepSimulation(physicsClientId=self.client_id)
        self.step_count += 1
        self.time_s = self.step_count * dt
        for sim_object in self.objects.values():
            sim_object.position_m, sim_object.orientation = pybullet.getBasePositionAndOrientation(
                sim_object.body, physicsClientId=self.client_id
            )
        for controller in self._post_step:
            controller(dt)
        self._check_drops()
        self._check_incidents()

    def step_until(self, time_s: float) -> None:
        """Step until the physics clock reaches `time_s` (to the nearest step)."""
        dt = self.config.timestep_s
        while self.time_s + 0.5 * dt < time_s:
            self.step()

    def _check_drops(self) -> None:
        for name, sim_object in self.objects.items():
            if sim_object.held_by is not None:
                continue
            position = sim_object.position_m
            if sim_object.was_held_by_robot:
                velocity, _ = pybullet.getBaseVelocity(sim_object.body, physicsClientId=self.client_id)
                clearance = position[2] - sim_object.config.object_height_m / 2.0 - TABLE_TOP_Z_M
                if velocity[2] < -DROP_SPEED_M_S and clearance > DROP_CLEARANCE_M:
                    sim_object.was_held_by_robot = False
                    sim_object.disturbed = True  # one incident: how it lands is part of the drop
                    self.emit("dropped", name, f"falling at {-velocity[2]:.2f} m/s, {clearance:.2f} m above the table")

    def _check_incidents(self) -> None:
        for name, sim_object in self.objects.items():
            if sim_object.held_by is not None:
                sim_object.rest_xy_m = None  # it will rest somewhere else once let go
                sim_object.disturbed = False
                sim_object.still_s = 0.0
                sim_object.with_person = sim_object.held_by == "person"
                continue
            if sim_object.with_person:
                if self._at_rest(sim_object) and _on_table(sim_object):
                    sim_object.with_person = False  # put back on the table: watched again from where it rests
                    sim_object.rest_xy_m = sim_object.position_m[:2]
                    sim_object.tipped = _tilt_rad(sim_object.orientation) >= TIP_ANGLE_RAD
                continue
            self._check_off_table(name, sim_object)
            if not sim_object.off_table:
                self._check_knocked(name, sim_object)

    def _check_off_table(self, name: str, sim_object: SimObject) -> None:
        x, y, _ = sim_object.position_m
        outside = not _over_table(x, y)
        below = _lowest_z_m(sim_object) < TABLE_TOP_Z_M - OFF_TABLE_DROP_M
        if (outside or below) and not sim_object.off_table:
            sim_object.off_table = True
            sim_object.rest_xy_m = None
            where = "beyond the table's edge" if outside else "below the table top"
            self.emit("off_table", name, f"{where}, at x {x:.2f} y {y:.2f} z {sim_object.position_m[2]:.2f} m")
        elif sim_object.off_table and _on_table(sim_object):
            sim_object.off_table = False  # back on the table (put there): it may fall again

    def _check_knocked(self, name: str, sim_object: SimObject) -> None:
        tilt_rad = _tilt_rad(sim_object.orientation)
        if sim_object.tipped:
            # Lying knocked over, it is one incident however it rolls, until it stands upright again.
            sim_object.tipped = tilt_rad > UPRIGHT_AGAIN_RAD
            return
        if tilt_rad >= TIP_ANGLE_RAD:
            sim_object.tipped = True
            sim_object.rest_xy_m = None
            if not sim_object.disturbed:
                sim_object.disturbed = True
                self.emit("knocked_over", name, f"tipped over ({math.degrees(tilt_rad):.0f} deg from upright)")
            return
        rest = sim_object.rest_xy_m
        if rest is None:
            if self._at_rest(sim_object):
                sim_object.rest_xy_m = sim_object.position_m[:2]
                sim_object.disturbed = False
            return
        moved_m = math.dist(rest, sim_object.position_m[:2])
        if moved_m > KNOCK_DISTANCE_M:
            sim_object.rest_xy_m = None
            if not sim_object.disturbed:
                sim_object.disturbed = True
                leaning = f", leaning {math.degrees(tilt_rad):.0f} deg" if tilt_rad > UPRIGHT_AGAIN_RAD else ""
                self.emit("knocked_over", name, f"moved {moved_m * 1000:.0f} mm while no hand held it{leaning}")

    def _at_rest(self, sim_object: SimObject) -> bool:
        """Whether the object has been still for `SETTLE_S` (called every step while it is watched for it)."""
        linear, angular = pybullet.getBaseVelocity(sim_object.body, physicsClientId=self.client_id)
        still = math.hypot(*linear) < SETTLED_SPEED_M_S and math.hypot(*angular) < SETTLED_SPIN_RAD_S
        sim_object.still_s = sim_object.still_s + self.config.timestep_s if still else 0.0
        if sim_object.still_s + 1e-9 < SETTLE_S:
            return False
        sim_object.still_s = 0.0
        return True

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()

    # --- grasp bookkeeping (used by the hands and the person) ---------------------------------------------------
    def attach(self, holder_body: int, holder_link: int, object_name: str, max_force_n: float) -> int:
        """Hold an object rigidly where it is relative to the holder link (the attach rule)."""
        sim_object = self.get_object(object_name)
        if holder_link >= 0:
            state = self.client.getLinkState(holder_body, holder_link, computeForwardKinematics=True)
            holder_position, holder_orientation = state[0], state[1]  # centre-of-mass frame, as constraints use
        else:
            holder_position, holder_orientation = self.client.getBasePositionAndOrientation(holder_body)
        object_position, object_orientation = self.client.getBasePositionAndOrientation(sim_object.body)
        inverse_position, inverse_orientation = self.client.invertTransform(holder_position, holder_orientation)
        relative_position, relative_orientation = self.client.multiplyTransforms(
            inverse_position, inverse_orientation, object_position, object_orientation
        )
        constraint = self.client.createConstraint(
            holder_body,
            holder_link,
            sim_object.body,
            -1,
            pybullet.JOINT_FIXED,
            [0.0, 0.0, 0.0],
            relative_position,
            [0.0, 0.0, 0.0],
            parentFrameOrientation=relative_orientation,
        )
        self.client.changeConstraint(constraint, maxForce=max_force_n)
        return int(constraint)

    def constraint_force_n(self, constraint: int) -> float:
        forces = self.client.getConstraintState(constraint)
        return float(math.sqrt(forces[0] ** 2 + forces[1] ** 2 + forces[2] ** 2))


def _create_board_body(
    client: BulletClient, item: ObjectConfig, position: list[float], orientation: list[float]
) -> int:
    """A calibration board: a box to physics, a mesh with the chessboard's texture on its top to the cameras."""
    assert item.size_m is not None
    collision = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[edge / 2.0 for edge in item.size_m])
    mesh = cached_text_file(board_obj(item.size_m), "board.obj")
    visual = client.createVisualShape(pybullet.GEOM_MESH, fileName=str(mesh), rgbaColor=[1.0, 1.0, 1.0, 1.0])
    body = int(client.createMultiBody(item.mass_kg, collision, visual, position, orientation))
    if body >= 0:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "board.png"
            Image.fromarray(chessboard_texture(item)).save(path)
            texture = int(client.loadTexture(str(path)))
        client.changeVisualShape(body, -1, textureUniqueId=texture)
    return body


def _create_object_body(client: BulletClient, item: ObjectConfig) -> int:
    x, y = item.position_xy_m
    height = item.object_height_m
    position = [x, y, TABLE_TOP_Z_M + height / 2.0 + 1e-4]
    orientation = matrix_to_quaternion(_yaw_matrix(item.yaw_rad))
    bottom = [*item.bottom_colour_rgb, 1.0]
    top = [*item.top_colour_rgb, 1.0]
    if item.chessboard is not None:
        body = _create_board_body(client, item, position, orientation)
    elif item.shape == "box":
        assert item.size_m is not None
        half = [edge / 2.0 for edge in item.size_m]
        collision = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        visual = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=bottom)
        body = client.createMultiBody(item.mass_kg, collision, visual, position, orientation)
    else:
        # One collision cylinder; two visual halves in one body, coloured apart, so the top and bottom show
        # different colours to the cameras (what the paper's colour detector finds).
        assert item.radius_m is not None
        quarter = height / 4.0
        collision = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=item.radius_m, height=height)
        visual = client.createVisualShapeArray(
            [pybullet.GEOM_CYLINDER, pybullet.GEOM_CYLINDER],
            radii=[item.radius_m, item.radius_m],
            lengths=[height / 2.0, height / 2.0],
            visualFramePositions=[[0.0, 0.0, -quarter], [0.0, 0.0, quarter]],
        )
        body = client.createMultiBody(item.mass_kg, collision, visual, position, orientation)
        if body >= 0:
            client.changeVisualShape(body, -1, shapeIndex=0, rgbaColor=bottom)
            client.changeVisualShape(body, -1, shapeIndex=1, rgbaColor=top)
    if body < 0:
        raise SimulationError(f"pybullet could not create object {item.name!r}")
    client.changeDynamics(body, -1, lateralFriction=item.friction)
    return int(body)


def _tilt_rad(orientation: tuple[float, float, float, float]) -> float:
    """The angle between an object's own z axis and the world's (0 upright, pi/2 lying on its side)."""
    x, y, _, _ = orientation
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


def _size_m(item: ObjectConfig) -> tuple[float, float, float]:
    """A cylinder's diameter, diameter and height, or a box's edges [m]."""
    if item.shape == "box":
        assert item.size_m is not None
        return item.size_m
    assert item.radius_m is not None
    return (2.0 * item.radius_m, 2.0 * item.radius_m, item.object_height_m)


def _yaw_rad(orientation: tuple[float, float, float, float]) -> float:
    """The turn of the object's own x axis about the vertical."""
    x, y, z, w = orientation
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _lowest_z_m(sim_object: SimObject) -> float:
    """The height of the object's lowest point [m], from its shape, centre and orientation."""
    x, y, z, w = sim_object.orientation
    # The world-z row of the object's rotation matrix: how much each of its own axes points up.
    up = (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))
    item = sim_object.config
    if item.shape == "box":
        assert item.size_m is not None
        reach_down = sum(0.5 * edge * abs(component) for edge, component in zip(item.size_m, up, strict=True))
    else:
        assert item.radius_m is not None
        axis_up = min(1.0, abs(up[2]))
        reach_down = 0.5 * item.object_height_m * axis_up + item.radius_m * math.sqrt(1.0 - axis_up * axis_up)
    return float(sim_object.position_m[2]) - reach_down


def _on_table(sim_object: SimObject) -> bool:
    """Whether the object rests on the table top: its lowest point at the top, its centre over the table."""
    x, y, _ = sim_object.position_m
    return _over_table(x, y) and abs(_lowest_z_m(sim_object) - TABLE_TOP_Z_M) <= ON_TABLE_TOLERANCE_M


def _over_table(x_m: float, y_m: float) -> bool:
    return TABLE_X_RANGE_M[0] <= x_m <= TABLE_X_RANGE_M[1] and TABLE_Y_RANGE_M[0] <= y_m <= TABLE_Y_RANGE_M[1]


def _yaw_matrix(yaw_rad: float) -> FloatArray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
