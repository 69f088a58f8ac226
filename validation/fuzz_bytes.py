"""Fuzzing mutations, part 1: the shared vocabulary, generic byte edits and text (line) edits.

Every mutator is ``fn(data: bytes, rng: numpy.random.Generator, ctx: MutationContext) -> bytes``
and draws all its randomness from ``rng``, so a case is reproducible from its seed. Format-aware
mutators live beside this module (``fuzz_geometry``, ``fuzz_zip``, ``fuzz_arrays``,
``fuzz_trees``); ``fuzz_mutators`` holds the registry. Used by ``validation/fuzzing.py``; no part
of the afford_sim package.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Rng = np.random.Generator


@dataclass
class MutationContext:
    """What a mutator may look at besides its input.

    Attributes
    ----------
    others : list of bytes
        Other seeds of the same format (for splicing).
    cli : bool
        The case feeds a CLI command: keep repetitions small (a detection repeated 10,000 times
        is 10,000 physics runs, which says nothing about the reader).
    """

    others: list[bytes] = field(default_factory=list)
    cli: bool = False


Mutator = Callable[[bytes, Rng, MutationContext], bytes]

# --- values -------------------------------------------------------------------------------------

EXTREME_NUMBERS_TEXT: tuple[str, ...] = (
    "0", "-1", "1", "-0", "+5", "1.5", "0.5", "2147483647", "2147483648", "-2147483649",
    "4294967295", "4294967296", "9223372036854775807", "9223372036854775808",
    "-9223372036854775809", "18446744073709551616", "16777217", "1e20", "-1e20", "1e308",
    "1e400", "-1e400", "1e-320", "inf", "-inf", "nan", "NaN", "-nan", "0x10", "1_000", "1e",
    "9" * 400, "-" + "9" * 400, "٣", "１２", "",
)  # fmt: skip
"""Replacement tokens for numbers in text formats."""
EXTREME_WORDS_TEXT: tuple[str, ...] = (
    "abc", "x", "vertex", "face", "list", "end_header", "DATA", "\x00", "é", "\ufeff", "\\",
    '"', "#", "A" * 100_000, "ply", "solid",
)  # fmt: skip
"""Replacement tokens for words in text formats (the long one is 100 kB)."""
EXTREME_INTS: tuple[int, ...] = (
    0, 1, -1, 2, 3, 255, 256, 65535, 65536, 2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**53 + 1,
    2**62, 2**63 - 1, -(2**63), 10**12,
)  # fmt: skip
EXTREME_FLOATS: tuple[float, ...] = (
    0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 1e20, -1e20, 1e300, -1e300, 1e-300, 5e-324, math.inf,
    -math.inf, math.nan, 3.4e38, 1e-45,
)  # fmt: skip
INTERESTING_BYTES = (0x00, 0xFF, 0x7F, 0x80, 0x20, 0x0A, 0x0D, 0x2D, 0x39, 0x01, 0xFE)


def choice(rng: Rng, seq: Any) -> Any:
    return seq[int(rng.integers(len(seq)))]


def pos(rng: Rng, n: int) -> int:
    return int(rng.integers(n)) if n > 0 else 0


def span(rng: Rng, n: int) -> tuple[int, int]:
    """A random ``[a, b)`` inside ``n`` bytes, short spans more likely."""
    if n == 0:
        return 0, 0
    a = pos(rng, n)
    length = 1 + int(rng.geometric(0.05)) if rng.random() < 0.8 else pos(rng, n - a) + 1
    return a, min(n, a + length)


# --- generic byte mutations --------------------------------------------------------------------


def bit_flip(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    if not data:
        return b"\x00"
    buf = bytearray(data)
    for _ in range(1 + int(rng.geometric(0.5))):
        i = pos(rng, len(buf))
        buf[i] ^= 1 << int(rng.integers(8))
    return bytes(buf)


def byte_set(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    if not data:
        return bytes([choice(rng, INTERESTING_BYTES)])
    buf = bytearray(data)
    for _ in range(1 + int(rng.geometric(0.4))):
        buf[pos(rng, len(buf))] = choice(rng, INTERESTING_BYTES)
    return bytes(buf)


def truncate(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    n = len(data)
    if n == 0:
        return data
    r = rng.random()
    if r < 0.4:
        cut = n - 1 - pos(rng, min(n, 64))
    elif r < 0.6:
        cut = pos(rng, min(n, 512))
    else:
        cut = pos(rng, n)
    return data[:cut]


def delete_chunk(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    a, b = span(rng, len(data))
    return data[:a] + data[b:]


def duplicate_chunk(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    a, b = span(rng, len(data))
    chunk = data[a:b]
    times = 1 if rng.random() < 0.7 else int(rng.integers(2, 64))
    at = pos(rng, len(data) + 1)
    return data[:at] + chunk * times + data[at:]


def insert_random(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    at = pos(rng, len(data) + 1)
    junk = rng.integers(0, 256, size=1 + int(rng.geometric(0.1)), dtype=np.uint8).tobytes()
    return data[:at] + junk + data[at:]


def overwrite_int(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Write an extreme 1-, 2-, 4- or 8-byte integer (either byte order) at a random offset."""
    width = choice(rng, (1, 2, 4, 8))
    value = choice(rng, EXTREME_INTS) % (1 << (8 * width))
    raw = value.to_bytes(width, "little" if rng.random() < 0.7 else "big")
    at = pos(rng, max(1, len(data) - width + 1))
    return data[:at] + raw + data[at + width :]


