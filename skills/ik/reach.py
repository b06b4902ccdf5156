"""How far each arm reaches, from its kinematic chain: a target beyond it is answered "not reached" without a search.

A search for a pose no arm can take runs out its whole budget; the bound below answers it at once. It is the
triangle inequality along the chain: take a point on each joint's axis; the segment from one joint's point to the
next one's is rigid in the link between them (a point on an axis stays put when its joint turns), so however the
joints turn, the tool is no farther from the first point (the shoulder, on joint 1's axis, fixed in the world)
than the segments and the last point's offset to the tool, summed. The points are chosen to make that sum least (a
convex problem; any choice gives a true bound, so the minimiser's precision costs tightness only, never a
reachable pose). Joint limits are left out, so the bound can be too generous, never too strict. For a full pose
the same holds for the wrist (a point on the last joint's axis, fixed in the tool frame): the target's orientation
places it, and it must lie within the shoulder-to-wrist reach. The tolerance widens both spheres by as much as a
pose within it may differ from the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from nicol.hardware.arrays import FloatArray
from nicol.hardware.model.parts import Side
from nicol.skills.ik.base import IKTolerance

# An arm chain as `ArmChain.kernel_arrays()` gives it: per joint the fixed rotation before it, its offset and its
# axis after that rotation (plus two Rodrigues terms, unused here); then the tip's rotation rows and offset.
ChainArrays = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]

REACH_MARGIN_M = 0.002  # on top of the bound, for rounding: the bound itself refuses no reachable pose


@dataclass(frozen=True)
class ReachBound:
    """One arm's reach spheres: the tool's and the wrist's, both about the shoulder."""

    side: Side
    shoulder_m: FloatArray  # a point on joint 1's axis [m], world frame
    tool_reach_m: float  # no tool position is farther from the shoulder
    wrist_reach_m: float  # no wrist position is farther from the shoulder
    wrist_in_tool_m: FloatArray  # the wrist point in the tool frame [m]

    def out_of_reach(self, position_m: FloatArray, rotation: FloatArray | None, tolerance: IKTolerance) -> str | None:
        """Why no pose within `tolerance` of the target (`rotation` None: position only) can be reached, or None
        when one may be."""
        distance_m = float(np.linalg.norm(position_m - self.shoulder_m))
        if distance_m > self.tool_reach_m + tolerance.position_m + REACH_MARGIN_M:
            return (
                f"the target is {distance_m - self.tool_reach_m:.3f} m beyond the {self.side} arm's reach of "
                f"{self.tool_reach_m:.3f} m from its shoulder"
            )
        if rotation is None:
            return None
        wrist_distance_m = float(np.linalg.norm(position_m + rotation @ self.wrist_in_tool_m - self.shoulder_m))
        turn_rad = min(math.radians(tolerance.orientation_deg), math.pi)
        wrist_lever_m = float(np.linalg.norm(self.wrist_in_tool_m))
        wrist_shift_m = tolerance.position_m + 2.0 * math.sin(turn_rad / 2.0) * wrist_lever_m  # the chord it may turn
        if wrist_distance_m > self.wrist_reach_m + wrist_shift_m + REACH_MARGIN_M:
            return (
                f"at this orientation the {self.side} wrist would be {wrist_distance_m - self.wrist_reach_m:.3f} m "
                f"beyond its reach of {self.wrist_reach_m:.3f} m from the shoulder"
            )
        return None

    def position_error_floor_m(self, position_m: FloatArray) -> float:
        """The least position error any pose of the arm has from `position_m` (0 within the tool's sphere)."""
        return max(0.0, float(np.linalg.norm(position_m - self.shoulder_m)) - self.tool_reach_m)


def reach_bound(side: Side, chain: ChainArrays) -> ReachBound:
    """The reach of the arm whose chain is `chain` (deterministic: the same arrays give the same bound)."""
    rotations, offsets, axes, _, _, tip = chain
    local_axes = np.einsum("kji,kj->ki", rotations, axes)  # each joint's axis in its own link's frame
    tip_rotation, tip_offset = tip[:3], tip[3]
    dof = len(offsets)

    def segments(along_m: FloatArray) -> list[FloatArray]:
        """From each joint's point (`along_m` along its axis) to the next one's, in the link between them."""
        return [offsets[k + 1] + along_m[k + 1] * axes[k + 1] - along_m[k] * local_axes[k] for k in range(dof - 1)]

    def wrist_sum_m(along_m: FloatArray) -> float:
        return float(sum(np.linalg.norm(segment) for segment in segments(along_m)))

    def tool_sum_m(along_m: FloatArray) -> float:
        return wrist_sum_m(along_m) + float(np.linalg.norm(tip_offset - along_m[-1] * local_axes[-1]))

    tool = minimize(tool_sum_m, np.zeros(dof), method="Powell", options={"xtol": 1e-9, "ftol": 1e-12})
    shoulder_along_m = float(tool.x[0])

    def wrist_sum_from_shoulder_m(rest_m: FloatArray) -> float:
        return wrist_sum_m(np.concatenate([[shoulder_along_m], rest_m]))

    wrist = minimize(wrist_sum_from_shoulder_m, tool.x[1:], method="Powell", options={"xtol": 1e-9, "ftol": 1e-12})
    wrist_along = np.concatenate([[shoulder_along_m], wrist.x])
    wrist_in_last_link = wrist_along[-1] * local_axes[-1]
    return ReachBound(
        side=side,
        shoulder_m=offsets[0] + shoulder_along_m * axes[0],  # nothing turns before joint 1
        tool_reach_m=tool_sum_m(tool.x),
        wrist_reach_m=wrist_sum_m(wrist_along),
        wrist_in_tool_m=tip_rotation.T @ (wrist_in_last_link - tip_offset),
    )
