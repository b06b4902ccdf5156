"""Pictures of the face: a PNG of NICO's head with the LEDs glowing orange through its pale shell, and text art.

The PNG shows the head as a person sees it: two brows side by side above the camera eyes and the mouth centred
below them, spaced like NICO's face (the eyes sit 93 mm apart, one LED pitch is about 2.5 mm). The LEDs sit behind
the translucent shell, so a lit one is a small orange core inside a soft halo, and an unlit one a faint dot.
PNG files are written with zlib and struct only, so rendering needs numpy and nothing else.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from nicol.face.codec import FacePart
from nicol.face.frame import BROW_SHAPE, MOUTH_SHAPE, BoolArray, FaceError, FaceFrame

Image = npt.NDArray[np.uint8]
FloatImage = npt.NDArray[np.float64]

DEFAULT_LED_PITCH_PX = 8
STRIP_GAP_PX = 12

# Colours (RGB 0..1): warm white shell, orange LEDs, a dark studio backdrop.
SHELL_RGB = (0.955, 0.935, 0.895)
LED_RGB = (1.0, 0.47, 0.06)
LED_CORE_RGB = (1.0, 0.64, 0.26)
BACKDROP_RGB = (0.16, 0.17, 0.2)
EYE_LENS_RGB = (0.06, 0.06, 0.08)
EYE_RIM_RGB = (0.3, 0.3, 0.33)

# Geometry in LED pitches (one pitch = the distance between two neighbouring LEDs).
_CANVAS_PITCHES = (72.0, 78.0)  # width, height
_HEAD_CENTRE = (36.0, 40.0)
_HEAD_SEMI_AXES = (32.0, 36.0)
_HEAD_SQUARENESS = 2.6  # superellipse exponent: 2 is an ellipse, larger is a rounded box like NICO's shell
_EYE_CENTRE_Y = 37.0
_EYE_HALF_SPACING = 18.5  # 93 mm / 2 / 2.5 mm
_EYE_RIM_RADIUS = 6.0
_EYE_LENS_RADIUS = 4.2
_BROW_BOTTOM_Y = 28.0
_MOUTH_TOP_Y = 51.0
_LED_CORE_RADIUS = 0.36
_LED_HALO_SIGMA = 0.95
_LED_HALO_STRENGTH = 0.6
_UNLIT_DOT_RADIUS = 0.3
_UNLIT_DOT_SHADE = 0.025


@dataclass(frozen=True)
class FaceLayout:
    """Where each LED of the three matrices lands in a rendered image, in pixels."""

    led_pitch_px: int
    width_px: int
    height_px: int
    origins_px: dict[FacePart, tuple[float, float]]  # (x, y) of each matrix's top-left LED centre

    def led_centre_px(self, part: FacePart, row: int, column: int) -> tuple[int, int]:
        """(x, y) pixel of the centre of one LED; tests and overlays use it to find the LED in the image."""
        shape = MOUTH_SHAPE if part == "mouth" else BROW_SHAPE
        if not (0 <= row < shape[0] and 0 <= column < shape[1]):
            raise FaceError(f"{part} has no LED at row {row}, column {column} (it is {shape[0]}x{shape[1]})")
        origin_x, origin_y = self.origins_px[part]
        return round(origin_x + column * self.led_pitch_px), round(origin_y + row * self.led_pitch_px)


def face_layout(led_pitch_px: int = DEFAULT_LED_PITCH_PX) -> FaceLayout:
    """The layout of a face image whose LEDs are `led_pitch_px` pixels apart."""
    if isinstance(led_pitch_px, bool) or not isinstance(led_pitch_px, int) or led_pitch_px < 2:
        raise FaceError(f"LED pitch must be a whole number of pixels >= 2, got {led_pitch_px!r}")
    pitch = float(led_pitch_px)
    centre_x = _HEAD_CENTRE[0]
    brow_top = _BROW_BOTTOM_Y - BROW_SHAPE[0]

    def origin(left_pitches: float, top_pitches: float) -> tuple[float, float]:
        return (left_pitches + 0.5) * pitch, (top_pitches + 0.5) * pitch

    return FaceLayout(
        led_pitch_px=led_pitch_px,
        width_px=int(_CANVAS_PITCHES[0] * pitch),
        height_px=int(_CANVAS_PITCHES[1] * pitch),
        origins_px={
            "brow_left": origin(centre_x - _EYE_HALF_SPACING - BROW_SHAPE[1] / 2, brow_top),
            "brow_right": origin(centre_x + _EYE_HALF_SPACING - BROW_SHAPE[1] / 2, brow_top),
            "mouth": origin(centre_x - MOUTH_SHAPE[1] / 2, _MOUTH_TOP_Y),
        },
    )


def render_face(frame: FaceFrame, *, led_pitch_px: int = DEFAULT_LED_PITCH_PX) -> Image:
    """An RGB image (height x width x 3, uint8) of NICO's head showing `frame`."""
    layout = face_layout(led_pitch_px)
    image = _head_image(layout)
    shell_mask = _head_mask(layout)
    height, width = layout.height_px, layout.width_px
    pitch = float(layout.led_pitch_px)
    glow = np.zeros((height, width))
    core = np.zeros((height, width))
    unlit = np.zeros((height, width))
    halo_sprite, core_sprite, dot_sprite = _led_sprites(pitch)
    parts: tuple[tuple[FacePart, BoolArray], ...] = (
        ("brow_left", frame.brow_left),
        ("brow_right", frame.brow_right),
        ("mouth", frame.mouth),
    )
    for part, bitmap in parts:
        for row, column in np.ndindex(bitmap.shape):
            x, y = layout.led_centre_px(part, row, column)
            if bitmap[row, column]:
                _stamp(glow, halo_sprite, x, y)
                _stamp(core, core_sprite, x, y)
            else:
                _stamp(unlit, dot_sprite, x, y)
    image *= 1.0 - _UNLIT_DOT_SHADE * np.clip(unlit, 0.0, 1.0)[..., None] * shell_mask[..., None]
    halo_alpha = (1.0 - np.exp(-_LED_HALO_STRENGTH * 2.4 * glow))[..., None]
    image = image * (1.0 - halo_alpha) + np.asarray(LED_RGB) * halo_alpha
    core_alpha = np.clip(core, 0.0, 1.0)[..., None]
    image = image * (1.0 - core_alpha) + np.asarray(LED_CORE_RGB) * core_alpha
    return _to_uint8(image)


