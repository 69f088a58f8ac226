"""Minimal PNG writer (8-bit RGB), standard library only, written atomically.

Pictures of the demo must work on any machine, including ones without an OpenGL backend or
matplotlib, so images are encoded here with :mod:`zlib` (PNG spec, ISO/IEC 15948: signature,
IHDR, one IDAT with filter type 0 on every row, IEND).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from afford_sim.errors import ShapeError
from afford_sim.io.atomic import atomic_open

__all__ = ["encode_png", "write_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, body: bytes) -> bytes:
    crc = zlib.crc32(kind + body) & 0xFFFFFFFF
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)


def encode_png(image: np.ndarray) -> bytes:
    """Encode an RGB image as PNG bytes.

    Parameters
    ----------
    image : (h, w, 3) uint8
        Pixels, row 0 at the top.

    Returns
    -------
    data : bytes
        The PNG file content.

    Raises
    ------
    ShapeError
        If the image is not ``(h, w, 3)`` uint8 with ``h, w >= 1``.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8 or min(img.shape[:2]) < 1:
        raise ShapeError(
            f"image: expected an (h, w, 3) uint8 array, found shape {img.shape} dtype {img.dtype}; "
            "convert with np.clip(x, 0, 255).astype(np.uint8)"
        )
    h, w, _ = img.shape
    rows = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (
        _SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB image to ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    path : str or Path
        Output file.
    image : (h, w, 3) uint8
        Pixels, row 0 at the top.
    """
    data = encode_png(image)
    with atomic_open(Path(path)) as fh:
        fh.write(data)
