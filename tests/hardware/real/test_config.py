"""The robot configuration file: the example is NICOL's defaults, and every mistake points at its line."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.config.errors import ConfigError
from nicol.config.loader import ConfigFileError
from nicol.hardware.real.config import (
    BusConfig,
    RobotConfig,
    default_robot_config,
    example_config_text,
    load_robot_config,
    validate_robot_config,
)


def test_the_example_file_is_the_default() -> None:
    assert load_robot_config(example_config_text(), source_name="robot.example.yaml") == default_robot_config()


def test_defaults_follow_the_facts() -> None:
    config = default_robot_config()
    right = config.arms["right"].joints
    assert [joint.model for joint in right[:6]] == ["PH54-200-S500-R"] * 2 + ["PH54-100-S500-R"] * 2 + [
        "PH42-020-S300-R"
    ] * 2
    assert [(joint.bus, joint.id) for joint in right[6:]] == [("right_hand", 32), ("right_hand", 33)]
    assert [dof.id for dof in config.hands["left"].dofs] == [44, 45, 46, 47, 48]
    assert [(joint.model, joint.id) for joint in config.head.joints] == [("MX-64-2.0", 19), ("MX-64-2.0", 20)]
    assert all(bus.baud_rate == 1_000_000 for bus in config.buses.values())


def _edited(old: str, new: str) -> str:
    text = example_config_text()
    assert old in text, old
    return text.replace(old, new, 1)


def _line_of(text: str, fragment: str) -> int:
    return next(number for number, line in enumerate(text.splitlines(), start=1) if fragment in line)


def test_unknown_model_names_file_line_and_field() -> None:
    text = _edited("id: 3, model: PH54-100-S500-R", "id: 3, model: PH54-100")
    with pytest.raises(ConfigFileError) as caught:
        load_robot_config(text, source_name="robot.yaml")
    message = str(caught.value)
    assert f"robot.yaml:{_line_of(text, 'model: PH54-100,')}:" in message
    assert "arms.right.joints[2].model: unknown motor model 'PH54-100'" in message


def test_a_bus_that_is_not_defined() -> None:
    text = _edited("{name: r_joint7, bus: right_hand", "{name: r_joint7, bus: right_hnd")
    with pytest.raises(ConfigFileError, match=r"arms.right.joints\[6\].bus: no bus named 'right_hnd'") as caught:
        load_robot_config(text, source_name="robot.yaml")
    assert caught.value.line == _line_of(text, "right_hnd")


def test_an_id_used_twice_on_one_bus() -> None:
    text = _edited("{name: index, bus: right_hand, id: 36", "{name: index, bus: right_hand, id: 35")
    with pytest.raises(ConfigFileError, match=r"hands.right.dofs\[2\].id: ID 35 on bus 'right_hand' is already used"):
        load_robot_config(text, source_name="robot.yaml")


def test_a_hand_split_over_two_buses() -> None:
    text = _edited("{name: middle, bus: left_hand", "{name: middle, bus: right_hand")
    with pytest.raises(ConfigFileError, match=r"hands.left.dofs\[3\].bus: all five DoF of a hand are on one bus"):
        load_robot_config(text, source_name="robot.yaml")


def test_joints_in_the_wrong_order_and_bad_values() -> None:
    text = _edited("{name: l_joint2,", "{name: l_joint9,")
    text = text.replace("baud_rate: 1000000", "baud_rate: 1234", 1).replace("direction: 1}", "direction: 2}", 1)
    with pytest.raises(ConfigFileError) as caught:
        load_robot_config(text, source_name="robot.yaml")
    message = str(caught.value)
    assert "buses.right_arm.baud_rate: baud rate must be one of" in message
    assert "arms.right.joints[0].direction" in message
    assert len(caught.value.issues) >= 2


def test_cross_checks_after_the_fields() -> None:
    text = _edited("{name: l_joint2,", "{name: l_joint9,")
    with pytest.raises(ConfigFileError, match=r"arms.left.joints\[1\].name: expected 'l_joint2' here"):
        load_robot_config(text, source_name="robot.yaml")


def test_a_missing_file_and_a_config_built_in_code(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_robot_config(tmp_path / "robot.yaml")
    config = default_robot_config()
    twice = config.model_copy(update={"buses": {**config.buses, "head": BusConfig(port="/dev/ttyUSB0")}})
    with pytest.raises(ConfigError, match="port /dev/ttyUSB0 is already bus 'right_arm'"):
        validate_robot_config(twice)
    assert isinstance(validate_robot_config(config), RobotConfig)