def render_strip(
    frames: Sequence[FaceFrame], *, led_pitch_px: int = DEFAULT_LED_PITCH_PX, gap_px: int = STRIP_GAP_PX
) -> Image:
    """The faces side by side, left to right, on the backdrop colour (a morph read like a film strip)."""
    if not frames:
        raise FaceError("a strip needs at least one frame")
    pictures = [render_face(frame, led_pitch_px=led_pitch_px) for frame in frames]
    backdrop_column = pictures[0][:, :1]  # the first column is all backdrop, with its top-to-bottom shading
    gap = np.repeat(backdrop_column, max(gap_px, 0), axis=1)
    pieces: list[Image] = []
    for index, picture in enumerate(pictures):
        if index:
            pieces.append(gap)
        pieces.append(picture)
    return np.concatenate(pieces, axis=1)


def encode_png(image: npt.ArrayLike) -> bytes:
    """PNG bytes of an RGB (h x w x 3), RGBA (h x w x 4) or grey (h x w) uint8 image."""
    pixels = np.asarray(image)
    if pixels.dtype != np.uint8:
        raise FaceError(f"PNG pixels must be uint8, got {pixels.dtype}")
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if pixels.ndim != 3 or pixels.shape[2] not in (1, 3, 4) or pixels.shape[0] < 1 or pixels.shape[1] < 1:
        raise FaceError(f"PNG image must be h x w (x 1, 3 or 4), got shape {np.asarray(image).shape}")
    height, width, channels = pixels.shape
    colour_type = {1: 0, 3: 2, 4: 6}[channels]
    rows = pixels.reshape(height, width * channels)
    scanlines = np.concatenate([np.zeros((height, 1), dtype=np.uint8), rows], axis=1)  # filter type 0 per row
    header = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", header)
        + _png_chunk(b"IDAT", zlib.compress(scanlines.tobytes(), 6))
        + _png_chunk(b"IEND", b"")
    )


def write_png(path: str | os.PathLike[str], image: npt.ArrayLike) -> Path:
    """Write `image` as a PNG file (creating its folder) and return the path written."""
    out = Path(path)
    data = encode_png(image)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(data)
    except OSError as error:
        raise FaceError(f"{out}: cannot write PNG: {error.strerror or error}") from None
    return out


