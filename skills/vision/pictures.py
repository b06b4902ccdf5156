"""Reading a picture a user gives (`vision locate --image`), bounded before it is decoded.

A PNG of a few hundred KiB can claim 400 million pixels and take gigabytes to decode. The file is opened through
`nicol.config.files` (a regular file of at most `MAX_PICTURE_FILE_BYTES`: no device, pipe or folder), PIL reads
only its header (`Image.open` is lazy), and the size the header claims is checked against `MAX_PICTURE_SIDE_PX`
and `MAX_PICTURE_PIXELS` before any pixel is decoded. A truncated, damaged or non-picture file is one
`PictureError` naming the file, never a traceback.
"""

from __future__ import annotations

import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from nicol.config.files import BYTES_PER_MIB, open_regular_file
from nicol.hardware.arrays import UInt8Array
from nicol.skills.vision.detector import VisionError

MAX_PICTURE_SIDE_PX = 8192  # the largest camera width or height a robot configuration accepts
MAX_PICTURE_PIXELS = MAX_PICTURE_SIDE_PX * MAX_PICTURE_SIDE_PX  # 67 Mpx: ~200 MB as an RGB frame
MAX_PICTURE_FILE_BYTES = 256 * BYTES_PER_MIB  # above an uncompressed RGBA picture of the largest size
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


def read_picture(path: Path, *, source_name: str | None = None) -> UInt8Array:
    """An RGB uint8 frame (height, width, 3) from a picture file, bounded in size before decoding."""
    source = source_name or str(path)
    with open_regular_file(path, MAX_PICTURE_FILE_BYTES, what="a picture", source_name=source) as stream:
        try:
            with warnings.catch_warnings():  # PIL's own warning comes above MAX_PICTURE_PIXELS: ours says more
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                with Image.open(stream, formats=PICTURE_FORMATS) as picture:
                    check_picture_size(*picture.size, source)
                    picture.load()
                    frame = np.asarray(picture.convert("RGB"), dtype=np.uint8)
        except UnidentifiedImageError:
            raise PictureError(source, f"not a picture (read: {', '.join(PICTURE_FORMATS)})") from None
        except Image.DecompressionBombError:  # PIL refuses twice its own limit before it tells the size
            raise PictureError(
                source, f"the picture claims more than {MAX_PICTURE_PIXELS / 1e6:.1f} Mpx, the largest camera frame"
            ) from None
        except _DECODE_ERRORS as error:
            raise PictureError(source, f"the picture is truncated or damaged ({_reason(error)})") from None
    return frame
