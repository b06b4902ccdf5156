"""The simulated world: grasp and drop, the person, cameras, the face on the head, and bad configuration."""

from __future__ import annotations

import gc
import signal
import sys
from pathlib import Path

import numpy as np
import pybullet
import pytest

from nicol.config.errors import ConfigError
from nicol.config.loader import load_yaml_model
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.world import grasp_object

from .conftest import run_until, small_config


def test_an_object_put_down_on_the_table_is_not_a_drop(robot: SimRobot) -> None:
    robot.world.objects["grasp_object"].was_held_by_robot = True  # as after a release on the table
    robot.clock.advance(1.0)
    assert not any(event.kind == "dropped" for event in robot.world.events)


def test_the_person_grabs_and_pulls_an_object_from_the_table(robot: SimRobot) -> None:
    person = robot.person
    assert person is not None
    target = robot.world.object_pose("grasp_object").position_m
    person.move_hand(target, speed_m_s=1.0)
    run_until(robot, person.hand_arrived, timeout_s=10.0)
    assert person.grab()
    person.pull(0.3)
    run_until(robot, person.hand_arrived, timeout_s=10.0)
    assert robot.world.object_pose("grasp_object").position_m[0] > target[0] + 0.15
    assert [e.kind for e in robot.world.events if e.kind.startswith("person")] == ["person_grabbed", "person_took"]


def _colour_mask(image: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 60) -> np.ndarray:
    return np.asarray(np.all(np.abs(image.astype(int) - np.array(rgb)) < tolerance, axis=2), dtype=bool)


def _centroid(mask: np.ndarray) -> np.ndarray:
    rows, columns = np.nonzero(mask)
    return np.array([columns.mean(), rows.mean()])


@pytest.mark.parametrize("camera", ["left_eye", "table"])
def test_a_snapshot_shows_the_table_and_the_object_where_it_stands(camera: str) -> None:
    seen = []
    for xy in ((0.45, -0.25), (0.7, -0.45)):
        config = small_config(objects=[grasp_object(xy)])
        with SimRobot(config) as robot:
            image = robot.camera(camera).capture()
        assert (
            image.shape == (config.cameras.left_eye.height_px, config.cameras.left_eye.width_px, 3) or camera == "table"
        )
        table = _colour_mask(image, (221, 219, 210), tolerance=25)
        red = _colour_mask(image, (217, 26, 26)) & (image[:, :, 0] > 120) & (image[:, :, 1] < 90)
        blue = _colour_mask(image, (26, 64, 217)) & (image[:, :, 2] > 120) & (image[:, :, 0] < 90)
        assert table.mean() > 0.2, "the table top should fill a good part of the picture"
        assert red.sum() >= 3 and blue.sum() >= 3, "both halves of the object should be visible"
        seen.append(_centroid(red | blue))
    assert np.linalg.norm(seen[0] - seen[1]) > 5, "moving the object moves it in the picture"


def test_an_empty_table_shows_no_object() -> None:
    with SimRobot(small_config(objects=[])) as robot:
        image = robot.camera("left_eye").capture()
    red = (image[:, :, 0] > 150) & (image[:, :, 1] < 80) & (image[:, :, 2] < 80)
    assert red.sum() == 0


@pytest.mark.parametrize(
    ("yaml_text", "expected"),
    [
        ("objects:\n  - name: cup\n    shape: sphere\n    position_xy_m: [0.5, 0.0]\n", ":3:5: objects[0].shape"),
        (
            "objects:\n  - name: cup\n    shape: cylinder\n    radius_m: 0.03\n    height_m: 0.1\n"
            "    position_xy_m: [1.4, 0.0]\n",
            "off the table",
        ),
        ("speed_caps:\n  arm_speed_rad_s: -0.5\n", ":2:3: speed_caps.arm_speed_rad_s"),
    ],
)
def test_bad_configuration_is_refused_naming_the_field(tmp_path: Path, yaml_text: str, expected: str) -> None:
    path = tmp_path / "sim.yaml"
    path.write_text(yaml_text)
    with pytest.raises(ConfigError) as caught:
        load_yaml_model(path, SimConfig)
    assert expected in str(caught.value)
    assert str(path) in str(caught.value)


def test_the_person_hears_a_phrase_whatever_the_punctuation_but_only_its_own_words() -> None:
    from nicol.hardware.world import PersonConfig, PersonStep

    script = [
        PersonStep(action="wait", robot_says="here you are please"),
        PersonStep(action="wait", robot_says="take it"),
    ]
    with SimRobot(small_config(person=PersonConfig(script=script))) as robot:
        robot.world.emit("robot_said", "speaker", "Here you are, please take the cup.")
        robot.clock.advance(0.1)
        steps = [event.kind for event in robot.world.events if event.kind.startswith("person_step")]
        assert steps == ["person_step", "person_step_done"]  # the first heard; `take it` is not `take the cup`
        robot.world.emit("robot_said", "speaker", "Please TAKE it!")
        robot.clock.advance(0.1)
        steps = [event.kind for event in robot.world.events if event.kind.startswith("person_step")]
        assert steps == ["person_step", "person_step_done"] * 2


def test_a_pull_goes_at_its_step_s_speed(robot: SimRobot) -> None:
    person = robot.person
    assert person is not None
    person.move_hand((0.8, -0.3, 1.0), speed_m_s=1.0)
    run_until(robot, person.hand_arrived)
    start = person.hand_position_m.copy()
    person.pull(0.3, speed_m_s=1.0)  # the person's own speed is 0.35 m/s
    robot.clock.advance(0.1)
    assert float(np.linalg.norm(person.hand_position_m - start)) == pytest.approx(0.1, abs=0.01)


def test_a_ctrl_c_while_the_bullet_client_connects_leaves_no_half_made_client(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Ctrl-C landing inside pybullet's connect used to leave a BulletClient without its id, whose `__del__` printed
    `Exception ignored in BulletClient.__del__ ... AttributeError` when it was collected."""
    real_connect = pybullet.connect
    clients: list[int] = []

    def connect_while_ctrl_c_is_pressed(*args: object, **kwargs: object) -> int:
        signal.raise_signal(signal.SIGINT)
        clients.append(real_connect(*args, **kwargs))
        return clients[-1]

    unraisable: list[object] = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    monkeypatch.setattr(pybullet, "connect", connect_while_ctrl_c_is_pressed)
    with pytest.raises(KeyboardInterrupt):
        SimWorld(small_config())
    gc.collect()
    assert unraisable == []
    assert len(clients) == 1 and not pybullet.isConnected(physicsClientId=clients[0])  # the whole client let go
