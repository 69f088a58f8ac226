"""LZF, the codec of PCL's ``DATA binary_compressed``: compression, and compiled decompression.

The stream format is liblzf's (Marc Lehmann), with no header. A stream is a sequence of tokens,
each starting with a control byte ``ctrl``:

* ``ctrl < 32``: a literal run; the next ``ctrl + 1`` bytes are copied to the output.
* ``ctrl >= 32``: a back-reference. ``len = ctrl >> 5``; if ``len == 7`` the next byte is added
  to it. Then one more byte ``low`` gives the distance
  ``((ctrl & 0x1f) << 8) + low + 1`` back from the end of the output, and ``len + 2`` bytes are
  copied from there, byte by byte (so a copy may overlap its own output, which repeats a
  pattern).

Back-references thus cover 3 to 264 bytes at distances 1 to 8192. PCL writes a
``binary_compressed`` body as ``uint32 compressed_size, uint32 uncompressed_size`` followed by
one such stream; see :mod:`afford_sim.io.formats.pcd`.
"""

from __future__ import annotations

import numpy as np

from afford_sim.errors import AffordSimError

__all__ = ["LZFError", "lzf_compress", "lzf_decompress"]

_MAX_LITERAL = 32
"""Longest literal run one control byte can announce, bytes."""
_MAX_DISTANCE = 1 << 13
"""Farthest a back-reference can reach, bytes."""
_MAX_MATCH = 264
"""Longest back-reference, bytes (7 + 255 + 2)."""
_MIN_MATCH = 3
"""Shortest back-reference worth emitting, bytes."""


class LZFError(AffordSimError, ValueError):
    """An LZF stream is truncated or refers to data before its start.

    Readers catch it and raise :class:`~afford_sim.errors.FileFormatError` naming the file.
    """


