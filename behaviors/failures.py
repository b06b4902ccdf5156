"""Why a tree failed: the chain of failed nodes from the root down to the one that failed for its own reason.

One home for the walk, so the run's summary and the live view blame the same node.
"""

from __future__ import annotations

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status


def failure_cause(root: Behaviour) -> Behaviour:
    """The node whose failure made `root` fail: down the chain of failed children that caused each parent's.

    py_trees keeps the child a composite ended on (`current_child`: a sequence's failing child, a selector's last,
    a parallel's failing one); a decorator's is its child. The walk stops at a node that failed for a reason of
    its own (a leaf, a timeout whose child was interrupted, an inverter of a success), so failures that an earlier
    selector recovered from, or that an earlier round of a loop left, are never blamed.
    """
    return failure_chain(root)[-1]


def failure_chain(root: Behaviour) -> list[Behaviour]:
    """`root`, then each failed child that caused its parent's failure, down to the one that failed by itself."""
    chain = [root]
    while chain[-1].status is Status.FAILURE:
        node = chain[-1]
        cause: Behaviour | None
        if isinstance(node, py_trees.decorators.Decorator):
            cause = node.decorated
        elif isinstance(node, py_trees.composites.Composite):
            cause = node.current_child
        else:
            cause = None
        if cause is None or cause.status is not Status.FAILURE:
            break
        chain.append(cause)
    return chain