def save_face_png(frame: FaceFrame, path: str | os.PathLike[str], *, led_pitch_px: int = DEFAULT_LED_PITCH_PX) -> Path:
    """Render `frame` and write it as a PNG."""
    return write_png(path, render_face(frame, led_pitch_px=led_pitch_px))


def save_strip_png(
    frames: Sequence[FaceFrame], path: str | os.PathLike[str], *, led_pitch_px: int = DEFAULT_LED_PITCH_PX
) -> Path:
    """Render the frames side by side and write them as one PNG."""
    return write_png(path, render_strip(frames, led_pitch_px=led_pitch_px))


# Terminal: one character per LED column and two LED rows per line (upper / lower half blocks), the brows side by
# side over the mouth, as on the head.
TERMINAL_BROW_GAP = 4
TERMINAL_ORANGE = "\x1b[38;2;255;130;20m"
TERMINAL_RESET = "\x1b[0m"
_HALF_BLOCKS = {(False, False): " ", (True, False): "▀", (False, True): "▄", (True, True): "█"}


def render_terminal(frame: FaceFrame, *, colour: bool = False) -> str:
    """The face as text: 4 lines of brows, a blank line where the eyes are, 4 lines of mouth; ANSI orange if asked."""
    width = 2 * BROW_SHAPE[1] + TERMINAL_BROW_GAP
    mouth_indent = (width - MOUTH_SHAPE[1]) // 2
    brows = np.concatenate(
        [frame.brow_left, np.zeros((BROW_SHAPE[0], TERMINAL_BROW_GAP), dtype=bool), frame.brow_right], axis=1
    )
    lines = [_half_block_line(brows, row, colour) for row in range(0, BROW_SHAPE[0], 2)]
    lines.append("")
    lines.extend(" " * mouth_indent + _half_block_line(frame.mouth, row, colour) for row in range(0, MOUTH_SHAPE[0], 2))
    return "\n".join(line.rstrip() for line in lines) + "\n"


def _half_block_line(bitmap: npt.NDArray[np.bool_], top_row: int, colour: bool) -> str:
    chars = "".join(
        _HALF_BLOCKS[(bool(top), bool(bottom))]
        for top, bottom in zip(bitmap[top_row], bitmap[top_row + 1], strict=True)
    )
    if not colour:
        return chars
    pieces: list[str] = []
    run_is_lit: bool | None = None
    for char in chars:
        lit = char != " "
        if lit != run_is_lit:
            if run_is_lit:
                pieces.append(TERMINAL_RESET)
            if lit:
                pieces.append(TERMINAL_ORANGE)
            run_is_lit = lit
        pieces.append(char)
    if run_is_lit:
        pieces.append(TERMINAL_RESET)
    return "".join(pieces)


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _to_uint8(image: FloatImage) -> Image:
    return np.asarray(np.clip(np.rint(image * 255.0), 0, 255), dtype=np.uint8)


def _pixel_grid(layout: FaceLayout) -> tuple[FloatImage, FloatImage]:
    """Pixel centres in pitch units, so the geometry above reads in pitches."""
    pitch = float(layout.led_pitch_px)
    ys, xs = np.mgrid[0 : layout.height_px, 0 : layout.width_px].astype(float)
    return (xs + 0.5) / pitch, (ys + 0.5) / pitch


def _head_mask(layout: FaceLayout) -> FloatImage:
    """1 on the shell, 0 off it, with a one-pixel soft edge (anti-aliased outline)."""
    xs, ys = _pixel_grid(layout)
    radius = (
        np.abs((xs - _HEAD_CENTRE[0]) / _HEAD_SEMI_AXES[0]) ** _HEAD_SQUARENESS
        + np.abs((ys - _HEAD_CENTRE[1]) / _HEAD_SEMI_AXES[1]) ** _HEAD_SQUARENESS
    ) ** (1.0 / _HEAD_SQUARENESS)
    edge_width = 1.5 / (layout.led_pitch_px * _HEAD_SEMI_AXES[0])
    return np.asarray(np.clip((1.0 - radius) / edge_width + 0.5, 0.0, 1.0))