def lzf_decompress(data: bytes, expected_size: int) -> bytes:
    """Decompress one LZF stream.

    Parameters
    ----------
    data : bytes
        The compressed stream, without any size header.
    expected_size : int
        Number of bytes the stream must decompress to (>= 0). Decoding stops, with
        :class:`LZFError`, at the first token that would write past it, so a corrupt or
        malicious stream never allocates more than ``expected_size`` bytes.

    Returns
    -------
    out : bytes
        The ``expected_size`` decompressed bytes.

    Raises
    ------
    LZFError
        If ``expected_size`` is negative, the stream ends inside a token, a back-reference
        points before the start of the output, a token would write past ``expected_size``, or
        the output is shorter than ``expected_size``.

    Notes
    -----
    A compiled (numba) loop over tokens into a buffer of ``expected_size`` bytes: learn3.pcd's
    2.1 MB body (6.1 MB decoded, 663k tokens) took 0.63 s in the pure-Python loop that stays as
    the reference (:func:`_decompress_py`, the same bytes and the same errors, tested) and
    takes a few milliseconds compiled. The first use on a machine compiles it (about a second;
    cached beside the module after that), and each process pays numba's load once: a
    standalone read of learn3 is 0.64-0.80 s against 0.53-0.55 s in Python, while a process
    that detects (and so loads numba anyway) saves the decoding.
    """
    if expected_size < 0:
        raise LZFError(f"expected a non-negative decompressed size, found {expected_size}")
    from afford_sim.io.formats import _lzf_jit

    src = np.frombuffer(bytes(data), dtype=np.uint8)
    # a token's output is at most 88 times its input (264 bytes from a 3-byte reference), so a
    # size header beyond that cannot be met: the buffer is never larger than the stream can
    # fill (a hostile header must not allocate gigabytes), and decoding ends short, as it would
    out = np.zeros(min(expected_size, _MAX_MATCH * len(src) // 3 + _MAX_MATCH), dtype=np.uint8)
    status = np.zeros(4, dtype=np.int64)
    _lzf_jit.decompress_into(src, out, status)
    code, a, b, c = (int(x) for x in status)
    if code == _lzf_jit.OK:
        if len(out) == expected_size:
            return out.tobytes()
        code = _lzf_jit.SHORT  # a capped buffer filled (unreachable by the bound): still short
    if code == _lzf_jit.LITERAL_TRUNCATED:
        raise LZFError(
            f"LZF stream truncated: a literal run of {a} bytes at input offset {b} needs {c} "
            "more bytes than the stream holds"
        )
    if code == _lzf_jit.LITERAL_OVERRUN:
        raise _overrun(a, b, c, expected_size)
    if code == _lzf_jit.REF_TRUNCATED:
        raise LZFError(f"LZF stream truncated inside the back-reference at offset {b}")
    if code == _lzf_jit.REF_BEFORE_START:
        raise LZFError(
            f"LZF back-reference at input offset {b} reaches {a} bytes back but only {c} bytes "
            "have been decoded; the stream is corrupt"
        )
    if code == _lzf_jit.REF_OVERRUN:
        raise _overrun(a, b, c, expected_size)
    raise LZFError(
        f"LZF stream decompressed to {a} bytes, expected {expected_size}; the stream is "
        "truncated or corrupt"
    )


def _decompress_py(data: bytes, expected_size: int) -> bytes:
    """Decompress as :func:`lzf_decompress` does, in a pure-Python loop.

    The reference the compiled loop is tested against: each literal run and back-reference is
    copied as one slice.
    """
    if expected_size < 0:
        raise LZFError(f"expected a non-negative decompressed size, found {expected_size}")
    src = bytes(data)
    n = len(src)
    out = bytearray()
    ip = 0
    while ip < n:
        ctrl = src[ip]
        ip += 1
        if ctrl < 32:
            end = ip + ctrl + 1
            if end > n:
                raise LZFError(
                    f"LZF stream truncated: a literal run of {ctrl + 1} bytes at input offset "
                    f"{ip - 1} needs {end - n} more bytes than the stream holds"
                )
            if len(out) + ctrl + 1 > expected_size:
                raise _overrun(len(out), ctrl + 1, ip - 1, expected_size)
            out += src[ip:end]
            ip = end
            continue
        length = ctrl >> 5
        if length == 7:
            if ip >= n:
                raise LZFError(f"LZF stream truncated inside the back-reference at offset {ip - 1}")
            length += src[ip]
            ip += 1
        if ip >= n:
            raise LZFError(f"LZF stream truncated inside the back-reference at offset {ip - 1}")
        length += 2
        pos = len(out)
        ref = pos - ((ctrl & 0x1F) << 8) - src[ip] - 1
        ip += 1
        if ref < 0:
            raise LZFError(
                f"LZF back-reference at input offset {ip - 2} reaches {pos - ref} bytes back "
                f"but only {pos} bytes have been decoded; the stream is corrupt"
            )
        if pos + length > expected_size:
            raise _overrun(pos, length, ip - 2, expected_size)
        if ref + length <= pos:
            out += out[ref : ref + length]
        else:  # overlapping copy: the pattern out[ref:pos] repeats
            chunk = out[ref:pos]
            out += (chunk * (length // len(chunk) + 1))[:length]
    if len(out) < expected_size:
        raise LZFError(
            f"LZF stream decompressed to {len(out)} bytes, expected {expected_size}; the stream "
            "is truncated or corrupt"
        )
    return bytes(out)


def _overrun(pos: int, length: int, offset: int, expected_size: int) -> LZFError:
    return LZFError(
        f"LZF stream decompresses past the declared {expected_size} bytes: the token at input "
        f"offset {offset} adds {length} bytes to the {pos} already decoded; the stream or its "
        "size header is corrupt"
    )


def _emit_literals(out: bytearray, src: bytes, start: int, stop: int) -> None:
    for i in range(start, stop, _MAX_LITERAL):
        j = min(i + _MAX_LITERAL, stop)
        out.append(j - i - 1)
        out += src[i:j]


def lzf_compress(data: bytes) -> bytes:
    """Compress bytes into one LZF stream that :func:`lzf_decompress` (and liblzf) reads.

    Parameters
    ----------
    data : bytes
        Bytes to compress.

    Returns
    -------
    stream : bytes
        The LZF stream, without any size header. Empty input gives an empty stream.

    Notes
    -----
    Greedy matching with a hash table on 3-byte keys, like liblzf, in pure Python: about
    1 MB/s, meant for writing test fixtures and modest clouds rather than speed.
    """
    src = bytes(data)
    n = len(src)
    out = bytearray()
    table: dict[bytes, int] = {}
    lit_start = 0
    ip = 0
    last_key = n - _MIN_MATCH
    while ip <= last_key:
        key = src[ip : ip + _MIN_MATCH]
        ref = table.get(key)
        table[key] = ip
        if ref is None or ip - ref > _MAX_DISTANCE:
            ip += 1
            continue
        limit = min(_MAX_MATCH, n - ip)
        length = _MIN_MATCH
        while length < limit and src[ref + length] == src[ip + length]:
            length += 1
        _emit_literals(out, src, lit_start, ip)
        off = ip - ref - 1
        code = length - 2
        if code < 7:
            out.append((code << 5) | (off >> 8))
        else:
            out.append((7 << 5) | (off >> 8))
            out.append(code - 7)
        out.append(off & 0xFF)
        for p in range(ip + 1, min(ip + length, last_key + 1)):
            table[src[p : p + _MIN_MATCH]] = p
        ip += length
        lit_start = ip
    _emit_literals(out, src, lit_start, n)
    return bytes(out)
