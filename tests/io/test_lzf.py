"""LZF codec: hand-built streams in liblzf's format, round trips and corrupt streams."""

from __future__ import annotations

import numpy as np
import pytest

from afford_sim.io.formats.lzf import LZFError, lzf_compress, lzf_decompress


def test_literal_run() -> None:
    assert lzf_decompress(bytes([0x02]) + b"abc", 3) == b"abc"


def test_back_reference() -> None:
    # "abcd" then len (1 + 2) = 3 from distance (0 << 8) + 3 + 1 = 4: "abc"
    assert lzf_decompress(bytes([0x03]) + b"abcd" + bytes([0x20, 0x03]), 7) == b"abcdabc"


def test_overlapping_back_reference_repeats() -> None:
    # "ab" then len 5 + 2 = 7 from distance 2: the pattern runs on into its own output
    assert lzf_decompress(bytes([0x01]) + b"ab" + bytes([0xA0, 0x01]), 9) == b"ababababa"


def test_extended_length_and_far_distance() -> None:
    head = bytes(range(32)) * 9 + bytes(range(12))  # 300 bytes, 10 literal tokens
    stream = b"".join(
        bytes([len(head[i : i + 32]) - 1]) + head[i : i + 32] for i in range(0, 300, 32)
    )
    # len 7 + 200 + 2 = 209 from distance (1 << 8) + 43 + 1 = 300: copy from the very start
    stream += bytes([0xE0 | 0x01, 200, 43])
    assert lzf_decompress(stream, 509) == head + head[:209]


@pytest.mark.parametrize("n", [0, 1, 2, 3, 31, 32, 33, 1000, 20_000])
def test_round_trip(n: int) -> None:
    rng = np.random.default_rng(n)
    data = rng.choice(np.frombuffer(b"aab\x00", np.uint8), size=n).tobytes()
    assert lzf_decompress(lzf_compress(data), n) == data


def test_round_trip_incompressible_and_repetitive() -> None:
    noise = np.random.default_rng(5).bytes(5000)
    assert lzf_decompress(lzf_compress(noise), 5000) == noise
    zeros = bytes(100_000)
    stream = lzf_compress(zeros)
    assert len(stream) < 2_000  # long back-references
    assert lzf_decompress(stream, len(zeros)) == zeros


@pytest.mark.parametrize(
    ("stream", "size", "pattern"),
    [
        (bytes([0x05]) + b"abc", 6, "literal run of 6 bytes"),
        (bytes([0x00]) + b"a" + bytes([0x20]), 4, "truncated inside the back-reference"),
        (bytes([0x00]) + b"a" + bytes([0xE0]), 4, "truncated inside the back-reference"),
        (bytes([0x00]) + b"a" + bytes([0x20, 0x05]), 4, "reaches 6 bytes back but only 1"),
        (bytes([0x02]) + b"abc", 4, "decompressed to 3 bytes, expected 4"),
    ],
)
def test_corrupt_streams(stream: bytes, size: int, pattern: str) -> None:
    with pytest.raises(LZFError, match=pattern):
        lzf_decompress(stream, size)


# Produced by the reference C liblzf 3.6 (lzf_compress, through the pylzf binding) for the bytes
# below; it has overlapping and extended back-references. Kept as a literal so the test needs
# no C library.
LIBLZF_DATA = b"afford_sim LZF check: " + b"abcabcabcabc" * 3 + bytes(40) + b"the end, the end."
LIBLZF_STREAM = bytes.fromhex(
    "186166666f72645f73696d204c5a4620636865636b3a20616263e018020000e01e000874686520656e642c20"
    "800801642e"
)


def test_reads_a_stream_from_the_reference_liblzf() -> None:
    assert lzf_decompress(LIBLZF_STREAM, len(LIBLZF_DATA)) == LIBLZF_DATA
