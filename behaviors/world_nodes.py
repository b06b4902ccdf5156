"""Nodes about the objects a scenario declares: does an object still stand on the table?

They read `Robot.object_states()`, which a backend that tracks objects (the simulator) fills; the nodes need the
`object_tracking` capability, so a scenario using them is refused before it runs on a robot that cannot tell.
"""

from __future__ import annotations

from py_trees.common import Status

from nicol.behaviors.leaf import ParamsNode
from nicol.behaviors.specs import NodeParams, NodeSpec, ObjectNameOrKey, ParamValues, leaf_spec, world_object_field
from nicol.hardware.interfaces import ObjectState

OBJECT_TRACKING = "object_tracking"


class OnTableParams(NodeParams):
    object: ObjectNameOrKey = world_object_field(..., "a declared object (world.objects), or `$key`")


class OnTableValues(ParamValues):
    object: str


class OnTable(ParamsNode[OnTableParams, OnTableValues]):
    """Succeed when the object stands upright on the table top (a condition); the reason says why not.

    Why not, in the feedback: held by a hand, off the table, tipped over, or not an object this backend knows.
    A condition answers on its first tick, so it fits a `guard`, an `if` or a `check` after a placing move.
    """

    def check(self, values: OnTableValues) -> tuple[Status, str]:
        name = values.object
        standing, reason = judge_on_table(name, self.context.robot.object_states().get(name))
        return (Status.SUCCESS if standing else Status.FAILURE), reason


def judge_on_table(name: str, state: ObjectState | None) -> tuple[bool, str]:
    """Whether an object stands upright on the table, and the words that say so or say why not."""
    if state is None:
        return False, f"{name} is unknown to this backend"
    x, y, z = state.position_m
    where = f"at x {x:.2f} y {y:.2f} z {z:.2f} m"
    if state.held_by is not None:
        return False, f"{name} is held by the {state.held_by} hand"
    if not state.on_table:
        return False, f"{name} is off the table ({where})"
    if not state.upright:
        return False, f"{name} has tipped over ({where})"
    return True, f"{name} stands on the table ({where})"


NODE_SPECS: tuple[NodeSpec, ...] = (
    leaf_spec("on_table", OnTable, OnTableParams, requires=frozenset({OBJECT_TRACKING}), shorthand="object"),
)
