"""The simulated person across the table: a head to look at and a hand that reaches, grabs, pulls and lets go.

The hand is a body held by a strong constraint whose pivot the person moves at their hand speed; it does not
collide (it is a hand, not a bulldozer) but grabs an object within reach by the attach rule, holding it with the
person's grip force. The script runs its steps in order; each waits for its trigger (a time, a delay, something the
robot says, or the robot's hand entering the handover zone).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pybullet

from nicol.hardware.arrays import FloatArray
from nicol.hardware.interfaces import RobotEvent
from nicol.hardware.model.parts import SIDES, Side, arm_tool_frame
from nicol.hardware.phrases import phrase_is_said
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.world import GRAB_REACH_M, HEAD_SPEED_M_S, PERSON_ACTIONS, PersonConfig, PersonStep

ARRIVAL_M = 0.005
HAND_HOLD_FORCE_N = 300.0


class SimPerson:
    def __init__(self, world: SimWorld, config: PersonConfig) -> None:
        self.world = world
        self.config = config
        client = world.client
        skin = [0.93, 0.76, 0.62, 1.0]
        head_visual = client.createVisualShape(pybullet.GEOM_SPHERE, radius=0.1, rgbaColor=skin)
        self.head_body = client.createMultiBody(0.0, -1, head_visual, list(config.head_position_m))
        shirt = [0.25, 0.45, 0.7, 1.0]
        torso_visual = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.12, 0.2, 0.3], rgbaColor=shirt)
        torso = np.array(config.head_position_m) + np.array([0.08, 0.0, -0.42])
        self.torso_body = client.createMultiBody(0.0, -1, torso_visual, torso.tolist())
        hand_visual = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.045, 0.05, 0.015], rgbaColor=skin)
        hand_collision = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.045, 0.05, 0.015])
        self.hand_position_m = np.array(config.hand_rest_m, dtype=float)
        self.hand_body = client.createMultiBody(0.4, hand_collision, hand_visual, self.hand_position_m.tolist())
        client.setCollisionFilterGroupMask(self.hand_body, -1, 0, 0)
        self._hand_constraint = client.createConstraint(
            self.hand_body, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], self.hand_position_m.tolist()
        )
        client.changeConstraint(self._hand_constraint, maxForce=HAND_HOLD_FORCE_N)
        self.head_position_m = np.array(config.head_position_m, dtype=float)
        self._hand_goal = self.hand_position_m.copy()
        self._hand_speed = config.hand_speed_m_s
        self._head_goal = self.head_position_m.copy()
        self._resting = False  # hand and head have arrived where they were last sent
        self.holding: str | None = None
        self._grip: int | None = None
        self._script = list(config.script)
        self._step_index = 0
        self._step_started = False
        self._previous_end_s = 0.0
        self._previous_start_s = 0.0
        self._heard: list[tuple[float, str]] = []  # (sim time, what the robot started saying)
        world.on_event(self._hear)
        world.add_controller(self._before_physics)
        world.add_controller(self._after_physics, after_physics=True)

    # --- what a test or a script can make the person do ----------------------------------------------------------
    def move_hand(self, to_m: npt.ArrayLike, speed_m_s: float | None = None) -> None:
        self._hand_goal = np.asarray(to_m, dtype=float)
        self._hand_speed = speed_m_s or self.config.hand_speed_m_s
        self._resting = False

    def move_head(self, to_m: npt.ArrayLike) -> None:
        self._head_goal = np.asarray(to_m, dtype=float)
        self._resting = False

    def reach_handover(self) -> None:
        """Reach for the object in the robot's hand if it is in its zone, else to the zone of the hand that holds."""
        self.move_hand(self._handover_target())

    def grab(self) -> bool:
        """Close the hand on the nearest object within reach; False when there is none."""
        if self.holding is not None:
            return True
        nearest, nearest_m = None, GRAB_REACH_M
        for name in self.world.objects:
            distance = float(np.linalg.norm(self.world.object_pose(name).position_m - self.hand_position_m))
            if distance < nearest_m:
                nearest, nearest_m = name, distance
        if nearest is None:
            return False
        self._grip = self.world.attach(self.hand_body, -1, nearest, self.config.grip_force_n)
        self.holding = nearest
        self.world.emit("person_grabbed", nearest)
        return True

    def pull(self, distance_m: float, speed_m_s: float | None = None) -> None:
        """Draw the hand back toward the person by `distance_m`."""
        direction = np.array(self.config.hand_rest_m) - self.hand_position_m
        norm = float(np.linalg.norm(direction)) or 1.0
        self.move_hand(self.hand_position_m + direction / norm * distance_m, speed_m_s)

    def release(self) -> None:
        if self._grip is not None:
            self.world.client.removeConstraint(self._grip)
            self._grip = None
        if self.holding is not None:
            name, self.holding = self.holding, None
            held = self.world.objects.get(name)
            if held is not None and held.held_by == "person":
                held.held_by = None
            self.world.emit("person_released", name)

    def withdraw(self) -> None:
        self.move_hand(self.config.hand_rest_m)

    # --- sensing helpers -----------------------------------------------------------------------------------------
    def robot_hand_in_zone(self, side: Side | None = None) -> bool:
        """Whether a robot hand (`side`, or either) is inside its handover zone."""
        for hand in SIDES if side is None else (side,):
            tool = self.world.frame_pose(arm_tool_frame(hand)).position_m
            centre = np.array(self.config.handover_zone_m(hand))
            if float(np.linalg.norm(tool - centre)) <= self.config.handover_zone_radius_m:
                return True
        return False

    def _handover_target(self) -> FloatArray:
        """The object a robot hand offers in its zone; else the zone of the hand that holds one (else the right's)."""
        offering: Side = "right"
        for sim_object in self.world.objects.values():
            for side in SIDES:
                if sim_object.held_by != side:
                    continue
                if self.robot_hand_in_zone(side):
                    return self.world.object_pose(sim_object.config.name).position_m
                offering = side
        return np.array(self.config.handover_zone_m(offering))

    # --- per step ------------------------------------------------------------------------------------------------
    def _hear(self, event: RobotEvent) -> None:
        if event.kind == "robot_said":
            self._heard.append((event.time_s, event.detail))

    def _before_physics(self, dt: float) -> None:
        if self._step_index < len(self._script):
            self._run_script()
        if self._resting:
            return  # hand and head where they were sent: nothing to move until the next move
        step = self._hand_speed * dt
        offset = self._hand_goal - self.hand_position_m
        distance = float(np.linalg.norm(offset))
        if distance > 0.0:
            self.hand_position_m = (
                self._hand_goal.copy() if distance <= step else self.hand_position_m + offset * (step / distance)
            )
            self.world.client.changeConstraint(
                self._hand_constraint, jointChildPivot=self.hand_position_m.tolist(), maxForce=HAND_HOLD_FORCE_N
            )
        head_offset = self._head_goal - self.head_position_m
        head_distance = float(np.linalg.norm(head_offset))
        if head_distance > 0:
            head_step = min(head_distance, HEAD_SPEED_M_S * dt)
            self.head_position_m = self.head_position_m + head_offset * (head_step / head_distance)
            self.world.client.resetBasePositionAndOrientation(
                self.head_body, self.head_position_m.tolist(), [0, 0, 0, 1]
            )
        self._resting = distance <= step and head_distance == 0.0

    def _after_physics(self, dt: float) -> None:
        if self.holding is not None:
            held = self.world.objects.get(self.holding)
            if held is not None and held.held_by is None:
                held.held_by = "person"
                held.was_held_by_robot = False
                self.world.emit("person_took", self.holding)

    def hand_arrived(self) -> bool:
        return float(np.linalg.norm(self._hand_goal - self.hand_position_m)) <= ARRIVAL_M

    def _triggered(self, step: PersonStep) -> bool:
        now = self.world.time_s
        if step.at_s is not None and now < step.at_s:
            return False
        if step.after_s is not None and now < self._previous_end_s + step.after_s:
            return False
        if step.robot_says is not None:
            # A reaction to something said since the previous step began, so a repeated phrase starts a new round.
            heard = (said for at_s, said in self._heard if at_s >= self._previous_start_s)
            if not any(phrase_is_said(step.robot_says, said) for said in heard):
                return False
        return not (step.robot_hand_in_zone and not self.robot_hand_in_zone())

    def _run_script(self) -> None:
        while self._step_index < len(self._script):
            step = self._script[self._step_index]
            if not self._step_started:
                if not self._triggered(step):
                    return
                self._start(step)
                self._step_started = True
            if PERSON_ACTIONS[step.action].until_hand_arrives and not self.hand_arrived():
                return
            self.world.emit("person_step_done", step.action)
            self._step_index += 1
            self._step_started = False
            self._previous_end_s = self.world.time_s

    def _start(self, step: PersonStep) -> None:
        self._previous_start_s = self.world.time_s
        self.world.emit("person_step", step.action)
        if step.action == "move_hand":
            assert step.to_m is not None
            self.move_hand(step.to_m, step.speed_m_s)
        elif step.action == "move_head":
            assert step.to_m is not None
            self.move_head(step.to_m)
        elif step.action == "reach_handover":
            self.move_hand(self._handover_target(), step.speed_m_s)
        elif step.action == "grab":
            self.grab()
        elif step.action == "pull":
            self.pull(step.distance_m, step.speed_m_s)
        elif step.action == "release":
            self.release()
        elif step.action == "withdraw":
            self.move_hand(self.config.hand_rest_m, step.speed_m_s)
