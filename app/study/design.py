"""Order designs: which condition each of a participant's trials runs, a pure function of the study and the id.

- `latin_square`: a Williams design. For n conditions its rows are orders in which every condition comes at
  every position once and follows every other condition once (first-order carry-over balanced); n rows for an
  even n, 2n (each row and its reverse) for an odd n. Participant i takes row i mod rows.
- `fixed`: the file's order for everyone.
- `random`: a permutation drawn from (the study's seed, the participant id), the same for the same pair.

Trials beyond the number of conditions repeat the participant's order block by block (random: a fresh permutation
per block). The participant's number i is their index in the study's `participants` list when the study has one,
else the number the id ends with, less one (P01 -> 0, P07 -> 6), so P01..Pn fill the rows in turn.
"""

from __future__ import annotations

import hashlib
import re

import numpy as np

from nicol.app.study.spec import Study
from nicol.config.errors import ConfigError


def williams_rows(count: int) -> list[list[int]]:
    """The rows of a Williams design for `count` conditions (indices)."""
    if count < 1:
        raise ValueError("a design needs at least one condition")
    first: list[int] = [0]
    low, high = 1, count - 1
    while len(first) < count:
        first.append(low)
        low += 1
        if len(first) < count:
            first.append(high)
            high -= 1
    rows = [[(item + shift) % count for item in first] for shift in range(count)]
    if count % 2 == 1 and count > 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def participant_number(study: Study, participant: str) -> int:
    """The participant's 0-based number: index in the declared list, else the id's trailing number less one."""
    declared = study.spec.participants
    if declared is not None:
        if participant not in declared:
            shown = ", ".join(declared[:5]) + (", ..." if len(declared) > 5 else "")
            raise ConfigError(f"{participant!r} is not a participant of {study.name} ({shown})", field="--participant")
        return declared.index(participant)
    found = re.search(r"(\d+)$", participant)
    if found is None:
        raise ConfigError(
            f"{participant!r} does not end with a number, and {study.name} lists no `participants` to number it by",
            field="--participant",
        )
    return max(0, int(found.group(1)) - 1)


def trial_order(study: Study, participant: str) -> list[str]:
    """The condition of each of the participant's trials, in order."""
    if study.spec.participants is not None:
        participant_number(study, participant)  # an id the study does not list is refused in every design
    names = [condition.name for condition in study.conditions]
    count = len(names)
    design = study.spec.design
    blocks = -(-study.trials // count)
    order: list[int] = []
    if design == "fixed":
        order = list(range(count)) * blocks
    elif design == "latin_square":
        rows = williams_rows(count)
        order = rows[participant_number(study, participant) % len(rows)] * blocks
    else:
        digest = hashlib.sha256(participant.encode("utf-8")).digest()
        rng = np.random.default_rng([study.spec.seed, int.from_bytes(digest[:8], "big")])
        for _ in range(blocks):
            order.extend(int(item) for item in rng.permutation(count))
    return [names[index] for index in order[: study.trials]]
