"""Why a tree failed: the chain of failed nodes from the root down to the one that failed for its own reason.

One home for the walk, so the run's summary, the live view, the log's status records and the console blame the
same node, in the same words (`failure_reason`): the project's nodes say why they failed; py_trees' own decorators
and composites narrate their bookkeeping in their feedback ("success -> failure", "[status: 0 failure from 2]"),
which is never shown, as their failure is explained by the node below them that failed.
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


def _from_py_trees(node: Behaviour) -> bool:
    """Whether the node's `update` is py_trees' own (a subclass may inherit it), whose feedback narrates its
    bookkeeping rather than the scenario."""
    return str(type(node).update.__module__).startswith("py_trees")


def failure_reason(node: Behaviour) -> str:
    """Why a node failed, in the words of the nearest project node on its chain of causes (itself or below)."""
    chain = failure_chain(node)
    for cause in chain:
        if not _from_py_trees(cause) and cause.feedback_message:
            return str(cause.feedback_message)
    blamed = chain[-1]
    if isinstance(blamed, py_trees.decorators.Inverter):
        return f"{blamed.decorated.name} succeeded (inverted)"
    return ""
