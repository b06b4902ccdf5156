"""Rendering: the PNG shows orange LEDs on NICO's pale shell, the terminal art has the right blocks."""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nicol.face import FaceError, FaceFrame, render
from nicol.face.codec import FacePart
from nicol.face.presets import EXPRESSION_NAMES, preset

PITCH_PX = 6


def is_orange(pixel: np.ndarray) -> bool:
    red, green, blue = (int(channel) for channel in pixel)
    return red > 220 and 90 < green < 200 and blue < 110


def is_pale_shell(pixel: np.ndarray) -> bool:
    red, green, blue = (int(channel) for channel in pixel)
    return min(red, green, blue) > 170 and red - blue < 40


def decode_png(data: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(data)) as image:
        image.load()
        return np.asarray(image.convert("RGB"))


def test_png_decodes_to_the_rendered_pixels() -> None:
    pixels = render.render_face(preset("happiness"), led_pitch_px=PITCH_PX)
    layout = render.face_layout(PITCH_PX)
    assert pixels.shape == (layout.height_px, layout.width_px, 3)
    assert np.array_equal(decode_png(render.encode_png(pixels)), pixels)


def test_png_chunks_by_hand() -> None:
    data = render.encode_png(np.full((3, 5, 3), 200, dtype=np.uint8))
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    length, kind = struct.unpack(">I4s", data[8:16])
    width, height, depth, colour_type = struct.unpack(">IIBB", data[16:26])
    assert (kind, length, width, height, depth, colour_type) == (b"IHDR", 13, 5, 3, 8, 2)
    idat_at = data.index(b"IDAT")
    idat_length = struct.unpack(">I", data[idat_at - 4 : idat_at])[0]
    raw = zlib.decompress(data[idat_at + 4 : idat_at + 4 + idat_length])
    assert raw == (b"\x00" + bytes([200] * 15)) * 3
    assert data.endswith(b"IEND\xaeB`\x82")


def test_grey_and_rgba_pngs_decode() -> None:
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    with Image.open(io.BytesIO(render.encode_png(grey))) as image:
        assert image.mode == "L" and np.array_equal(np.asarray(image), grey)
    rgba = np.zeros((2, 2, 4), dtype=np.uint8)
    with Image.open(io.BytesIO(render.encode_png(rgba))) as image:
        assert image.mode == "RGBA"


def test_encode_png_refuses_non_images() -> None:
    with pytest.raises(FaceError, match="uint8"):
        render.encode_png(np.zeros((2, 2, 3)))
    with pytest.raises(FaceError, match="shape"):
        render.encode_png(np.zeros((2, 2, 2), dtype=np.uint8))


@pytest.mark.parametrize("name", EXPRESSION_NAMES)
def test_lit_leds_glow_orange_and_unlit_ones_stay_pale(name: str) -> None:
    frame = preset(name)
    pixels = render.render_face(frame, led_pitch_px=PITCH_PX)
    layout = render.face_layout(PITCH_PX)
    parts: tuple[tuple[FacePart, np.ndarray], ...] = (
        ("brow_left", frame.brow_left),
        ("brow_right", frame.brow_right),
        ("mouth", frame.mouth),
    )
    for part, bitmap in parts:
        lit = np.argwhere(bitmap)
        for row, column in np.ndindex(bitmap.shape):
            x, y = layout.led_centre_px(part, row, column)
            if bitmap[row, column]:
                assert is_orange(pixels[y, x]), (part, row, column, pixels[y, x])
            elif np.min(np.abs(lit - (row, column)).max(axis=1), initial=99) >= 3:
                assert is_pale_shell(pixels[y, x]), (part, row, column, pixels[y, x])


