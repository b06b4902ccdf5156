"""A calibration board's looks on the simulator: the chessboard as a texture on the top of a thin box.

pybullet's box maps a texture per face in its own way (see `SimFace`), so the board is a mesh of its own: a box whose
top face spans the whole texture and whose other faces sample the texture's white margin. The texture is made with
numpy from the declaration at load, each pixel coloured by where its centre lies on the top face, so the printed
squares are where `nicol.hardware.world.board_corner_offsets_m` says their corners are.
"""

from __future__ import annotations

import numpy as np

from nicol.hardware.arrays import UInt8Array
from nicol.hardware.world import ObjectConfig

TEXTURE_PX_PER_SQUARE = 48
MAX_TEXTURE_PX = 2048


def chessboard_texture(item: ObjectConfig, px_per_square: int = TEXTURE_PX_PER_SQUARE) -> UInt8Array:
    """The board's top face as an RGB image: row 0 at the box's +y edge, column 0 at its -x edge (as the mesh maps
    it); black where x and y fall in squares of different parity, white elsewhere and in the margin."""
    assert item.chessboard is not None and item.size_m is not None
    board = item.chessboard
    size_x, size_y = item.size_m[0], item.size_m[1]
    scale = min(px_per_square / board.square_m, MAX_TEXTURE_PX / max(size_x, size_y))
    width, height = max(1, round(size_x * scale)), max(1, round(size_y * scale))
    x = (np.arange(width) + 0.5) / width * size_x - size_x / 2.0
    y = size_y / 2.0 - (np.arange(height) + 0.5) / height * size_y
    column = np.floor((x + board.squares[0] * board.square_m / 2.0) / board.square_m)
    row = np.floor((y + board.squares[1] * board.square_m / 2.0) / board.square_m)
    on_board = ((column[None, :] >= 0) & (column[None, :] < board.squares[0])) & (
        (row[:, None] >= 0) & (row[:, None] < board.squares[1])
    )
    black = on_board & ((column[None, :] + row[:, None]) % 2 == 1)
    image = np.full((height, width, 3), 255, dtype=np.uint8)
    image[black] = 0
    return image


def board_obj(size_m: tuple[float, float, float]) -> str:
    """The box as an OBJ mesh centred on its origin: the top face (+z) spans the texture (u along +x, v along +y),
    every other face samples one white margin texel."""
    x, y, z = (edge / 2.0 for edge in size_m)
    corners = [(sx * x, sy * y, sz * z) for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
    lines = ["# a calibration board"]
    lines += [f"v {cx!r} {cy!r} {cz!r}" for cx, cy, cz in corners]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "vt 0.001 0.001"]
    lines += ["vn 0 0 1", "vn 0 0 -1", "vn 1 0 0", "vn -1 0 0", "vn 0 1 0", "vn 0 -1 0"]
    # vertices: 1..4 bottom (-z), 5..8 top (+z); in each, (-x,-y), (+x,-y), (-x,+y), (+x,+y)
    lines += ["f 5/1/1 6/2/1 8/3/1", "f 5/1/1 8/3/1 7/4/1"]
    sides = [
        ((1, 3, 4, 2), 2),  # bottom
        ((2, 4, 8, 6), 3),  # +x
        ((1, 5, 7, 3), 4),  # -x
        ((3, 7, 8, 4), 5),  # +y
        ((1, 2, 6, 5), 6),  # -y
    ]
    for (a, b, c, d), normal in sides:
        lines += [f"f {a}/5/{normal} {b}/5/{normal} {c}/5/{normal}", f"f {a}/5/{normal} {c}/5/{normal} {d}/5/{normal}"]
    return "\n".join(lines) + "\n"
