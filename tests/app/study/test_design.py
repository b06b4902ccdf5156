"""Order designs: Williams latin squares balance position and carry-over; every order is a pure function."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.study.design import participant_number, trial_order, williams_rows
from nicol.app.study.spec import load_study
from nicol.config.errors import ConfigError

SCENARIO = "scenario: tiny\nblackboard: {flag: true}\ntree: {wait: 0.1}\n"


def _study(
    tmp_path: Path, conditions: int, design: str = "latin_square", trials: int | None = None, extra: str = ""
) -> Path:
    (tmp_path / "tiny.yaml").write_text(SCENARIO, encoding="utf-8")
    listed = "".join(f"  - {{name: c{index}, scenario: tiny.yaml}}\n" for index in range(conditions))
    text = f"study: s\nconditions:\n{listed}design: {design}\ntrials_per_participant: {trials or conditions}\n{extra}"
    path = tmp_path / "study.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("count", [2, 3, 4, 5, 6])
def test_williams_rows_put_each_condition_at_each_position_and_after_each_other_equally(count: int) -> None:
    rows = williams_rows(count)
    assert len(rows) == (count if count % 2 == 0 else 2 * count)
    for row in rows:
        assert sorted(row) == list(range(count))
    for position in range(count):
        column = [row[position] for row in rows]
        assert all(column.count(item) == len(rows) // count for item in range(count))
    pairs = [(row[index], row[index + 1]) for row in rows for index in range(count - 1)]
    expected = len(rows) // count
    for first in range(count):
        for second in range(count):
            if first != second:
                assert pairs.count((first, second)) == expected, (first, second)


def test_a_participant_always_gets_the_same_order_and_the_orders_balance(tmp_path: Path) -> None:
    study = load_study(_study(tmp_path, 2))
    assert trial_order(study, "P01") == ["c0", "c1"] == trial_order(study, "P01")
    assert trial_order(study, "P02") == ["c1", "c0"]
    assert trial_order(study, "P03") == ["c0", "c1"]
    firsts = [trial_order(study, f"P{number:02d}")[0] for number in range(1, 9)]
    assert firsts.count("c0") == firsts.count("c1") == 4


def test_more_trials_than_conditions_repeat_the_order(tmp_path: Path) -> None:
    study = load_study(_study(tmp_path, 3, trials=7))
    order = trial_order(study, "P02")
    assert len(order) == 7 and order[:3] == order[3:6] and order[6] == order[0]


def test_fixed_is_the_files_order_for_everyone(tmp_path: Path) -> None:
    study = load_study(_study(tmp_path, 3, design="fixed"))
    assert trial_order(study, "P01") == trial_order(study, "someone") == ["c0", "c1", "c2"]


def test_random_depends_on_the_seed_and_the_participant_only(tmp_path: Path) -> None:
    study = load_study(_study(tmp_path, 5, design="random", trials=10, extra="seed: 4\n"))
    order = trial_order(study, "anna")
    assert order == trial_order(load_study(study.path), "anna")
    assert sorted(order[:5]) == sorted(order[5:]) == ["c0", "c1", "c2", "c3", "c4"]
    others = {tuple(trial_order(study, f"x{number}")) for number in range(12)}
    assert len(others) > 3
    (tmp_path / "other").mkdir()
    reseeded = load_study(_study(tmp_path / "other", 5, design="random", trials=10, extra="seed: 5\n"))
    assert any(trial_order(reseeded, f"x{number}") != trial_order(study, f"x{number}") for number in range(5))


def test_a_declared_participant_list_numbers_the_participants(tmp_path: Path) -> None:
    study = load_study(_study(tmp_path, 2, extra="participants: [zoe, adam]\n"))
    assert participant_number(study, "zoe") == 0 and participant_number(study, "adam") == 1
    assert trial_order(study, "adam") == ["c1", "c0"]
    with pytest.raises(ConfigError, match="'bob' is not a participant"):
        trial_order(study, "bob")


def test_a_latin_square_needs_a_number_in_the_id_without_a_list(tmp_path: Path) -> None:
    study = load_study(_study(tmp_path, 2))
    with pytest.raises(ConfigError, match="does not end with a number"):
        trial_order(study, "anna")
