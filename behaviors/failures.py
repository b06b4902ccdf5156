"""Why a tree failed: the chain of failed nodes from the root down to the one the failure is blamed on.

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
    """The node `root`'s failure is blamed on: the last node of `failure_chain`."""
    return failure_chain(root)[-1]


def failure_chain(root: Behaviour) -> list[Behaviour]:
    """`root`, then each failed child that caused its parent's failure, down to the node that failed by itself.

    The plain rule follows the failure nobody recovered from: py_trees keeps the child a composite ended on
    (`current_child`: a sequence's failing child, a selector's last, a parallel's failing one); a decorator's is
    its child. The walk stops at a node that failed for a reason of its own (a leaf, a timeout whose child was
    interrupted, an inverter of a success), so failures that an earlier selector recovered from, or that an
    earlier round of a loop left, are never blamed.

    One exception names the first error of the causal chain rather than its last symptom: when a node moved on
    from a failed child in the activation that failed (a selector to its next branch, an `if` to `else` after its
    condition failed, a guard stopped by its condition) and that child's own chain ended at a node whose
    parameters were refused (a `$key` holding what it cannot take: its `refused` reason), the blame goes there,
    to the first such child in order. A bad value that sent a selector down its fallback is the cause; the
    fallback's last leaf only its symptom.
    """
    chain = [root]
    if root.status is not Status.FAILURE:
        return chain
    ended_on = _ended_on(root)
    for moved_on in _moved_on(root, ended_on):
        if _refused(moved_on[-1]):
            return chain + moved_on
    if ended_on is None:
        return chain
    return chain + failure_chain(ended_on)


def _ended_on(node: Behaviour) -> Behaviour | None:
    """The failed child `node`'s own failure came from; None when it failed by itself."""
    cause: Behaviour | None = None
    if isinstance(node, py_trees.decorators.Decorator):
        cause = node.decorated
    elif isinstance(node, py_trees.composites.Composite):
        cause = node.current_child
    return cause if cause is not None and cause.status is Status.FAILURE else None


def _moved_on(node: Behaviour, ended_on: Behaviour | None) -> list[list[Behaviour]]:
    """The chains of causes of the failed children `node` went on from, in order.

    A selector of the project's keeps them as each child failed (`failed_branches`: py_trees marks them
    interrupted afterwards); an `if` and a guard keep their failed `condition`.
    """
    kept: list[list[Behaviour]] | None = getattr(node, "failed_branches", None)
    if kept is not None:
        return [found for found in kept if found[0] is not ended_on]
    condition = getattr(node, "condition", None)
    if isinstance(condition, Behaviour) and condition is not ended_on and condition.status is Status.FAILURE:
        return [failure_chain(condition)]
    return []


def _refused(node: Behaviour) -> bool:
    """Whether the node failed because a parameter's value was refused (a ContextNode records why)."""
    return bool(getattr(node, "refused", None))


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
