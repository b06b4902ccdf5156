"""`nicol-app camera calibrate | extrinsics | capture` on simulated pictures: the fragments they write load through the
robot configuration's own model, and every bad input is one line."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from nicol.app.cli import main
from nicol.hardware.real.config import example_config_text, load_robot_config
from nicol.lab.camera_bench import HeadPictures, pose_errors, render_board_views, render_head_views, sim_eye_lens

RESOLUTION_PX = (1024, 540)
BOARD_ARGS = ["--board", "9x6", "--square-mm", "30"]


def _save(path: Path, rgb: np.ndarray) -> Path:
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


@pytest.fixture(scope="module")
def board_pictures(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("board")
    return [_save(folder / name, frame) for name, frame in render_board_views(6, RESOLUTION_PX, seed=4)]


@pytest.fixture(scope="module")
def head_pictures(tmp_path_factory: pytest.TempPathFactory) -> tuple[HeadPictures, list[Path]]:
    folder = tmp_path_factory.mktemp("head")
    pictures = render_head_views(((0.0, 0.9), (0.25, 0.85), (-0.2, 0.95), (0.1, 0.7), (-0.1, 1.1)), RESOLUTION_PX)
    return pictures, [_save(folder / name, frame) for name, frame in pictures.frames]


def _robot_yaml(tmp_path: Path, fragments: list[Path], device: str = "/dev/video0") -> Path:
    """The example robot file with a left eye: its device, and each fragment's entries under it."""
    entry = [f"  left_eye:\n    device: {device}\n"]
    for fragment in fragments:
        lines = [line for line in fragment.read_text(encoding="utf-8").splitlines() if not line.startswith("#")]
        assert lines[:2] == ["cameras:", "  left_eye:"], lines[:2]
        entry += [line + "\n" for line in lines[2:]]
    text = example_config_text().replace("cameras: {}\n", "cameras:\n" + "".join(entry), 1)
    path = tmp_path / "robot.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


def test_calibrate_writes_the_lens_as_robot_yaml_reads_it(
    board_pictures: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "lens.yaml"
    assert main(["camera", "calibrate", *BOARD_ARGS, "--out", str(out), *map(str, board_pictures)]) == 0
    captured = capsys.readouterr()
    assert "reprojection" in captured.out and captured.err == ""
    config = load_robot_config(_robot_yaml(tmp_path, [out]))
    camera = config.cameras["left_eye"]
    assert (camera.width_px, camera.height_px) == RESOLUTION_PX and camera.lens is not None
    truth = sim_eye_lens(RESOLUTION_PX)
    assert camera.lens.fx_px == pytest.approx(truth.fx_px, rel=0.01)
    assert camera.lens.cy_px == pytest.approx(truth.cy_px, abs=2.0)
    assert camera.camera_model("left_eye").lens == camera.lens.lens()


def test_bad_pictures_are_one_line_each_and_the_rest_are_used(
    board_pictures: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = tmp_path / "notes.png"
    text.write_text("not a picture", encoding="utf-8")
    small = _save(tmp_path / "small.png", np.zeros((100, 200, 3), dtype=np.uint8))
    blank = _save(tmp_path / "blank.png", np.full((540, 1024, 3), 180, dtype=np.uint8))
    missing = tmp_path / "missing.png"
    bad = [text, small, blank, missing]
    assert main(["camera", "calibrate", *BOARD_ARGS, *map(str, [*board_pictures, *bad])]) == 0
    captured = capsys.readouterr()
    errors = _lines(captured.err)
    assert len(errors) == 4, errors
    assert f"{text}: not used: not a picture" in errors[0]
    assert f"{missing}: not used: no such file" in errors[1]
    assert errors[2] == f"{small}: not used: 200x100 px, another size than the others (1024x540)"
    assert errors[3] == f"{blank}: not used: no whole 9x6 board found"
    assert captured.out.startswith(f"{board_pictures[0]}: ")
    assert "cameras:\n  left_eye:\n" in captured.out  # the fragment, on stdout without --out


def test_too_few_usable_views_is_exit_2_with_one_line(
    board_pictures: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["camera", "calibrate", *BOARD_ARGS, *map(str, board_pictures[:2])]) == 2
    errors = _lines(capsys.readouterr().err)
    assert errors == [
        "error: 2 usable views of the board, a calibration needs at least 4 (20 or so, the board all "
        "over the frame, is good)"
    ]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--board", "9by6"], "--board: expected COLUMNSxROWS of inner corners (e.g. 9x6), got '9by6'"),
        (["--board", "1x6"], "--board: a board has 2 to 40 inner corners each way"),
        (["--square-mm", "0"], "--square-mm: a square's edge lies within 1..500 mm"),
        (["--camera", "eye/../x"], "--camera: a camera's name is letters, digits and _"),
        (["--field-of-view-deg", "400"], "--field-of-view-deg: must lie within 10..300 degrees"),
    ],
)
def test_calibrate_refuses_bad_options_in_one_line(
    arguments: list[str], message: str, board_pictures: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["camera", "calibrate", *arguments, str(board_pictures[0])]) == 2
    errors = _lines(capsys.readouterr().err)
    assert len(errors) == 1 and message in errors[0], errors


