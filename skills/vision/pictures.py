"""Reading a picture a user gives (`vision locate --image`), bounded before it is decoded and checked whole.

A PNG of a few hundred KiB can claim 400 million pixels and take gigabytes to decode. The file is opened through
`nicol.config.files` (a regular file of at most `MAX_PICTURE_FILE_BYTES`: no device, pipe or folder) and only its
header is read (a PNG's IHDR ourselves, other formats by PIL's lazy `Image.open`) before the size it claims is
checked: each side against `MAX_PICTURE_SIDE_PX`, the pixels against `MAX_PICTURE_PIXELS`, and what it decodes to
(width x height x channels x bytes per sample, at least the RGB frame it becomes) against
`MAX_PICTURE_DECODED_BYTES`. Decoders fill in what is missing from a cut-off file without a word (a PNG without its
last bytes, a JPEG without its end marker read as a whole picture), so the file is checked whole before it is
decoded: a PNG's chunks each against their CRC up to IEND, a JPEG's end-of-image marker after its last scan. A
truncated, damaged, too large or non-picture file is one `PictureError` naming the file, never a traceback.
"""

from __future__ import annotations

import struct
import warnings
import zlib
from pathlib import Path
from typing import BinaryIO

import numpy as np
from PIL import Image, UnidentifiedImageError

from nicol.config.files import BYTES_PER_MIB, open_regular_file
from nicol.hardware.arrays import UInt8Array
from nicol.skills.vision.detector import VisionError

MAX_PICTURE_SIDE_PX = 8192  # the largest camera width or height a robot configuration accepts
MAX_PICTURE_PIXELS = MAX_PICTURE_SIDE_PX * MAX_PICTURE_SIDE_PX  # 67 Mpx: ~200 MB as an RGB frame
MAX_PICTURE_FILE_BYTES = 256 * BYTES_PER_MIB  # above an uncompressed RGBA picture of the largest size
CAMERA_FRAME_BYTES = 4096 * 2160 * 3  # a 4K camera frame in 8-bit RGB, 25.3 MiB; the simulator's eyes are 640 x 480
MAX_PICTURE_DECODED_BYTES = 64 * BYTES_PER_MIB  # that frame with margin (a 4096 x 4096 simulated camera's is 48 MiB)
RGB_CHANNELS = 3  # what every picture becomes, whatever it holds
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SIGNATURE = b"\xff\xd8\xff"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}  # by IHDR colour type: grey, RGB, palette, grey + alpha, RGBA
_PNG_MAX_CHUNK_BYTES = (1 << 31) - 1
_JPEG_SCAN, _JPEG_END = b"\xff\xda", b"\xff\xd9"
_MODE_BYTES_PER_BAND = {"I": 4, "F": 4, "I;16": 2, "I;16B": 2, "I;16L": 2, "I;16N": 2}  # PIL modes above a byte
_READ_PIECE_BYTES = 1 << 20
PICTURE_FORMATS = ("PNG", "JPEG", "BMP", "PPM", "WEBP")  # the decoders a user's picture may reach
_REASON_MAX_CHARS = 100
_DECODE_ERRORS = (OSError, ValueError, SyntaxError, EOFError, struct.error, zlib.error)


class PictureError(VisionError):
    """A picture file that cannot be used: too large, damaged, or not a picture; names the file."""

    def __init__(self, source: str, message: str) -> None:
        self.source = source
        super().__init__(f"{source}: {message}")


def _reason(error: BaseException) -> str:
    text = str(error).splitlines()[0] if str(error) else type(error).__name__
    return text if len(text) <= _REASON_MAX_CHARS else text[: _REASON_MAX_CHARS - 3] + "..."


def check_picture_size(width_px: int, height_px: int, source: str) -> None:
    """Refuse a picture whose header claims more than the limits (before its pixels are decoded)."""
    if (
        width_px <= 0
        or height_px <= 0
        or width_px > MAX_PICTURE_SIDE_PX
        or height_px > MAX_PICTURE_SIDE_PX
        or width_px * height_px > MAX_PICTURE_PIXELS
    ):
        raise PictureError(
            source,
            f"the picture claims {width_px} x {height_px} px ({width_px * height_px / 1e6:.1f} Mpx); pictures are "
            f"read up to {MAX_PICTURE_SIDE_PX} x {MAX_PICTURE_SIDE_PX} px ({MAX_PICTURE_PIXELS / 1e6:.1f} Mpx), "
            "the largest camera frame",
        )


def check_decoded_size(width_px: int, height_px: int, channels: int, bytes_per_sample: int, source: str) -> None:
    """Refuse a picture whose pixels, as decoded, would take more than `MAX_PICTURE_DECODED_BYTES`."""
    channels, bytes_per_sample = max(channels, RGB_CHANNELS), max(bytes_per_sample, 1)
    decoded = width_px * height_px * channels * bytes_per_sample
    if decoded > MAX_PICTURE_DECODED_BYTES:
        raise PictureError(
            source,
            f"the picture decodes to {decoded / BYTES_PER_MIB:.1f} MiB ({width_px} x {height_px} px x {channels} "
            f"channels x {bytes_per_sample} byte{'s' if bytes_per_sample > 1 else ''}, at least the RGB frame it "
            f"becomes); pictures are read up to {MAX_PICTURE_DECODED_BYTES / BYTES_PER_MIB:.0f} MiB decoded "
            f"(a 4096 x 2160 camera frame in 8-bit RGB is {CAMERA_FRAME_BYTES / BYTES_PER_MIB:.1f} MiB)",
        )


