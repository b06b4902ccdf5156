"""Study files: a study's conditions, its order design, its trials per participant and the fields every log carries.

    study: gaze_handover
    conditions:
      - name: gaze-on
        scenario: ../scenarios/handover.yaml      # relative to the study file
        blackboard: {gaze_at_person: true}        # overrides the scenario header's initial values
      - name: gaze-off
        scenario: ../scenarios/handover.yaml
        blackboard: {gaze_at_person: false}
        skills: {arm_speed_rad_s: 0.4}            # overrides the scenario's `skills:` settings
    design: latin_square                          # latin_square (Williams), fixed, or random (with `seed`)
    trials_per_participant: 4
    log_fields: {site: Hamburg, experimenter: null}   # null: given at `study run --field experimenter=AB`
    measures:                                     # the study's own measures (measures.py), beside the report's
      - name: take_latency_s
        from: {cue: utterance, text: "Please take it.", at: start}
        to: {person: person_took}

Read through the hostile-file-safe YAML loader and checked with pydantic like a scenario; every mistake is one
line `file:line:col: field: message`, including those only the scenarios can tell (a blackboard key the scenario
does not have, a value a node reading the key cannot take, a skill setting it cannot take, a measure's event that
no condition's tree can make). Each condition's scenario is loaded and checked too. What is doubtful but possible
(a measure's words that only an operator could say, a scenario's person waiting for words its tree never says) is
kept in `Study.warnings`, lines of the same shape.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from nicol.app.study.measures import MAX_MEASURES, MeasureSpec, check_measures
from nicol.app.study_log import HEADER_FIELDS, RECORD_FIELDS
from nicol.behaviors.scenario import Scenario, load_scenario, override_problems
from nicol.config.errors import ConfigError
from nicol.config.loader import ConfigFileError, ConfigIssue, load_yaml_data, model_from_data, validation_message
from nicol.skills.toolbox import SkillsConfig

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"  # names that become folder names: no separators, no dots
NAME_RULE = "letters, digits, - and _ (at most 64, starting with a letter or digit)"
_NAME = re.compile(NAME_PATTERN)
# Header fields the runner writes itself, and those of every record: a study's log field must not shadow one.
RESERVED_HEADER_FIELDS = frozenset(HEADER_FIELDS) | frozenset(RECORD_FIELDS)
MAX_CONDITIONS = 64
MAX_TRIALS = 1000
MAX_PARTICIPANTS = 10_000


def check_name(value: str, what: str) -> str:
    if not _NAME.fullmatch(value):
        raise ValueError(f"{what} {value!r} cannot name a folder: use {NAME_RULE}")
    return value


class ConditionSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="the condition's name (a folder name: letters, digits, - and _)")
    scenario: str = Field(min_length=1, description="the scenario file, relative to the study file")
    blackboard: dict[str, Any] = Field(default_factory=dict, description="initial blackboard values overridden")
    skills: dict[str, Any] = Field(default_factory=dict, description="the scenario's skill settings overridden")
    description: str = ""

    @field_validator("name")
    @classmethod
    def _name(cls, value: str) -> str:
        return check_name(value, "condition name")


class StudyFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    study: str = Field(description="the study's name (its folder under --out)")
    description: str = ""
    conditions: list[ConditionSpec] = Field(min_length=1, max_length=MAX_CONDITIONS)
    design: Literal["latin_square", "fixed", "random"] = Field(
        "latin_square", description="how each participant's order of conditions is chosen"
    )
    seed: int = Field(0, description="random: the seed the orders are drawn from")
    trials_per_participant: int = Field(ge=1, le=MAX_TRIALS, description="trials in one session")
    participants: list[str] | None = Field(
        None, max_length=MAX_PARTICIPANTS, description="the participant ids, in order (default: the id's number)"
    )
    log_fields: dict[str, str | int | float | bool | None] = Field(
        default_factory=dict, description="fields every log header carries; null: given with `--field NAME=VALUE`"
    )
    measures: list[MeasureSpec] = Field(
        default_factory=list, max_length=MAX_MEASURES, description="times between named events, per trial [s]"
    )

    @field_validator("study")
    @classmethod
    def _study_name(cls, value: str) -> str:
        return check_name(value, "study name")

    @field_validator("participants")
    @classmethod
    def _participant_ids(cls, values: list[str] | None) -> list[str] | None:
        for value in values or []:
            check_name(value, "participant id")
        twice = sorted({value for value in values or [] if (values or []).count(value) > 1})
        if twice:
            raise ValueError(f"participant ids must be unique: {', '.join(twice)} listed twice")
        return values


@dataclass(frozen=True)
class Condition:
    name: str
    scenario_path: Path
    scenario: Scenario
    blackboard: dict[str, Any]
    skills: dict[str, Any]


@dataclass(frozen=True)
class Study:
    """A checked study file, its conditions' scenarios loaded."""

    path: Path
    sha256: str
    spec: StudyFile
    conditions: tuple[Condition, ...]
    warnings: tuple[ConfigIssue, ...] = ()  # `file:line:col: field: message`, doubtful but possible

    @property
    def name(self) -> str:
        return self.spec.study

    @property
    def trials(self) -> int:
        return self.spec.trials_per_participant

    def condition(self, name: str) -> Condition:
        for condition in self.conditions:
            if condition.name == name:
                return condition
        raise ConfigError(
            f"no condition {name!r} (conditions: {', '.join(c.name for c in self.conditions)})", source=str(self.path)
        )

    def log_fields(self, given: dict[str, str]) -> dict[str, Any]:
        """The header fields of a trial's log: the file's values with those given on the command line."""
        unknown = sorted(set(given) - set(self.spec.log_fields))
        if unknown:
            declared = ", ".join(self.spec.log_fields) or "none"
            raise ConfigError(
                f"{unknown[0]!r} is not a log field of the study (log_fields: {declared})", field="--field"
            )
        fields: dict[str, Any] = {**self.spec.log_fields, **given}
        missing = [name for name, value in fields.items() if value is None]
        if missing:
            raise ConfigError(
                f"log field {missing[0]!r} has no value in {self.path}: give it with --field {missing[0]}=VALUE",
                field="--field",
            )
        return fields


