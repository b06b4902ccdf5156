"""Decision points a person at the operator console answers: `ask_operator`.

The node waits, on the robot's clock, for the operator's choice among its options and writes it to the blackboard;
when nobody answers within `timeout_s` it takes its `default` (and says so in the log), so a scenario run without
a console, or a test that never answers, goes on the same way every time. The runner hands an answer to the node
between ticks (`ScenarioRun.choose`), never from another thread.
"""

from __future__ import annotations

from typing import Annotated, Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status
from pydantic import Field, ValidationInfo, field_validator

from nicol.behaviors.leaf import ContextNode
from nicol.behaviors.specs import (
    BLACKBOARD_REF,
    NodeParams,
    NodeSpec,
    Param,
    ParamValues,
    PositiveNumberOrKey,
    Text,
    leaf_spec,
    output_key,
)
from nicol.config.errors import NicolError


class OperatorError(NicolError):
    """An operator action that does not apply now (no open decision, an option not offered): one line."""


OptionText = Annotated[str, Field(min_length=1, pattern=r"\S")]
OptionsOrKey = Annotated[
    list[str] | str, Param(Annotated[list[OptionText], Field(min_length=1)], "a list of options (texts)")
]
DefaultOrKey = Annotated[str, Param(str, "one of the options")]


def option_problem(options: list[str], default: str | None) -> str | None:
    """Why options and a default do not make a decision (repeated options, a default not offered), or None."""
    repeated = sorted({option for option in options if options.count(option) > 1})
    if repeated:
        return f"options repeat {', '.join(map(repr, repeated))}"
    if default is not None and default not in options:
        return f"default {default!r} is not one of the options ({', '.join(options)})"
    return None


class AskOperatorParams(NodeParams):
    question: Text = Field(min_length=1, description="what the operator is asked; `${key}` in it is filled in")
    options: OptionsOrKey = Field(description="the answers offered: distinct, non-empty texts (or `$key`)")
    output: str = output_key("answer", "blackboard key the chosen option is written to")
    timeout_s: PositiveNumberOrKey = Field(20.0, description="how long to wait on the robot's clock [s]")
    default: DefaultOrKey | None = Field(
        None, description="taken when nobody answers in time: one of the options (left out: the first)"
    )

    @field_validator("options")
    @classmethod
    def _distinct(cls, options: list[str] | str) -> list[str] | str:
        if isinstance(options, list) and (problem := option_problem(options, None)) is not None:
            raise ValueError(problem)
        return options

    @field_validator("default")
    @classmethod
    def _one_of_options(cls, default: str | None, info: ValidationInfo) -> str | None:
        if default is None or BLACKBOARD_REF.match(default):
            return default
        if "options" not in info.data:
            raise ValueError("cannot be checked: the options are missing or wrong")
        options = info.data["options"]
        if isinstance(options, list) and default not in options:
            raise ValueError(f"{default!r} is not one of the options ({', '.join(options)})")
        return default


class AskOperatorValues(ParamValues):
    question: str
    options: list[str]
    output: str
    timeout_s: float
    default: str | None


class AskOperator(ContextNode[AskOperatorParams, AskOperatorValues]):
    """Ask the operator at the console a question; writes the chosen option to `output` (the default when nobody
    answers within `timeout_s` on the robot's clock, so a run without a console goes on by itself).

    The decision opens when the node starts and is answered through the console, its API or `ScenarioRun.choose`.
    """

    node_type = "leaf"

    def __init__(self, label: str, params: AskOperatorParams) -> None:
        super().__init__(label)
        self.params = params
        self.question = params.question
        self.options: list[str] = []
        self.default = ""
        self.deadline_s = 0.0
        self._answer: str | None = None
        self.is_open = False

    def initialise(self) -> None:
        self._answer = None
        self.is_open = False
        values = self.resolve_parameters()
        if values is None:
            return
        self.question = values.question
        options, default = list(values.options), values.default
        problem = option_problem(options, default)
        if problem is not None:  # options or default from the blackboard that do not fit
            self.refused = f"{self.name}: {problem}"
            return
        self.options, self.default = options, options[0] if default is None else default
        timeout_s = values.timeout_s
        self.deadline_s = self.context.now_s() + timeout_s
        self.is_open = True
        self.context.events.record(
            "decision",
            node=self.name,
            state="open",
            question=self.question,
            options=self.options,
            default=self.default,
            timeout_s=timeout_s,
            output=self.params.output,
        )

    def answer(self, option: str) -> None:
        """The operator's choice, taken at this node's next tick; OperatorError when it cannot be."""
        if not self.is_open or self.status is not Status.RUNNING:
            raise OperatorError(f"{self.name} is not waiting for an answer")
        if option not in self.options:
            raise OperatorError(f"{option!r} is not an option of {self.name} ({', '.join(self.options)})")
        self._answer = option

    def update(self) -> Status:
        if self.refused is not None:
            self.feedback_message = self.refused
            return Status.FAILURE
        if self._answer is not None:
            return self._close(self._answer, "operator")
        left_s = self.deadline_s - self.context.now_s()
        if left_s <= 1e-9:
            return self._close(self.default, "default")
        self.feedback_message = f"waiting for the operator ({left_s:.1f} s left): {self.question}"
        return Status.RUNNING

    def _close(self, option: str, source: str) -> Status:
        self.is_open = False
        self.context.blackboard.set(self.params.output, option)
        self.context.events.record(
            "decision",
            node=self.name,
            state="answered",
            question=self.question,
            option=option,
            source=source,
            output=self.params.output,
        )
        self.feedback_message = f"{option} ({'the operator' if source == 'operator' else 'nobody answered: default'})"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if self.is_open and new_status is not Status.SUCCESS:
            self.is_open = False
            self.context.events.record(
                "decision",
                node=self.name,
                state="closed",
                question=self.question,
                reason=f"ended {new_status.value} before an answer",
            )


NODE_SPECS: tuple[NodeSpec, ...] = (leaf_spec("ask_operator", AskOperator, AskOperatorParams),)


def open_decision(root: Behaviour) -> AskOperator | None:
    """The decision the operator can answer now: the first running `ask_operator` in the tree."""
    for node in root.iterate():
        if isinstance(node, AskOperator) and node.is_open and node.status is Status.RUNNING:
            return node
    return None


def decision_view(node: AskOperator | None) -> dict[str, Any] | None:
    if node is None:
        return None
    return {
        "node": node.name,
        "question": node.question,
        "options": node.options,
        "default": node.default,
        "deadline_s": round(node.deadline_s, 3),
    }
