"""Damped least squares on one arm's chain, compiled: the local refinement of the fast GAIKPy and of paths.

Each step solves J dq = e (the 6-vector of position error [m] and rotation vector [rad] of the goal against the
tool) by Levenberg-Marquardt: dq = J^T (J J^T + lambda^2 I)^-1 e, lambda^2 shrunk after a step that lowered the
error and grown after one that did not (the step is then undone). Joint limits are hard: a joint that a step would
push past its limit is set on it and the step re-solved for the others (an active set), so a solution next to a
limit is still found. The loops run compiled by numba (`cache=True`: compiled once, then loaded), since at eight
joints numpy's per-call cost is most of the time; one step is a few microseconds.

The kernels take the chain as the arrays `ArmChain.kernel_arrays()` gives, the same fixed transforms and Rodrigues
terms as `ArmChain.pose`, so both agree to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

from nicol.hardware.arrays import FloatArray
from nicol.skills.ik.base import IKTarget, IKTolerance
from nicol.skills.ik.chain import ArmChain, Goal

Function = TypeVar("Function", bound=Callable[..., Any])

INITIAL_DAMPING2 = 1e-3  # lambda^2 at the start of a refinement [m^2]
SMALLEST_DAMPING2 = 1e-12
LARGEST_DAMPING2 = 1e2  # past it the refinement is stuck in a local minimum and gives up
DAMPING_SHRINK = 0.2  # lambda^2 after a step that lowered the error
DAMPING_GROWTH = 8.0  # lambda^2 after a step that did not (the step is undone)
LARGEST_STEP_RAD = 0.6  # a longer step is scaled down: the linearisation does not hold that far
ACTIVE_SET_PASSES = 3
_REFERENCE_TARGET = {side: IKTarget(side, (0.5, 0.0, 1.0)) for side in ("right", "left")}  # any point will do
# A refinement aims this far inside the tolerance, so a model that rounds differently still finds it met.
AIM_SHARE = 0.1


def _compiled(function: Function) -> Function:
    return cast(Function, numba.njit(cache=True, nogil=True)(function))


@_compiled
def _forward(q: Any, chain: Any, pose_out: Any, jacobian_out: Any, want_jacobian: bool) -> None:
    """Tool position and rotation into pose_out (4 x 3: row 0 position, rows 1..3 rotation); Jacobian (6 x dof)."""
    rotations, offsets, axes, skews, skews2, tip = chain
    dof = q.shape[0]
    rotation = np.eye(3)
    position = np.zeros(3)
    origins = np.empty((dof, 3))
    axes_world = np.empty((dof, 3))
    joint = np.empty((3, 3))
    product = np.empty((3, 3))
    for index in range(dof):
        for row in range(3):
            total = 0.0
            axis_total = 0.0
            for column in range(3):
                total += rotation[row, column] * offsets[index, column]
                axis_total += rotation[row, column] * axes[index, column]
            position[row] += total
            axes_world[index, row] = axis_total
            origins[index, row] = position[row]
        sine = math.sin(q[index])
        versine = 1.0 - math.cos(q[index])
        for row in range(3):
            for column in range(3):
                joint[row, column] = (
                    rotations[index, row, column]
                    + sine * skews[index, row, column]
                    + versine * skews2[index, row, column]
                )
        for row in range(3):
            for column in range(3):
                total = 0.0
                for inner in range(3):
                    total += rotation[row, inner] * joint[inner, column]
                product[row, column] = total
        rotation[:, :] = product
    # tip: rows 0..2 its rotation, row 3 its offset
    for row in range(3):
        total = 0.0
        for column in range(3):
            total += rotation[row, column] * tip[3, column]
        pose_out[0, row] = position[row] + total
        for column in range(3):
            total = 0.0
            for inner in range(3):
                total += rotation[row, inner] * tip[inner, column]
            pose_out[1 + row, column] = total
    if not want_jacobian:
        return
    for index in range(dof):
        lever0 = pose_out[0, 0] - origins[index, 0]
        lever1 = pose_out[0, 1] - origins[index, 1]
        lever2 = pose_out[0, 2] - origins[index, 2]
        a0, a1, a2 = axes_world[index, 0], axes_world[index, 1], axes_world[index, 2]
        jacobian_out[0, index] = a1 * lever2 - a2 * lever1
        jacobian_out[1, index] = a2 * lever0 - a0 * lever2
        jacobian_out[2, index] = a0 * lever1 - a1 * lever0
        jacobian_out[3, index] = a0
        jacobian_out[4, index] = a1
        jacobian_out[5, index] = a2


@_compiled
def _pose_error(pose: Any, goal_position: Any, goal_rotation: Any, full_pose: bool, error_out: Any) -> Any:
    """Fill error_out (goal minus tool: position, rotation vector) and return (position error [m], angle [rad])."""
    for row in range(3):
        error_out[row] = goal_position[row] - pose[0, row]
    position_error = math.sqrt(error_out[0] ** 2 + error_out[1] ** 2 + error_out[2] ** 2)
    if not full_pose:
        error_out[3] = error_out[4] = error_out[5] = 0.0
        return position_error, 0.0
    relative = np.empty((3, 3))  # R_goal R_tool^T, the rotation still to make, in the world frame
    for row in range(3):
        for column in range(3):
            total = 0.0
            for inner in range(3):
                total += goal_rotation[row, inner] * pose[1 + column, inner]
            relative[row, column] = total
    v0 = relative[2, 1] - relative[1, 2]
    v1 = relative[0, 2] - relative[2, 0]
    v2 = relative[1, 0] - relative[0, 1]
    sine = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    cosine = 0.5 * (relative[0, 0] + relative[1, 1] + relative[2, 2] - 1.0)
    angle = math.atan2(sine, cosine)
    if sine > 1e-9:
        scale = angle / (2.0 * sine)
        error_out[3], error_out[4], error_out[5] = v0 * scale, v1 * scale, v2 * scale
    elif cosine > 0.0:
        error_out[3], error_out[4], error_out[5] = 0.5 * v0, 0.5 * v1, 0.5 * v2
    else:  # a half turn: the axis is the largest column of (R + I) / 2
        best = 0
        for index in range(1, 3):
            if relative[index, index] > relative[best, best]:
                best = index
        norm = math.sqrt(max((relative[best, best] + 1.0) / 2.0, 1e-300))
        for row in range(3):
            component = (relative[row, best] + (1.0 if row == best else 0.0)) / 2.0
            error_out[3 + row] = angle * component / norm
    return position_error, angle


@_compiled
def _solve_spd6(matrix: Any, vector: Any, out: Any) -> None:
    """out = matrix^-1 vector for a 6 x 6 symmetric positive definite matrix (Cholesky, no allocation of note)."""
    size = 6
    lower = np.zeros((size, size))
    for row in range(size):
        for column in range(row + 1):
            total = matrix[row, column]
            for inner in range(column):
                total -= lower[row, inner] * lower[column, inner]
            if row == column:
                lower[row, row] = math.sqrt(max(total, 1e-300))
            else:
                lower[row, column] = total / lower[column, column]
    forward = np.empty(size)
    for row in range(size):
        total = vector[row]
        for inner in range(row):
            total -= lower[row, inner] * forward[inner]
        forward[row] = total / lower[row, row]
    for row in range(size - 1, -1, -1):
        total = forward[row]
        for inner in range(row + 1, size):
            total -= lower[inner, row] * out[inner]
        out[row] = total / lower[row, row]


@_compiled
def _dls_step(q: Any, jacobian: Any, error: Any, damping2: float, lower: Any, upper: Any, step_out: Any) -> None:
    """The damped least-squares step from q, with joints that would pass a limit held on it (active set)."""
    dof = q.shape[0]
    held = np.zeros(dof, dtype=np.bool_)
    residual = error.copy()
    normal = np.empty((6, 6))
    solution = np.empty(6)
    for index in range(dof):
        step_out[index] = 0.0
    for _ in range(ACTIVE_SET_PASSES):
        for row in range(6):
            for column in range(row + 1):
                total = 0.0
                for joint in range(dof):
                    if not held[joint]:
                        total += jacobian[row, joint] * jacobian[column, joint]
                normal[row, column] = total
                normal[column, row] = total
            normal[row, row] += damping2
        _solve_spd6(normal, residual, solution)
        largest = 0.0
        for joint in range(dof):
            if not held[joint]:
                total = 0.0
                for row in range(6):
                    total += jacobian[row, joint] * solution[row]
                step_out[joint] = total
                largest = max(largest, abs(total))
        if largest > LARGEST_STEP_RAD:
            for joint in range(dof):
                if not held[joint]:
                    step_out[joint] *= LARGEST_STEP_RAD / largest
        newly_held = False
        for joint in range(dof):
            if held[joint]:
                continue
            moved = q[joint] + step_out[joint]
            if moved > upper[joint] or moved < lower[joint]:
                limit = upper[joint] if moved > upper[joint] else lower[joint]
                step_out[joint] = limit - q[joint]
                held[joint] = True
                newly_held = True
                for row in range(6):
                    residual[row] -= jacobian[row, joint] * step_out[joint]
        if not newly_held:
            break


@_compiled
def _squared_norm6(vector: Any) -> float:
    """The squared length of a 6-vector (the Levenberg-Marquardt cost of a pose error)."""
    total = 0.0
    for row in range(6):
        total += vector[row] * vector[row]
    return total


@_compiled
def _refine(
    q: Any,
    chain: Any,
    lower: Any,
    upper: Any,
    goal_position: Any,
    goal_rotation: Any,
    full_pose: bool,
    aim_position_m: float,
    aim_angle_rad: float,
    max_iterations: int,
) -> Any:
    """Levenberg-Marquardt from q (changed in place) until the aim is met, the iterations end or it is stuck.

    Returns (position error [m], angle [rad], iterations used).
    """
    dof = q.shape[0]
    pose = np.empty((4, 3))
    jacobian = np.zeros((6, dof))
    error = np.empty(6)
    trial_error = np.empty(6)
    step = np.empty(dof)
    trial = np.empty(dof)
    _forward(q, chain, pose, jacobian, True)
    position_error, angle = _pose_error(pose, goal_position, goal_rotation, full_pose, error)
    cost = _squared_norm6(error)
    damping2 = INITIAL_DAMPING2
    iterations = 0
    while iterations < max_iterations:
        if position_error <= aim_position_m and angle <= aim_angle_rad:
            break
        iterations += 1
        _dls_step(q, jacobian, error, damping2, lower, upper, step)
        for joint in range(dof):
            trial[joint] = min(max(q[joint] + step[joint], lower[joint]), upper[joint])
        _forward(trial, chain, pose, jacobian, False)
        trial_position, trial_angle = _pose_error(pose, goal_position, goal_rotation, full_pose, trial_error)
        trial_cost = _squared_norm6(trial_error)
        if trial_cost < cost:
            q[:] = trial
            error[:] = trial_error
            cost, position_error, angle = trial_cost, trial_position, trial_angle
            damping2 = max(damping2 * DAMPING_SHRINK, SMALLEST_DAMPING2)
            _forward(q, chain, pose, jacobian, True)
        else:
            damping2 *= DAMPING_GROWTH
            if damping2 > LARGEST_DAMPING2:
                break
    return position_error, angle, iterations


@_compiled
def refine_population(
    population: Any,
    chain: Any,
    lower: Any,
    upper: Any,
    goal_position: Any,
    goal_rotation: Any,
    full_pose: bool,
    aim_position_m: float,
    aim_angle_rad: float,
    max_iterations: int,
    todo: Any,
    errors_out: Any,
) -> Any:
    """Refine the rows of `population` marked in `todo`, in order, until one meets the aim.

    Returns (index of the first that met it or -1, iterations used in all); errors_out rows get (position, angle).
    """
    used = 0
    for index in range(population.shape[0]):
        if not todo[index]:
            continue
        position_error, angle, iterations = _refine(
            population[index],
            chain,
            lower,
            upper,
            goal_position,
            goal_rotation,
            full_pose,
            aim_position_m,
            aim_angle_rad,
            max_iterations,
        )
        used += iterations
        errors_out[index, 0] = position_error
        errors_out[index, 1] = angle
        if position_error <= aim_position_m and angle <= aim_angle_rad:
            return index, used
    return -1, used


def goal_arrays(goal: Goal) -> tuple[FloatArray, FloatArray, bool]:
    """The goal as the kernels take it: position, rotation (identity for position only) and whether it is a pose."""
    rotation = np.eye(3) if goal.rotation is None else np.ascontiguousarray(goal.rotation)
    return np.ascontiguousarray(goal.position_m, dtype=float), rotation, goal.rotation is not None


def aim(tolerance: IKTolerance) -> tuple[float, float]:
    """What a refinement aims for: inside the tolerance by `AIM_SHARE` (position [m], angle [rad])."""
    return tolerance.position_m * AIM_SHARE, math.radians(tolerance.orientation_deg) * AIM_SHARE


def refine_dls(
    chain: ArmChain, goal: Goal, start_rad: FloatArray, tolerance: IKTolerance, max_iterations: int
) -> tuple[FloatArray, tuple[float, float], int]:
    """Damped least squares from `start_rad` (a warm start): (joints within limits, (position error m, angle rad),
    iterations). The errors are measured again on the chain's own forward kinematics."""
    joints = np.ascontiguousarray(chain.clip(start_rad), dtype=float)
    position, rotation, full_pose = goal_arrays(goal)
    aim_position_m, aim_angle_rad = aim(tolerance)
    _, _, iterations = _refine(
        joints,
        chain.kernel_arrays(),
        chain.lower_rad,
        chain.upper_rad,
        position,
        rotation,
        full_pose,
        aim_position_m,
        aim_angle_rad,
        max_iterations,
    )
    joints = chain.clip(joints)
    return joints, goal.errors(*chain.pose(joints)), int(iterations)


_warm = False


def warm_up(chain: ArmChain) -> None:
    """Load the compiled kernels now (about a second, once per process) rather than in the first solve, which may
    be a scenario's first reach."""
    global _warm
    if _warm:
        return
    joints = np.zeros((1, chain.dof))
    position, rotation, _ = goal_arrays(Goal(chain, _REFERENCE_TARGET[chain.side]))
    refine_population(
        joints,
        chain.kernel_arrays(),
        chain.lower_rad,
        chain.upper_rad,
        position,
        rotation,
        True,
        1.0,
        1.0,
        1,
        np.ones(1, dtype=np.bool_),
        np.empty((1, 2)),
    )
    _warm = True