def read_picture(path: Path, *, source_name: str | None = None) -> UInt8Array:
    """An RGB uint8 frame (height, width, 3) from a picture file, bounded in size and checked whole before decoding."""
    source = source_name or str(path)
    with open_regular_file(path, MAX_PICTURE_FILE_BYTES, what="a picture", source_name=source) as stream:
        try:
            signature = stream.read(len(PNG_SIGNATURE))
            stream.seek(0)
            if signature == PNG_SIGNATURE:
                _check_png(stream, source)
            with warnings.catch_warnings():  # PIL's own warning comes above MAX_PICTURE_PIXELS: ours says more
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                with Image.open(stream, formats=PICTURE_FORMATS) as picture:
                    check_picture_size(*picture.size, source)
                    bands = Image.getmodebands(picture.mode)
                    check_decoded_size(*picture.size, bands, _MODE_BYTES_PER_BAND.get(picture.mode, 1), source)
                    if signature.startswith(JPEG_SIGNATURE):
                        _check_jpeg_end(stream, source)
                    picture.load()
                    rgb = picture if picture.mode == "RGB" else picture.convert("RGB")  # no copy of an RGB one
                    frame = np.asarray(rgb, dtype=np.uint8)
        except UnidentifiedImageError:
            raise PictureError(source, f"not a picture (read: {', '.join(PICTURE_FORMATS)})") from None
        except Image.DecompressionBombError:  # PIL refuses twice its own limit before it tells the size
            raise PictureError(
                source, f"the picture claims more than {MAX_PICTURE_PIXELS / 1e6:.1f} Mpx, the largest camera frame"
            ) from None
        except _DECODE_ERRORS as error:
            raise PictureError(source, f"the picture is truncated or damaged ({_reason(error)})") from None
    return frame


def _damaged(source: str, why: str) -> PictureError:
    return PictureError(source, f"the picture is truncated or damaged ({why})")


def _check_png(stream: BinaryIO, source: str) -> None:
    """The size its IHDR claims first, then every chunk whole against its CRC up to IEND; leaves `stream` at 0."""
    stream.seek(len(PNG_SIGNATURE))
    head = stream.read(8 + 13)
    if len(head) < 8 + 13 or head[4:8] != b"IHDR" or struct.unpack(">I", head[:4])[0] != 13:
        raise _damaged(source, "the PNG does not start with its IHDR chunk")
    width_px, height_px, bit_depth, colour_type = struct.unpack(">IIBB", head[8:18])
    if colour_type not in _PNG_CHANNELS:
        raise _damaged(source, f"the PNG's IHDR names colour type {colour_type}")
    check_picture_size(width_px, height_px, source)
    check_decoded_size(width_px, height_px, _PNG_CHANNELS[colour_type], bit_depth // 8, source)
    stream.seek(len(PNG_SIGNATURE))
    offset = len(PNG_SIGNATURE)
    while True:
        head = stream.read(8)
        if len(head) < 8:
            raise _damaged(source, f"the PNG ends at byte {offset + len(head)} without its IEND chunk")
        length, kind = struct.unpack(">I4s", head)
        name = kind.decode("latin-1")
        if length > _PNG_MAX_CHUNK_BYTES:
            raise _damaged(source, f"the PNG's chunk from byte {offset} claims {length} bytes")
        crc = zlib.crc32(kind)
        left = length
        while left:
            piece = stream.read(min(left, _READ_PIECE_BYTES))
            if not piece:
                raise _damaged(source, f"the PNG ends inside its {name!r} chunk (from byte {offset})")
            crc = zlib.crc32(piece, crc)
            left -= len(piece)
        stored = stream.read(4)
        if len(stored) < 4:
            raise _damaged(source, f"the PNG ends inside its {name!r} chunk (from byte {offset})")
        if struct.unpack(">I", stored)[0] != crc & 0xFFFFFFFF:
            raise _damaged(source, f"the PNG's {name!r} chunk (from byte {offset}) fails its CRC check")
        offset += 12 + length
        if kind == b"IEND":
            break
    stream.seek(0)


def _check_jpeg_end(stream: BinaryIO, source: str) -> None:
    """An end-of-image marker after the last scan's start (an earlier one may end an embedded thumbnail)."""
    resume = stream.tell()
    stream.seek(0)
    last_scan = last_end = -1
    offset = 0
    carried = b""  # the previous piece's last byte: a marker may straddle two pieces
    while piece := stream.read(_READ_PIECE_BYTES):
        window = carried + piece
        start = offset - len(carried)
        if (found := window.rfind(_JPEG_SCAN)) >= 0:
            last_scan = max(last_scan, start + found)
        if (found := window.rfind(_JPEG_END)) >= 0:
            last_end = max(last_end, start + found)
        carried = window[-1:]
        offset += len(piece)
    if last_end < last_scan:
        raise _damaged(source, f"the JPEG ends at byte {offset} without its end-of-image marker")
    stream.seek(resume)