def splice(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Head of this input, tail of another seed of the same format."""
    if not ctx.others:
        return duplicate_chunk(data, rng, ctx)
    other = choice(rng, ctx.others)
    return data[: pos(rng, len(data) + 1)] + other[pos(rng, len(other) + 1) :]


def swap_chunks(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    a, b = span(rng, len(data))
    c, d = span(rng, len(data))
    if b > c and d > a:  # overlapping: just move one
        return data[:a] + data[b:] + data[a:b]
    if c < a:
        a, b, c, d = c, d, a, b
    return data[:a] + data[c:d] + data[b:c] + data[a:b] + data[d:]


def append_junk(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    tail = choice(rng, (b"\x00" * 1000, b"\n" * 10, b"garbage\n", data[-64:] * 8, b"\xff" * 7))
    return data + tail


BYTE_MUTATORS: list[tuple[Mutator, float]] = [
    (bit_flip, 3), (byte_set, 2), (truncate, 3), (delete_chunk, 1.5), (duplicate_chunk, 1.5),
    (insert_random, 1), (overwrite_int, 2), (splice, 1), (swap_chunks, 0.5), (append_junk, 0.5),
]  # fmt: skip

# --- text mutations -----------------------------------------------------------------------------

_NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_WORD = re.compile(rb"[^\s]+")


def split_lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def line_delete(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    lines = split_lines(data)
    del lines[pos(rng, len(lines))]
    return b"\n".join(lines)


def line_duplicate(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    lines = split_lines(data)
    i = pos(rng, len(lines))
    times = 1 if rng.random() < 0.6 else int(rng.integers(2, 20 if ctx.cli else 2000))
    lines[i:i] = [lines[i]] * times
    return b"\n".join(lines)


def line_swap(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    lines = split_lines(data)
    i, j = pos(rng, len(lines)), pos(rng, len(lines))
    lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines)


def line_from_other(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    if not ctx.others:
        return line_duplicate(data, rng, ctx)
    other = split_lines(choice(rng, ctx.others))
    lines = split_lines(data)
    lines.insert(pos(rng, len(lines) + 1), choice(rng, other))
    return b"\n".join(lines)


def _replace_match(data: bytes, rng: Rng, pattern: re.Pattern[bytes], values: Any) -> bytes:
    matches = list(pattern.finditer(data[:200_000]))
    if not matches:
        return byte_set(data, rng, MutationContext())
    m = choice(rng, matches)
    new = choice(rng, values).encode("utf-8")
    return data[: m.start()] + new + data[m.end() :]


def number_replace(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    return _replace_match(data, rng, _NUMBER, EXTREME_NUMBERS_TEXT)


def word_replace(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    values = EXTREME_WORDS_TEXT + EXTREME_NUMBERS_TEXT
    return _replace_match(data, rng, _WORD, values)


def recode(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Byte-order mark, CRLF, UTF-16, NUL bytes or invalid UTF-8."""
    r = int(rng.integers(6))
    if r == 0:
        return b"\xef\xbb\xbf" + data
    if r == 1:
        return data.replace(b"\n", b"\r\n")
    if r == 2:
        return data.decode("latin-1").encode("utf-16")
    if r == 3:
        return data.replace(b"\n", b"\r")
    at = pos(rng, len(data) + 1)
    return data[:at] + (b"\x00" if r == 4 else b"\xff\xfe\xc3") + data[at:]


TEXT_MUTATORS: list[tuple[Mutator, float]] = [
    (line_delete, 1.5), (line_duplicate, 1.5), (line_swap, 1), (line_from_other, 0.5),
    (number_replace, 4), (word_replace, 2), (recode, 0.7),
]  # fmt: skip

# --- PLY ----------------------------------------------------------------------------------------


def split_header(data: bytes, end: bytes) -> tuple[list[bytes], bytes] | None:
    """Header lines up to and including the line holding ``end``, and the rest."""
    i = data.find(end)
    if i < 0:
        return None
    j = data.find(b"\n", i)
    j = len(data) if j < 0 else j + 1
    head, body = data[:j], data[j:]
    lines = head.split(b"\n")
    return (lines[:-1] if head.endswith(b"\n") else lines), body


def join_header(lines: list[bytes], body: bytes) -> bytes:
    return b"\n".join(lines) + b"\n" + body