def _head_image(layout: FaceLayout) -> FloatImage:
    """The unlit head: backdrop, a shaded pale shell (lit from the upper left), and two dark camera eyes."""
    xs, ys = _pixel_grid(layout)
    backdrop_shade = 1.0 - 0.25 * (ys / _CANVAS_PITCHES[1])
    image = np.asarray(BACKDROP_RGB)[None, None, :] * backdrop_shade[..., None]
    nx = (xs - _HEAD_CENTRE[0]) / _HEAD_SEMI_AXES[0]
    ny = (ys - _HEAD_CENTRE[1]) / _HEAD_SEMI_AXES[1]
    rim_falloff = np.clip(nx**2 + ny**2, 0.0, 1.0)
    highlight = np.exp(-(((nx + 0.35) / 0.55) ** 2 + ((ny + 0.45) / 0.5) ** 2))
    shell_shade = 0.8 + 0.17 * (1.0 - rim_falloff**1.5) + 0.05 * highlight
    shell = np.asarray(SHELL_RGB)[None, None, :] * shell_shade[..., None]
    for side in (-1.0, 1.0):
        eye_distance = np.hypot(xs - (_HEAD_CENTRE[0] + side * _EYE_HALF_SPACING), ys - _EYE_CENTRE_Y)
        socket = np.clip((_EYE_RIM_RADIUS + 0.6 - eye_distance) / 0.6, 0.0, 1.0)
        shell *= (1.0 - 0.18 * socket * np.clip((eye_distance - _EYE_RIM_RADIUS + 0.6) / 0.6, 0.0, 1.0))[..., None]
        rim = _soft_disc(eye_distance, _EYE_RIM_RADIUS, layout.led_pitch_px)
        shell = shell * (1.0 - rim[..., None]) + np.asarray(EYE_RIM_RGB) * rim[..., None]
        lens = _soft_disc(eye_distance, _EYE_LENS_RADIUS, layout.led_pitch_px)
        shell = shell * (1.0 - lens[..., None]) + np.asarray(EYE_LENS_RGB) * lens[..., None]
        glint_distance = np.hypot(xs - (_HEAD_CENTRE[0] + side * _EYE_HALF_SPACING - 1.4), ys - (_EYE_CENTRE_Y - 1.5))
        glint = 0.75 * _soft_disc(glint_distance, 0.8, layout.led_pitch_px)
        shell = shell * (1.0 - glint[..., None]) + glint[..., None]
    mask = _head_mask(layout)[..., None]
    return np.asarray(image * (1.0 - mask) + shell * mask)


def _soft_disc(distance: FloatImage, radius: float, pitch_px: int) -> FloatImage:
    """1 inside `radius` (pitches), 0 outside, blended over one pixel."""
    return np.asarray(np.clip((radius - distance) * pitch_px + 0.5, 0.0, 1.0))


def _led_sprites(pitch: float) -> tuple[FloatImage, FloatImage, FloatImage]:
    """Halo (Gaussian), core (soft disc) and unlit-dot stamps, centred on their middle pixel."""
    reach = int(np.ceil(3.0 * _LED_HALO_SIGMA * pitch))
    offsets = np.arange(-reach, reach + 1, dtype=float)
    distance = np.hypot(offsets[None, :], offsets[:, None]) / pitch
    halo = np.exp(-0.5 * (distance / _LED_HALO_SIGMA) ** 2)
    core = np.clip((_LED_CORE_RADIUS - distance) * pitch + 0.5, 0.0, 1.0)
    dot = np.clip((_UNLIT_DOT_RADIUS - distance) * pitch + 0.5, 0.0, 1.0)
    return halo, core, dot


def _stamp(canvas: FloatImage, sprite: FloatImage, x: int, y: int) -> None:
    """Add `sprite` to `canvas` centred on pixel (x, y), clipped at the canvas edges."""
    reach = sprite.shape[0] // 2
    height, width = canvas.shape
    top, left = y - reach, x - reach
    canvas_top, canvas_left = max(top, 0), max(left, 0)
    canvas_bottom, canvas_right = min(top + sprite.shape[0], height), min(left + sprite.shape[1], width)
    if canvas_top >= canvas_bottom or canvas_left >= canvas_right:
        return
    canvas[canvas_top:canvas_bottom, canvas_left:canvas_right] += sprite[
        canvas_top - top : canvas_bottom - top, canvas_left - left : canvas_right - left
    ]
