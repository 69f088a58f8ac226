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


def _outcome(fn, data: bytes, size: int) -> tuple[str, bytes | str]:  # type: ignore[no-untyped-def]
    try:
        return "ok", fn(data, size)
    except LZFError as err:
        return "error", str(err)


def test_compiled_decoder_equals_the_pure_python_reference_on_mangled_streams() -> None:
    """Every outcome, bytes or error message, of the compiled decoder is the reference's, on
    valid streams and on 1,500 mangled ones (bytes flipped, cut, sizes declared wrong)."""
    from afford_sim.io.formats.lzf import _decompress_py

    rng = np.random.default_rng(7)
    kinds: dict[str, int] = {}
    for case in range(1_500):
        n = int(rng.integers(0, 3_000))
        data = rng.choice(np.frombuffer(b"abcab\x00\x00", np.uint8), size=n).tobytes()
        stream = bytearray(lzf_compress(data))
        size = n
        how = case % 5
        if how == 1 and stream:
            for _ in range(int(rng.integers(1, 4))):
                stream[int(rng.integers(len(stream)))] = int(rng.integers(256))
        elif how == 2 and stream:
            del stream[int(rng.integers(len(stream))):]
        elif how == 3:
            size = max(0, n + int(rng.integers(-40, 40)))
        elif how == 4:
            stream = bytearray(rng.integers(0, 256, int(rng.integers(1, 200)), dtype=np.uint8))
            size = int(rng.integers(0, 2_000))
        got = _outcome(lzf_decompress, bytes(stream), size)
        want = _outcome(_decompress_py, bytes(stream), size)
        assert got == want, (case, how)
        kind = got[0] if got[0] == "ok" else str(got[1]).split(":")[0][:40]
        kinds[kind] = kinds.get(kind, 0) + 1
    assert kinds.get("ok", 0) > 300 and len(kinds) >= 5, kinds  # valid and several error kinds


@pytest.mark.real_data
def test_compiled_decoder_reads_a_kinect_capture_as_the_reference(real_data_dir) -> None:  # type: ignore[no-untyped-def]
    import struct

    from afford_sim.io.formats.lzf import _decompress_py

    path = real_data_dir / "sensor" / "learn3.pcd"
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared sensor captures)")
    raw = path.read_bytes()
    start = raw.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    csize, usize = struct.unpack("<II", raw[start : start + 8])
    body = raw[start + 8 : start + 8 + csize]
    assert lzf_decompress(body, usize) == _decompress_py(body, usize)
