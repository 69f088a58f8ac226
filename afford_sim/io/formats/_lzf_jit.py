"""numba kernel of :func:`afford_sim.io.formats.lzf.lzf_decompress` (imported only through it).

Module-level so that numba caches the compiled code beside this file (``cache=True``). The
kernel decodes into a preallocated buffer of the declared size and, instead of raising, returns
a status and the numbers the Python wrapper needs for the same error message the pure-Python
decoder gives (``lzf._decompress_py``, the reference the tests compare with).
"""

# mypy: disable-error-code="no-untyped-def"

from __future__ import annotations

from numba import njit

__all__ = ["OK", "decompress_into"]

OK = 0
LITERAL_TRUNCATED = 1  # a = run length, b = token offset, c = bytes missing
LITERAL_OVERRUN = 2  # a = decoded so far, b = run length, c = token offset
REF_TRUNCATED = 3  # b = token offset
REF_BEFORE_START = 4  # a = bytes back, b = token offset, c = decoded so far
REF_OVERRUN = 5  # a = decoded so far, b = length, c = token offset
SHORT = 6  # a = decoded


@njit(cache=True, nogil=True)
def decompress_into(src, out, status):
    """Decode ``src`` (uint8) into ``out`` (uint8, the declared size); fill ``status`` (4,)."""
    n = src.shape[0]
    size = out.shape[0]
    ip = 0
    pos = 0
    while ip < n:
        ctrl = int(src[ip])
        ip += 1
        if ctrl < 32:
            run = ctrl + 1
            end = ip + run
            if end > n:
                status[0], status[1], status[2], status[3] = LITERAL_TRUNCATED, run, ip - 1, end - n
                return
            if pos + run > size:
                status[0], status[1], status[2], status[3] = LITERAL_OVERRUN, pos, run, ip - 1
                return
            for k in range(run):
                out[pos + k] = src[ip + k]
            pos += run
            ip = end
            continue
        length = ctrl >> 5
        if length == 7:
            if ip >= n:
                status[0], status[1], status[2], status[3] = REF_TRUNCATED, 0, ip - 1, 0
                return
            length += int(src[ip])
            ip += 1
        if ip >= n:
            status[0], status[1], status[2], status[3] = REF_TRUNCATED, 0, ip - 1, 0
            return
        length += 2
        ref = pos - ((ctrl & 0x1F) << 8) - int(src[ip]) - 1
        ip += 1
        if ref < 0:
            status[0], status[1], status[2], status[3] = REF_BEFORE_START, pos - ref, ip - 2, pos
            return
        if pos + length > size:
            status[0], status[1], status[2], status[3] = REF_OVERRUN, pos, length, ip - 2
            return
        for k in range(length):  # byte by byte: an overlapping copy repeats its pattern
            out[pos + k] = out[ref + k]
        pos += length
    status[0], status[1], status[2], status[3] = (SHORT if pos < size else OK), pos, 0, 0
