"""The face as data: NICOL's two 8x8 brows and 8x16 mouth as LED bitmaps (numpy only).

Presets, hand-drawn ASCII art, morphing between faces, the face board's serial encoding, and pictures (PNG and
terminal) all work on one immutable `FaceFrame`.
"""

from nicol.face.ascii_art import (
    frame_from_art,
    frame_from_bit_grid,
    frame_from_bitmaps,
    frame_from_text,
    frame_to_art,
    frame_to_bit_grid,
    read_frame_file,
)
from nicol.face.codec import EncodedFrame, FacePart, decode_command, decode_frame, decode_part, encode_frame
from nicol.face.frame import BROW_SHAPE, MOUTH_SHAPE, FaceError, FaceFrame
from nicol.face.morph import morph
from nicol.face.presets import EXPRESSION_NAMES, PRESET_NAMES, PRESETS, preset
from nicol.face.render import (
    FaceLayout,
    encode_png,
    face_layout,
    render_face,
    render_strip,
    render_terminal,
    save_face_png,
    save_strip_png,
    write_png,
)

__all__ = [
    "BROW_SHAPE",
    "EXPRESSION_NAMES",
    "MOUTH_SHAPE",
    "PRESETS",
    "PRESET_NAMES",
    "EncodedFrame",
    "FaceError",
    "FaceFrame",
    "FaceLayout",
    "FacePart",
    "decode_command",
    "decode_frame",
    "decode_part",
    "encode_frame",
    "encode_png",
    "face_layout",
    "frame_from_art",
    "frame_from_bit_grid",
    "frame_from_bitmaps",
    "frame_from_text",
    "frame_to_art",
    "frame_to_bit_grid",
    "morph",
    "preset",
    "read_frame_file",
    "render_face",
    "render_strip",
    "render_terminal",
    "save_face_png",
    "save_strip_png",
    "write_png",
]
