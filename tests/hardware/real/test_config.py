"""The robot configuration file: the example is NICOL's defaults, and every mistake points at its line."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.config.errors import ConfigError
from nicol.config.loader import ConfigFileError
from nicol.hardware.model.camera import EyeModel, PinholeIntrinsics, PoseOnHead
from nicol.hardware.real.config import (
    BusConfig,
    CameraDeviceConfig,
    RobotConfig,
    default_robot_config,
    example_config_text,
    load_robot_config,
    validate_robot_config,
)
from nicol.hardware.sim.config import CamerasConfig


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


def _with_eyes() -> str:
    """The example with its commented eye cameras taken in."""
    lines = example_config_text().replace("cameras: {}\n", "", 1).splitlines()
    return "\n".join(line[2:] if line == "# cameras:" or line.startswith("#   ") else line for line in lines) + "\n"


def test_the_example_eyes_give_their_camera_data() -> None:
    config = load_robot_config(_with_eyes(), source_name="robot.yaml")
    left = config.cameras["left_eye"]
    model = left.camera_model("left_eye")
    assert model.lens is not None and model.lens.fx_px == 612.7 and model.resolution_px == (4096, 2160)
    assert model.view == PinholeIntrinsics.from_fov(640, 480, 2.5)  # the rectified view, looking along the axis
    assert model.pose_on_head == PoseOnHead((0.111, 0.0465, 0.0985), (-1.5707963, 0.0, -1.5707963))
    right = config.cameras["right_eye"].camera_model("right_eye", (2048, 1080))  # the device gave half the size
    assert right.lens is not None and right.lens.fx_px == pytest.approx(306.35) and right.lens.cx_px == 1023.5
    assert right.view.width_px == 640  # the view is what every reader works on, whatever the sensor gives
    assert right.pose_on_head == EyeModel().model_pose_on_head("right_eye")  # pose_on_head left out


def test_a_camera_whose_data_is_known_gives_the_driver_that_data() -> None:
    """The simulator's fisheye eye as a device configuration (the emulated robot's): the driver's model is the sim's."""
    eye = CamerasConfig(eyes="fisheye", fisheye_resolution_px=(1024, 540)).eye_model("right_eye", EyeModel())
    config = CameraDeviceConfig.of_model("sim:right_eye", eye, fps=15.0)
    assert (config.width_px, config.height_px, config.fps) == (1024, 540, 15.0)
    assert config.camera_model("right_eye") == eye


@pytest.mark.parametrize(
    ("old", "new", "at", "expected"),
    [
        ("{fx_px: 612.7,", "{fx_px: -612.7,", "-612.7", "cameras.left_eye.lens.fx_px: Input should be greater than 0"),
        ("k4: 0.0}\n    pose", "k5: 0.0}\n    pose", "k5", "cameras.left_eye.lens.k5: unknown key 'k5'"),
        ("cx_px: 2047.5", "cx_px: 5047.5", "5047.5", "cameras.left_eye.lens: the principal point (5047.5, 1079.5) px"),
        (
            "[0.111, 0.0465,",
            "[1.111, 0.0465,",
            "1.111",
            "cameras.left_eye.pose_on_head.translation_m: a camera on the head sits within 0.5 m",
        ),
        ("horizontal_fov_rad: 2.5}", "horizontal_fov_rad: 3.5}", "3.5", "left_eye.rectified.horizontal_fov_rad: Input"),
        ("  left_eye:\n", "  table:\n", "0.0465, 0.0985", "cameras.table.pose_on_head: only an eye camera"),
    ],
)
def test_a_bad_camera_field_is_one_line_with_its_place(old: str, new: str, at: str, expected: str) -> None:
    text = _with_eyes()
    assert old in text, old
    text = text.replace(old, new, 1)
    with pytest.raises(ConfigFileError) as caught:
        load_robot_config(text, source_name="robot.yaml")
    message = str(caught.value)
    assert expected in message, message
    assert message.startswith(f"robot.yaml:{_line_of(text, at)}:") and len(message.strip().splitlines()) == 1
