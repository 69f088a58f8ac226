import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from afford_sim.errors import ShapeError
from afford_sim.io.formats.png import encode_png, write_png


def _decode(data: bytes) -> np.ndarray:
    """A minimal reader for what encode_png writes (filter 0, one IDAT)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, {}
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n : pos + 12 + n])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF
        chunks[kind] = body
        pos += 12 + n
    w, h, depth, colour, *_ = struct.unpack(">IIBBBBB", chunks[b"IHDR"])
    assert (depth, colour) == (8, 2)
    raw = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), dtype=np.uint8).reshape(h, 1 + 3 * w)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(h, w, 3)


def test_png_round_trip(rng: np.random.Generator, tmp_path: Path) -> None:
    img = rng.integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    assert np.array_equal(_decode(encode_png(img)), img)
    write_png(tmp_path / "a.png", img)
    assert np.array_equal(_decode((tmp_path / "a.png").read_bytes()), img)
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]  # no temporary left


BAD = [np.zeros((4, 4)), np.zeros((4, 4, 3)), np.zeros((0, 4, 3), np.uint8)]


@pytest.mark.parametrize("bad", BAD)
def test_png_rejects_non_rgb8(bad: np.ndarray) -> None:
    with pytest.raises(ShapeError, match="uint8"):
        encode_png(bad)