def check_participant(participant: str) -> str:
    """A participant id from the command line: it names a folder, so no separators, dots or odd characters."""
    if not _NAME.fullmatch(participant):
        raise ConfigError(f"{participant!r} cannot name a folder: use {NAME_RULE}", field="--participant")
    return participant


def load_study(path: Path, *, backend: str | None = None, capabilities: frozenset[str] | None = None) -> Study:
    """Read and check a study file and each condition's scenario; every mistake in one ConfigFileError."""
    document = load_yaml_data(path)
    if not (isinstance(document.data, dict) and {"study", "conditions"} & set(document.data)):
        issue = ConfigIssue(
            document.source_map.source_name, 1, 1, "", "not a study file (a mapping with `study:` and `conditions:`)"
        )
        raise ConfigFileError([issue])
    spec = model_from_data(document.data, StudyFile, document.source_map)
    where = document.source_map
    issues: list[ConfigIssue] = []
    names = [condition.name for condition in spec.conditions]
    for index, name in enumerate(names):
        if names.index(name) != index:
            issues.append(where.issue(("conditions", index, "name"), f"condition {name!r} is named twice"))
    for name in spec.log_fields:
        if name in RESERVED_HEADER_FIELDS or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name):
            issues.append(
                where.issue(
                    ("log_fields", name),
                    f"{name!r} cannot be a log field (a name of letters, "
                    "digits and _ that the log header does not use itself)",
                )
            )
    conditions: list[Condition] = []
    scenarios: dict[Path, Scenario] = {}  # conditions often share one scenario: each file is loaded once
    for index, item in enumerate(spec.conditions):
        at = ("conditions", index)
        scenario_path = (path.parent / item.scenario) if not Path(item.scenario).is_absolute() else Path(item.scenario)
        if not scenario_path.is_file():
            issues.append(
                where.issue((*at, "scenario"), f"no scenario file {item.scenario!r} (relative to the study file)")
            )
            continue
        scenario = scenarios.get(scenario_path.resolve())
        if scenario is None:
            scenario = load_scenario(scenario_path, backend=backend, capabilities=capabilities)
            scenarios[scenario_path.resolve()] = scenario
        header = scenario.header
        problems = override_problems(scenario, item.blackboard, where.source_name)
        issues.extend(where.issue((*at, "blackboard", problem.key), problem.message) for problem in problems)
        for key in item.skills:
            if key not in SkillsConfig.model_fields:
                issues.append(
                    where.issue(
                        (*at, "skills", key),
                        f"no skill setting {key!r} (settings: {', '.join(SkillsConfig.model_fields)})",
                    )
                )
        if set(item.skills) <= set(SkillsConfig.model_fields):
            try:
                SkillsConfig.model_validate({**header.skills.model_dump(), **item.skills})
            except ValidationError as error:
                for problem in error.errors():
                    key = str(problem["loc"][0]) if problem["loc"] else ""
                    issues.append(where.issue((*at, "skills", key), validation_message(problem)))
        conditions.append(Condition(item.name, scenario_path, scenario, dict(item.blackboard), dict(item.skills)))
    warnings: list[ConfigIssue] = []
    if len(conditions) == len(spec.conditions):  # the measures are checked against every condition's tree
        wrong, warnings = check_measures(spec.measures, list(scenarios.values()), where)
        issues += wrong
    if issues:
        issues.sort(key=lambda issue: (issue.line, issue.column))
        raise ConfigFileError(issues)
    warnings.sort(key=lambda issue: (issue.line, issue.column))
    for scenario in scenarios.values():  # a person waiting for words no tree says: as `check` warns of it
        warnings.extend(scenario.warnings)
    return Study(path, document.sha256, spec, tuple(conditions), tuple(warnings))
