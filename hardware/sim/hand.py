"""The simulated RH8D: kinematic fingers that close until they touch, and the attach rule that holds an object.

A DoF value v in [-pi, pi] bends its finger by (v + pi) / 2 in total, spread evenly over its phalanges (the thumb's
abduction joint takes (v + pi) / 4, so -pi..pi spans its 0..pi/2). Closing moves each DoF at the speed cap and
stops the DoF whose links touch something. When `min_touching_fingers` DoF touch one object, the object is held by
a fixed constraint to the palm with limited force (the attach rule); pulled harder than that, it slips.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pybullet

from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError
from nicol.hardware.interfaces import Hand
from nicol.hardware.model.parts import HAND_DOF_NAMES, Side, hand_dof_joints, side_prefix
from nicol.hardware.safety import GuardedTargets, JointGuard
from nicol.hardware.sim.config import GraspConfig
from nicol.hardware.sim.world import SimWorld

FloatArray = npt.NDArray[np.float64]
OPEN_RAD = -math.pi
CLOSED_RAD = math.pi
SLIP_DISTANCE_M = 0.02  # a held object dragged this far from where it was gripped has slipped out
PULL_STEPS = 3
FINGER_REACH_M = 0.35  # objects farther than this from the palm cannot touch the fingers this step


class SimHand(Hand):
    def __init__(self, world: SimWorld, side: Side, speed_cap_rad_s: float, grasp: GraspConfig) -> None:
        self.world = world
        self.side = side
        self.dof_names = HAND_DOF_NAMES
        self.grasp_config = grasp
        self.guard = JointGuard(
            f"{side} hand", list(HAND_DOF_NAMES), np.full(5, OPEN_RAD), np.full(5, CLOSED_RAD), speed_cap_rad_s
        )
        self.body = world.bodies.hands[side]
        self.palm = world.bodies.link(f"{side_prefix(side)}palm")
        joints = hand_dof_joints(side)
        self._dof_joint_indices = [[world.bodies.joint(name).index for name in joints[dof]] for dof in HAND_DOF_NAMES]
        self._link_to_dof = {index: dof for dof, indices in enumerate(self._dof_joint_indices) for index in indices}
        self.values = np.full(5, OPEN_RAD)
        self._applied_values = np.full(5, np.nan)
        self._applied_palm_pose: tuple[object, object] | None = None
        self._goal = self.values.copy()
        self._blocked = np.zeros(5, dtype=bool)
        self._close_until_contact = False
        self._handle: CommandHandle[GuardedTargets] | None = None
        self._held: str | None = None
        self._constraint: int | None = None
        self._grip_position_m: FloatArray | None = None
        self._pull_steps = 0
        self.pulled = False  # set when the held object is pulled (the handover's "they have taken hold")
        world.add_controller(self._before_physics)
        world.add_controller(self._after_physics, after_physics=True)
        world.before_render(self._apply)
        self._apply()

    # --- the Hand interface ------------------------------------------------------------------------------------
    def read(self) -> FloatArray:
        return self.values.copy()

    def set_targets(self, targets: npt.ArrayLike | Mapping[str, float]) -> CommandHandle[GuardedTargets]:
        return self._command(self._vector(targets), until_contact=False, description=f"{self.side} hand targets")

    def open(self) -> CommandHandle[GuardedTargets]:
        self.release()
        return self._command(np.full(5, OPEN_RAD), until_contact=False, description=f"{self.side} hand open")

    def close(self, amount: float = 1.0) -> CommandHandle[GuardedTargets]:
        if not 0.0 <= amount <= 1.0:
            raise CommandError(f"{self.side} hand: close amount must be within 0..1, got {amount}")
        goal = np.full(5, OPEN_RAD + amount * (CLOSED_RAD - OPEN_RAD))
        goal[0] = OPEN_RAD + amount * 0.8 * (CLOSED_RAD - OPEN_RAD)  # the thumb swings in most of the way
        return self._command(goal, until_contact=True, description=f"{self.side} hand close {amount:.2f}")

    def holding(self) -> str | None:
        return self._held

    # --- grasp -----------------------------------------------------------------------------------------------------
    def release(self) -> None:
        """Let go of the held object (it stays where it is, or falls)."""
        if self._constraint is not None:
            self.world.client.removeConstraint(self._constraint)
            self._constraint = None
        if self._held is not None:
            name, self._held = self._held, None
            self.world.get_object(name).held_by = None
            self.world.emit("released", name, f"{self.side} hand")
        self.pulled = False
        self._pull_steps = 0

    def _vector(self, targets: npt.ArrayLike | Mapping[str, float]) -> FloatArray:
        if isinstance(targets, Mapping):
            unknown = sorted(set(targets) - set(HAND_DOF_NAMES))
            if unknown:
                raise CommandError(
                    f"{self.side} hand has no DoF {', '.join(unknown)}; it has {', '.join(HAND_DOF_NAMES)}"
                )
            vector = self.values.copy()
            for index, name in enumerate(HAND_DOF_NAMES):
                if name in targets:
                    vector[index] = float(targets[name])
            return vector
        return np.asarray(targets, dtype=float)

    def _command(self, goal: FloatArray, until_contact: bool, description: str) -> CommandHandle[GuardedTargets]:
        guarded = self.guard.guard_targets(goal)
        if self._handle is not None and not self._handle.done:
            self._handle.cancel("superseded by a new command")
        self._goal = guarded.targets_rad.copy()
        self._blocked[:] = False
        self._close_until_contact = until_contact
        handle: CommandHandle[GuardedTargets] = CommandHandle(description, guarded, on_cancel=self._hold)
        self._handle = handle
        return handle

    def _hold(self) -> None:
        self._goal = self.values.copy()

    def _apply(self) -> None:
        """Put the hand's base on the arm's palm and set every finger joint from the DoF values."""
        client_id = self.world.client_id
        state = pybullet.getLinkState(
            self.palm.body, self.palm.index, computeForwardKinematics=True, physicsClientId=client_id
        )
        palm_pose = (state[4], state[5])
        if palm_pose != self._applied_palm_pose:
            self._applied_palm_pose = palm_pose
            pybullet.resetBasePositionAndOrientation(self.body, state[4], state[5], physicsClientId=client_id)
        if np.array_equal(self.values, self._applied_values):
            return
        self._applied_values = self.values.copy()
        for dof, indices in enumerate(self._dof_joint_indices):
            opened = self.values[dof] - OPEN_RAD
            bend = opened / 4.0 if dof == 0 else opened / 6.0  # (v + pi) / 2 over three phalanges
            for index in indices:
                pybullet.resetJointState(self.body, index, float(bend), physicsClientId=client_id)

    def _near_an_object(self) -> bool:
        """Whether the fingers could touch anything this step; if not, syncing them can wait (for speed)."""
        if self._close_until_contact or self._held is not None:
            return True
        client_id = self.world.client_id
        palm = pybullet.getLinkState(
            self.palm.body, self.palm.index, computeForwardKinematics=True, physicsClientId=client_id
        )[4]
        for sim_object in self.world.objects.values():
            position = pybullet.getBasePositionAndOrientation(sim_object.body, physicsClientId=client_id)[0]
            if sum((a - b) ** 2 for a, b in zip(palm, position, strict=True)) < FINGER_REACH_M**2:
                return True
        return False

    def _before_physics(self, dt: float) -> None:
        step = self.guard.speed_cap_rad_s * dt
        moving = ~self._blocked
        delta = np.clip(self._goal - self.values, -step, step)
        self.values = np.where(moving, self.values + delta, self.values)
        if self._near_an_object():
            self._apply()

    def _touching(self) -> dict[str, set[int]]:
        """Object name -> the DoF whose links touch it."""
        touching: dict[str, set[int]] = {}
        bodies = {sim_object.body: name for name, sim_object in self.world.objects.items()}
        for contact in self.world.client.getContactPoints(bodyA=self.body):
            name = bodies.get(contact[2])
            dof = self._link_to_dof.get(contact[3])
            if name is not None and dof is not None:
                touching.setdefault(name, set()).add(dof)
        return touching

    def _after_physics(self, dt: float) -> None:
        touching = self._touching() if self._close_until_contact or self._held is not None else {}
        if self._close_until_contact:
            for dofs in touching.values():
                for dof in dofs:
                    self._blocked[dof] = True
            if self._held is None:
                for name, dofs in touching.items():
                    if len(dofs) >= self.grasp_config.min_touching_fingers and self.world.objects[name].held_by is None:
                        self._grasp(name)
                        break
        if self._held is not None:
            self._watch_held_object()
        handle = self._handle
        if handle is not None and not handle.done:
            arrived = np.abs(self._goal - self.values) < 1e-9
            if np.all(arrived | self._blocked):
                handle.succeed()
            else:
                span = np.abs(handle.sent.targets_rad - OPEN_RAD).max() or 1.0
                handle.set_progress(1.0 - float(np.abs(self._goal - self.values)[~self._blocked].max()) / span)

    def _grasp(self, name: str) -> None:
        self._constraint = self.world.attach(self.palm.body, self.palm.index, name, self.grasp_config.hold_force_n)
        self._held = name
        sim_object = self.world.objects[name]
        sim_object.held_by = self.side
        sim_object.was_held_by_robot = True
        self._grip_position_m = self._object_in_palm(name)
        self.world.emit("grasped", name, f"{self.side} hand")

    def _object_in_palm(self, name: str) -> FloatArray:
        palm = self.world.bodies.link_pose(self.palm)
        position = self.world.object_pose(name).position_m
        return np.asarray(palm.rotation.T @ (position - palm.position_m))

    def _watch_held_object(self) -> None:
        assert self._held is not None and self._constraint is not None and self._grip_position_m is not None
        name = self._held
        if float(np.linalg.norm(self._object_in_palm(name) - self._grip_position_m)) > SLIP_DISTANCE_M:
            self.world.client.removeConstraint(self._constraint)
            self._constraint = None
            self._held = None
            self.world.objects[name].held_by = None
            self.world.emit("slipped", name, f"out of the {self.side} hand")
            return
        force = self.world.constraint_force_n(self._constraint)
        weight = self.world.objects[name].config.mass_kg * 9.81
        self._pull_steps = self._pull_steps + 1 if force - weight > self.grasp_config.pull_detect_force_n else 0
        if self._pull_steps == PULL_STEPS and not self.pulled:
            self.pulled = True
            self.world.emit("pulled", name, f"{force:.1f} N on the {self.side} hand")

    def slip(self) -> None:
        """Let the held object slip out, as a weak grip would (for testing what follows a slip)."""
        if self._held is not None and self._grip_position_m is not None:
            self._grip_position_m = self._grip_position_m + 1.0  # any distance above the slip limit