def test_blank_face_has_no_orange_and_a_pale_forehead() -> None:
    pixels = render.render_face(FaceFrame.blank(), led_pitch_px=PITCH_PX)
    red, green, blue = (pixels[..., channel].astype(int) for channel in range(3))
    assert not np.any((red > 220) & (blue < 110) & (red - green > 60))
    layout = render.face_layout(PITCH_PX)
    forehead = pixels[layout.height_px // 5, layout.width_px // 2]
    assert is_pale_shell(forehead)
    corner = pixels[2, 2]
    assert max(int(channel) for channel in corner) < 80, "backdrop around the head is dark"


def test_layout_brows_side_by_side_above_a_centred_mouth() -> None:
    layout = render.face_layout(PITCH_PX)
    left_x, left_y = layout.led_centre_px("brow_left", 7, 7)
    right_x, right_y = layout.led_centre_px("brow_right", 7, 0)
    mouth_left_x, mouth_top_y = layout.led_centre_px("mouth", 0, 0)
    mouth_right_x, _ = layout.led_centre_px("mouth", 0, 15)
    assert left_y == right_y < mouth_top_y
    assert left_x < mouth_left_x < mouth_right_x < right_x
    assert abs((mouth_left_x + mouth_right_x) / 2 - layout.width_px / 2) <= PITCH_PX
    assert layout.led_centre_px("mouth", 0, 1)[0] - mouth_left_x == PITCH_PX
    with pytest.raises(FaceError, match="no LED at row 8"):
        layout.led_centre_px("brow_left", 8, 0)


def test_strip_puts_frames_side_by_side() -> None:
    frames = [preset("neutral"), preset("happiness"), preset("sadness")]
    strip = render.render_strip(frames, led_pitch_px=PITCH_PX)
    single = render.render_face(frames[1], led_pitch_px=PITCH_PX)
    width = single.shape[1]
    assert strip.shape == (single.shape[0], 3 * width + 2 * render.STRIP_GAP_PX, 3)
    assert np.array_equal(strip[:, width + render.STRIP_GAP_PX : 2 * width + render.STRIP_GAP_PX], single)
    with pytest.raises(FaceError, match="at least one frame"):
        render.render_strip([])


def test_png_files_are_written(tmp_path: Path) -> None:
    face_path = render.save_face_png(preset("fear"), tmp_path / "deep" / "fear.png", led_pitch_px=PITCH_PX)
    strip_path = render.save_strip_png([preset("fear"), preset("anger")], tmp_path / "strip.png", led_pitch_px=PITCH_PX)
    assert np.array_equal(decode_png(face_path.read_bytes()), render.render_face(preset("fear"), led_pitch_px=PITCH_PX))
    assert decode_png(strip_path.read_bytes()).shape[1] > 2 * render.face_layout(PITCH_PX).width_px


def half_blocks_lit(text: str) -> int:
    return text.count("▀") + text.count("▄") + 2 * text.count("█")


@pytest.mark.parametrize("name", EXPRESSION_NAMES)
def test_terminal_art_has_one_half_block_per_lit_led(name: str) -> None:
    frame = preset(name)
    text = render.render_terminal(frame)
    lines = text.splitlines()
    assert len(lines) == 9, "4 brow lines, 1 eye line, 4 mouth lines"
    assert half_blocks_lit(text) == frame.lit_count
    assert half_blocks_lit("\n".join(lines[:4])) == frame.brow_left.sum() + frame.brow_right.sum()
    assert lines[4] == ""
    assert all(len(line) <= 20 for line in lines)
    assert "\x1b" not in text


def test_terminal_art_draws_neutral_as_straight_lines() -> None:
    lines = render.render_terminal(preset("neutral")).splitlines()
    assert lines[2] == "▀" * 8 + " " * 4 + "▀" * 8
    assert lines[7] == "  " + "  " + "▄" * 12


def test_terminal_colour_wraps_lit_runs_in_orange() -> None:
    text = render.render_terminal(preset("happiness"), colour=True)
    assert render.TERMINAL_ORANGE in text
    assert text.count(render.TERMINAL_ORANGE) == text.count(render.TERMINAL_RESET)
    plain = text.replace(render.TERMINAL_ORANGE, "").replace(render.TERMINAL_RESET, "")
    assert plain == render.render_terminal(preset("happiness"))
