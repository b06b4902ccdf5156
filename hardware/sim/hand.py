"""The simulated RH8D: kinematic fingers that close until they touch, and the attach rule that holds an object.

A DoF value v in [-pi, pi] bends its finger by (v + pi) / 2 in total, spread evenly over its phalanges (the thumb's
abduction joint takes (v + pi) / 4, so -pi..pi spans its 0..pi/2). Every DoF moves at the speed cap. Closing stops
each finger where it touches something: a touching index or middle stops its DoF, ring or little stops the shared
ring+little DoF, the thumb stops both thumb DoF.

The attach rule (when the hand holds an object, and how it lets go):
- Held: when a closing hand's fingers have all stopped (at contact or fully closed), the thumb and at least
  `GraspConfig.min_touching_fingers` of the four fingers (index, middle, ring, little) touch the same object (a
  contact within `TOUCH_DISTANCE_M`: a finger that stopped on it during the close and is still that near when the
  last finger stops; pybullet's contact list may stop listing a resting finger's contact). The object is then
  fixed to the palm where it is, by a constraint whose force is capped at `GraspConfig.hold_force_n`: that is the
  grip. It moves with the hand; the arm's motors carry its weight. While held, the fingers stop colliding with it
  (they are kinematic, a step behind the palm, and would squeeze it out of the grip) and every finger stays where
  the grip formed.
- Pulled: a force on the held object beyond its weight and above `pull_detect_force_n`, for `PULL_STEPS` steps,
  sets `pulled` (a person has taken hold); the hand still holds until it opens.
- Slipped: pulled harder than the grip, the capped constraint yields and the object leaves where it was gripped;
  past `SLIP_DISTANCE_M` the hold ends ("slipped") and the object falls (the world reports "dropped").
- Released: `open()` ends the hold at once ("released"); the fingers then open at the speed cap.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.hand import RH8DHand
from nicol.hardware.model.parts import HAND_DOF_NAMES, HAND_OPEN_RAD, Side, hand_dof_joints, side_prefix
from nicol.hardware.safety import ClipReport, GuardedTargets
from nicol.hardware.sim.bodies import Transform
from nicol.hardware.sim.config import GraspConfig
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.workspace import EStop

SLIP_DISTANCE_M = 0.02  # a held object dragged this far from where it was gripped has slipped out
TOUCH_DISTANCE_M = 0.001  # a finger this close to an object touches it (pybullet also reports nearer misses)
PULL_STEPS = 3
HAND_REACH_M = 0.17  # no part of the hand is farther than this from the palm frame (the thumb, open or closed)
FINGERS = ("thumb", "index", "middle", "ring", "little")
_FINGER_OF_LINK = {"T": "thumb", "I": "index", "M": "middle", "R": "ring", "L": "little"}
DOF_OF_FINGER = {"thumb": (0, 1), "index": (2,), "middle": (3,), "ring": (4,), "little": (4,)}


class SimHand(RH8DHand):
    def __init__(
        self,
        world: SimWorld,
        side: Side,
        speed_cap_rad_s: float,
        grasp: GraspConfig,
        *,
        estop: EStop | None = None,
        on_clip: ClipReport | None = None,
    ) -> None:
        super().__init__(side, speed_cap_rad_s, on_clip)
        self.world = world
        self.grasp_config = grasp
        self.estop = estop or EStop()
        prefix = side_prefix(side)
        self.body = world.bodies.hands[side]
        self.palm = world.bodies.link(f"{prefix}palm")
        joints = hand_dof_joints(side)
        self._joint_indices = [world.bodies.joint(name).index for dof in HAND_DOF_NAMES for name in joints[dof]]
        self._joint_dof = np.array([dof for dof, name in enumerate(HAND_DOF_NAMES) for _ in joints[name]])
        self._joint_share = np.array([0.25 if dof == 0 else 1.0 / 6.0 for dof in self._joint_dof])
        self._finger_of_link: dict[int, str] = {}
        for index in range(world.client.getNumJoints(self.body)):
            link_name = world.client.getJointInfo(self.body, index)[12].decode()
            letter = link_name[len(prefix)]  # Tproximal, Imiddle, Rtip, ...; thumb_base has no collision shape
            if letter in _FINGER_OF_LINK:
                self._finger_of_link[index] = _FINGER_OF_LINK[letter]
        self.values = np.full(len(HAND_DOF_NAMES), HAND_OPEN_RAD)
        self._applied_values = np.full(len(HAND_DOF_NAMES), np.nan)
        self._placed_at_m: tuple[float, float, float] | None = None  # where the hand's base was last put
        self._goal = self.values.copy()
        self._moving = False
        self._blocked = np.zeros(len(HAND_DOF_NAMES), dtype=bool)
        self._close_until_contact = False
        self._held: str | None = None
        self._constraint: int | None = None
        self._grip_position_m: FloatArray | None = None
        self._pull_steps = 0
        self.touching: dict[str, frozenset[str]] = {}  # object -> fingers that stopped on it during this close
        self.pulled = False  # set when the held object is pulled (the handover's "they have taken hold")
        world.add_controller(self._after_physics, after_physics=True)
        world.before_render(self._sync)
        self._sync()

    # --- the Hand interface ------------------------------------------------------------------------------------
    def read(self) -> FloatArray:
        return self.values.copy()

    def holding(self) -> str | None:
        return self._held

    # --- grasp -----------------------------------------------------------------------------------------------------
    def _release(self) -> None:
        """Let go of the held object (it stays where it is, or falls)."""
        if self._constraint is not None:
            self.world.client.removeConstraint(self._constraint)
            self._constraint = None
        if self._held is not None:
            name, self._held = self._held, None
            self.world.get_object(name).held_by = None
            self._fingers_collide_with(name, True)
            self.world.emit("released", name, f"{self.side} hand")
        self.pulled = False
        self._pull_steps = 0

    def _commanded_rad(self) -> FloatArray:
        return self.values

    def _command(self, goal: FloatArray, until_contact: bool, description: str) -> CommandHandle[GuardedTargets]:
        guarded = self.guard.guard_targets(goal)
        refusal = self.estop.refusal()
        if refusal is not None:
            return CommandHandle.refused(description, guarded, refusal)
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("superseded by a new command")
        self._goal = guarded.targets_rad.copy()
        self._blocked[:] = False
        self._moving = True
        self.touching = {}
        self._close_until_contact = until_contact
        handle: CommandHandle[GuardedTargets] = CommandHandle(description, guarded, on_cancel=self._hold)
        self._handle = handle
        return handle

    def _hold(self) -> None:
        self._goal = self.values.copy()
        self._moving = False
        self._close_until_contact = False

    # --- per step ------------------------------------------------------------------------------------------------
    def _sync(self, palm: Transform | None = None) -> None:
        """Put the hand's base on the arm's palm and set every finger joint from the DoF values."""
        palm = palm or self.world.bodies.link_transform(self.palm)
        if palm[0] != self._placed_at_m:
            self.world.bodies.place_base(self.body, palm)
            self._placed_at_m = palm[0]
        if np.array_equal(self.values, self._applied_values):
            return
        self._applied_values = self.values.copy()
        bends = (self.values[self._joint_dof] - HAND_OPEN_RAD) * self._joint_share
        pybullet.resetJointStatesMultiDof(
            self.body, self._joint_indices, [[float(bend)] for bend in bends], physicsClientId=self.world.client_id
        )

    def _near_an_object(self, palm_m: tuple[float, float, float]) -> bool:
        """Whether the hand could touch an object now, where it is or where the palm has gone (else it may wait)."""
        for sim_object in self.world.objects.values():
            reach = HAND_REACH_M + sim_object.reach_m
            if math.dist(palm_m, sim_object.position_m) < reach:
                return True
            if self._placed_at_m is not None and math.dist(self._placed_at_m, sim_object.position_m) < reach:
                return True
        return False

    def _after_physics(self, dt: float) -> None:
        moving = self._moving
        # The palm's link frame as the step left it (pybullet updates link frames every step).
        state = pybullet.getLinkState(self.palm.body, self.palm.index, physicsClientId=self.world.client_id)
        palm: Transform = (state[4], state[5])
        if not (moving or self._held is not None or self._near_an_object(palm[0])):
            return  # nothing moves and nothing is in reach: syncing can wait for a render or a command
        if self._close_until_contact and moving:
            self._stop_touching_fingers()
        if self._held is not None:
            self._watch_held_object()
        if moving:
            step = self.guard.speed_cap_rad_s * dt
            delta = np.clip(self._goal - self.values, -step, step)
            self.values = np.where(self._blocked, self.values, self.values + delta)
            self._moving = not np.all(self._blocked | (self.values == self._goal))
            if not self._moving and self._close_until_contact and self._held is None:
                self._grasp_if_held()
        self._update_handle()
        self._sync(palm)

    def _touching(self) -> dict[str, set[str]]:
        """Object name -> the fingers whose links touch it (from the contacts of the step just taken)."""
        touching: dict[str, set[str]] = {}
        bodies = {sim_object.body: name for name, sim_object in self.world.objects.items()}
        for contact in pybullet.getContactPoints(bodyA=self.body, physicsClientId=self.world.client_id):
            name = bodies.get(contact[2])
            finger = self._finger_of_link.get(contact[3])
            if name is not None and finger is not None and contact[8] <= TOUCH_DISTANCE_M:
                touching.setdefault(name, set()).add(finger)
        return touching

    def _stop_touching_fingers(self) -> None:
        for name, fingers in self._touching().items():
            self.touching[name] = self.touching.get(name, frozenset()) | fingers
            for finger in fingers:
                self._blocked[list(DOF_OF_FINGER[finger])] = True

    def _fingers_near(self, name: str) -> set[str]:
        """The fingers within `TOUCH_DISTANCE_M` of an object now, by distance (not by this step's contact list)."""
        near = pybullet.getClosestPoints(
            self.body, self.world.objects[name].body, TOUCH_DISTANCE_M, physicsClientId=self.world.client_id
        )
        return {self._finger_of_link[point[3]] for point in near if point[3] in self._finger_of_link}

    def _grasp_if_held(self) -> None:
        """The fingers have all stopped: apply the attach rule to those that stopped on an object and still touch it."""
        for name, stopped_on in self.touching.items():
            fingers = stopped_on & self._fingers_near(name)
            others = len(fingers - {"thumb"})
            free = self.world.objects[name].held_by is None
            if "thumb" in fingers and others >= self.grasp_config.min_touching_fingers and free:
                self._grasp(name, set(fingers))
                return

    def _update_handle(self) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        left = np.abs(self._goal - self.values)
        if np.all((left < 1e-9) | self._blocked):
            handle.succeed()
            if self._close_until_contact and self._held is None:
                self._close_until_contact = False  # closed on nothing (or not enough of something)
            return
        span = float(np.abs(handle.sent.targets_rad - HAND_OPEN_RAD).max()) or 1.0
        handle.set_progress(1.0 - float(left[~self._blocked].max()) / span)

    def _fingers_collide_with(self, name: str, collide: bool) -> None:
        """Held, the grip is the constraint: fingers that keep colliding would squeeze the object out of it."""
        client, body = self.world.client, self.world.objects[name].body
        for link in range(-1, client.getNumJoints(self.body)):
            client.setCollisionFilterPair(self.body, body, link, -1, int(collide))

    def _grasp(self, name: str, fingers: set[str]) -> None:
        self._constraint = self.world.attach(self.palm.body, self.palm.index, name, self.grasp_config.hold_force_n)
        self._fingers_collide_with(name, False)
        self._goal = self.values.copy()  # the grip has formed: every finger stays where it is
        self._moving = False
        self._held = name
        sim_object = self.world.objects[name]
        sim_object.held_by = self.side
        sim_object.was_held_by_robot = True
        self._grip_position_m = self._object_in_palm(name)
        self.pulled = False
        self._pull_steps = 0
        touched = ", ".join(finger for finger in FINGERS if finger in fingers)
        self.world.emit("grasped", name, f"{self.side} hand ({touched})")

    def _object_in_palm(self, name: str) -> FloatArray:
        palm = self.world.bodies.link_pose(self.palm)
        position = np.array(self.world.objects[name].position_m)
        return np.asarray(palm.rotation.T @ (position - palm.position_m))

    def _watch_held_object(self) -> None:
        assert self._held is not None and self._constraint is not None and self._grip_position_m is not None
        name = self._held
        drift_m = float(np.linalg.norm(self._object_in_palm(name) - self._grip_position_m))
        if drift_m > SLIP_DISTANCE_M:
            self.world.client.removeConstraint(self._constraint)
            self._constraint = None
            self._held = None
            self.world.objects[name].held_by = None
            self._fingers_collide_with(name, True)
            self._close_until_contact = False
            self.world.emit("slipped", name, f"out of the {self.side} hand, {drift_m * 1000:.0f} mm from its grip")
            return
        force = self.world.constraint_force_n(self._constraint)
        weight = self.world.objects[name].config.mass_kg * 9.81
        self._pull_steps = self._pull_steps + 1 if force - weight > self.grasp_config.pull_detect_force_n else 0
        if self._pull_steps == PULL_STEPS and not self.pulled:
            self.pulled = True
            self.world.emit("pulled", name, f"{force:.1f} N on the {self.side} hand")