def _lens_file(tmp_path: Path) -> Path:
    """The simulator's own lens as a calibrate fragment."""
    lens = sim_eye_lens(RESOLUTION_PX)
    path = tmp_path / "lens.yaml"
    path.write_text(
        f"cameras:\n  left_eye:\n    width_px: {RESOLUTION_PX[0]}\n    height_px: {RESOLUTION_PX[1]}\n"
        f"    lens: {{fx_px: {lens.fx_px}, fy_px: {lens.fy_px}, cx_px: {lens.cx_px}, cy_px: {lens.cy_px}}}\n",
        encoding="utf-8",
    )
    return path


def _extrinsics_args(pictures: HeadPictures, lens: Path) -> list[str]:
    x, y, z = pictures.placement.position_m
    heads = [item for yaw, pitch in pictures.head_rad for item in ("--head", f"{yaw},{pitch}")]
    return [
        *BOARD_ARGS,
        "--lens",
        str(lens),
        "--board-pose",
        f"{x},{y},{z},{pictures.placement.yaw_rad}",
        *heads,
    ]


def test_extrinsics_writes_the_pose_on_the_head_as_robot_yaml_reads_it(
    head_pictures: tuple[HeadPictures, list[Path]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pictures, paths = head_pictures
    out = tmp_path / "pose.yaml"
    lens = _lens_file(tmp_path)
    assert main(["camera", "extrinsics", *_extrinsics_args(pictures, lens), "--out", str(out), *map(str, paths)]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "from where the robot model has it" in captured.out
    assert sum("from the combined pose" in line for line in _lines(captured.out)) == 5
    config = load_robot_config(_robot_yaml(tmp_path, [lens, out]))
    pose = config.cameras["left_eye"].pose_on_head
    assert pose is not None
    distance_mm, angle_deg = pose_errors(pose.pose(), pictures.true_pose_on_head)
    assert distance_mm < 3.0 and angle_deg < 0.2, (distance_mm, angle_deg)  # five pictures at 1024 x 540


def test_extrinsics_refuses_bad_inputs_in_one_line(
    head_pictures: tuple[HeadPictures, list[Path]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pictures, paths = head_pictures
    lens = _lens_file(tmp_path)
    args = _extrinsics_args(pictures, lens)
    files = list(map(str, paths))
    cases = [
        (["--board-pose", "0.5,0.1"], "--board-pose: expected X,Y,Z,YAW in m and rad"),
        (
            ["--head", "0,0.9", "--head", "0.1,0.9"],
            "--head: give one head pose for all pictures or one per picture (5)",
        ),
        (["--head", "0;0.9"], "--head: expected YAW,PITCH in rad"),
        (["--camera", "table"], "--camera: only an eye sits on the head: choose left_eye or right_eye"),
        (["--camera", "right_eye"], f"{lens}:1:1: cameras: no camera 'right_eye' here (calibrate it first)"),
        (["--lens", str(tmp_path / "none.yaml")], f"{tmp_path / 'none.yaml'}: no such file"),
    ]
    for change, message in cases:
        changed = list(args)
        if change[0] == "--head":
            first = changed.index("--head")
            changed = changed[:first] + change
        else:
            changed += change
        assert main(["camera", "extrinsics", *changed, *files]) == 2, change
        errors = _lines(capsys.readouterr().err)
        assert len(errors) == 1 and message in errors[0], (change, errors)
    small = _save(tmp_path / "small.png", np.zeros((540, 512, 3), dtype=np.uint8))
    assert main(["camera", "extrinsics", *args[: args.index("--head")], "--head", "0,0.9", str(small)]) == 2
    errors = _lines(capsys.readouterr().err)
    assert errors == [
        f"{small}: not used: 512x540 px, another size than the lens's (1024x540)",
        "error: no picture of the board could place the eye on the head",
    ]


def _video(path: Path, width: int, height: int, frames: int) -> Path:
    """A video file stands in for the camera device (OpenCV opens both alike)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (width, height))
    assert writer.isOpened()
    for index in range(frames):
        frame = np.zeros((height, width, 3), dtype=np.uint8)
        frame[:, :, 2] = 40 * (index + 1)  # red rising frame by frame, in OpenCV's BGR order
        writer.write(frame)
    writer.release()
    return path


def test_capture_saves_raw_frames_through_the_driver_at_each_head_pose(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The eye has a lens (its frames are rectified to 32 x 24 for every reader); capture saves them raw."""
    video = _video(tmp_path / "eye.avi", 64, 48, frames=6)
    lens = tmp_path / "lens.yaml"
    lens.write_text(
        "cameras:\n  left_eye:\n    width_px: 64\n    height_px: 48\n    lens: {fx_px: 20.0, fy_px: 20.0, cx_px: 31.5, "
        "cy_px: 23.5}\n    rectified: {width_px: 32, height_px: 24}\n",
        encoding="utf-8",
    )
    robot = _robot_yaml(tmp_path, [lens], device=str(video))
    out = tmp_path / "pictures"
    command = ["camera", "capture", "--robot-config", str(robot), "--out", str(out), "--count", "2"]
    assert main([*command, "--settle-frames", "1", "--head", "0,0.9", "--head", "0.2,0.8", "--no-prompt"]) == 0
    saved = sorted(out.iterdir())
    assert [path.name for path in saved] == [f"left_eye_{index:03d}.png" for index in range(4)]
    frames = [cv2.imread(str(path)) for path in saved]
    assert all(frame.shape == (48, 64, 3) for frame in frames)  # raw, not the 32 x 24 rectified view
    reds = [int(frame[..., 2].mean()) for frame in frames]
    assert reds == sorted(reds) and reds[0] == pytest.approx(80, abs=8)  # the first frame dropped to settle
    out_text = capsys.readouterr().out
    assert f"wrote {saved[2]} at head 0.2,0.8" in out_text
    assert "--head 0,0.9 --head 0,0.9 --head 0.2,0.8 --head 0.2,0.8" in out_text
    # Again into the same folder: refused before the device opens, nothing overwritten.
    assert main([*command, "--head", "0,0.9", "--no-prompt"]) == 2
    assert "is already there: choose another folder" in capsys.readouterr().err


def test_capture_refuses_bad_inputs_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    robot = tmp_path / "robot.yaml"
    robot.write_text(example_config_text(), encoding="utf-8")
    command = ["camera", "capture", "--robot-config", str(robot), "--out", str(tmp_path / "out")]
    cases = [
        ([], "no camera 'left_eye' under cameras (configured: none)"),
        (["--count", "0"], "--count: must lie within 1..1000, got 0"),
        (["--head", "0.9"], "--head: expected YAW,PITCH in rad"),
        (["--robot-config", str(tmp_path / "none.yaml")], "none.yaml: no such file"),
    ]
    for change, message in cases:
        assert main([*command, *change]) == 2, change
        errors = _lines(capsys.readouterr().err)
        assert len(errors) == 1 and message in errors[0], (change, errors)
    missing = _video(tmp_path / "short.avi", 64, 48, frames=1)
    fragment = tmp_path / "device.yaml"
    fragment.write_text("cameras:\n  left_eye:\n    width_px: 64\n    height_px: 48\n", encoding="utf-8")
    robot = _robot_yaml(tmp_path, [fragment], device=str(missing))
    command = ["camera", "capture", "--robot-config", str(robot), "--out", str(tmp_path / "short"), "--count", "3"]
    assert main([*command, "--settle-frames", "0"]) == 2
    errors = _lines(capsys.readouterr().err)
    assert errors[-1].startswith("error: camera left_eye: device") and "gave no frame" in errors[-1]
