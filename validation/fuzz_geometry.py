"""Fuzzing mutations of geometry files: PLY and PCD headers, OBJ and STL tokens, LZF streams.

Header mutators parse the header up to ``end_header`` (PLY) or ``DATA`` (PCD) and change one
field: element counts, property and list types, encodings, value counts, sizes, the
``binary_compressed`` size words. They fall back to generic edits on unparseable input.
"""

from __future__ import annotations

import math
import struct

from fuzz_bytes import (
    EXTREME_NUMBERS_TEXT,
    MutationContext,
    Rng,
    bit_flip,
    choice,
    join_header,
    line_delete,
    number_replace,
    pos,
    split_header,
    split_lines,
    word_replace,
)

_PLY_TYPES = (
    "char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8",
    "int16", "uint16", "int32", "uint32", "float32", "float64", "float128", "half", "list",
    "string", "", "int64", "uchar uchar",
)  # fmt: skip
_PLY_FORMATS = ("ascii", "binary_little_endian", "binary_big_endian", "binary_middle_endian",
                "binary", "")  # fmt: skip


def ply_header(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    split = split_header(data, b"end_header")
    if split is None:
        return word_replace(data, rng, ctx)
    lines, body = split
    elements = [i for i, ln in enumerate(lines) if ln.startswith(b"element")]
    props = [i for i, ln in enumerate(lines) if ln.startswith(b"property")]
    fmts = [i for i, ln in enumerate(lines) if ln.startswith(b"format")]
    op = int(rng.integers(9))
    if op <= 2 and elements:  # element count
        i = choice(rng, elements)
        words = lines[i].split()
        if len(words) >= 3:
            words[2] = choice(rng, EXTREME_NUMBERS_TEXT).encode()
            lines[i] = b" ".join(words)
    elif op <= 4 and props:  # property type / list types
        i = choice(rng, props)
        words = lines[i].split()
        slots = [k for k in range(1, len(words) - 1)] or [1]
        k = choice(rng, slots)
        new = choice(rng, _PLY_TYPES).encode()
        if k < len(words):
            words[k] = new
        if rng.random() < 0.2:  # scalar <-> list
            if words[1:2] == [b"list"]:
                words = [b"property", words[-2] if len(words) > 3 else b"int", words[-1]]
            else:
                words = [b"property", b"list", choice(rng, _PLY_TYPES).encode(), *words[1:]]
        lines[i] = b" ".join(words)
    elif op == 5 and fmts:
        i = fmts[0]
        version = choice(rng, ("1.0", "2.0", "-1", "nan", ""))
        lines[i] = f"format {choice(rng, _PLY_FORMATS)} {version}".encode()
    elif op == 6:  # structure: drop / duplicate / move a header line
        i = pos(rng, len(lines))
        r = rng.random()
        if r < 0.4:
            del lines[i]
        elif r < 0.8:
            lines.insert(pos(rng, len(lines) + 1), lines[i])
        else:
            j = pos(rng, len(lines))
            lines[i], lines[j] = lines[j], lines[i]
    elif op == 7 and props:  # rename a property (duplicates, missing x y z)
        i = choice(rng, props)
        words = lines[i].split()
        words[-1] = choice(rng, (b"x", b"y", b"z", b"nx", b"vertex_indices", b"", b"red"))
        lines[i] = b" ".join(words)
    else:  # odd extras
        extra = choice(rng, (b"comment " + b"c" * 100_000, b"obj_info x", b"element", b"ply",
                              b"property", b"element edge 2\nproperty int vertex1"))  # fmt: skip
        lines.insert(1 + pos(rng, len(lines)), extra)
    return join_header(lines, body)


def ply_list_count(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Change the length prefix of an ASCII face line (``3 a b c`` -> ``255 a b c``)."""
    split = split_header(data, b"end_header")
    if split is None or b"ascii" not in b"".join(split[0]):
        return ply_header(data, rng, ctx)
    lines, body = split
    rows = body.split(b"\n")
    faces = [i for i, r in enumerate(rows) if r.startswith(b"3 ")]
    if not faces:
        return number_replace(data, rng, ctx)
    i = choice(rng, faces)
    words = rows[i].split()
    words[0] = choice(rng, ("0", "1", "2", "4", "255", "-1", "1e9", "2.5", "nan")).encode()
    rows[i] = b" ".join(words)
    return join_header(lines, b"\n".join(rows))


# --- PCD ----------------------------------------------------------------------------------------

_PCD_ALTERNATIVES: dict[bytes, tuple[str, ...]] = {
    b"SIZE": ("1", "2", "3", "4", "8", "16", "0", "-4"),
    b"TYPE": ("I", "U", "F", "X", "f", "FF"),
    b"COUNT": ("0", "1", "2", "3", "1000000", "-1"),
    b"DATA": ("ascii", "binary", "binary_compressed", "binary_Compressed", "compressed"),
    b"VERSION": ("0.7", ".7", "0.5", "2", "x"),
    b"FIELDS": ("x", "y", "z", "rgb", "_", "normal_x", "x"),
}


def pcd_header(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    split = split_header(data, b"DATA")
    if split is None:
        return word_replace(data, rng, ctx)
    lines, body = split
    keyed = [i for i, ln in enumerate(lines) if ln[:1].isalpha()]
    if not keyed:
        return word_replace(data, rng, ctx)
    i = choice(rng, keyed)
    words = lines[i].split()
    op = int(rng.integers(6))
    if op <= 2 and len(words) > 1:  # one value
        k = 1 + pos(rng, len(words) - 1)
        alt = _PCD_ALTERNATIVES.get(words[0], ())
        pool = alt if alt and rng.random() < 0.5 else EXTREME_NUMBERS_TEXT
        words[k] = choice(rng, pool).encode()
    elif op == 3 and len(words) > 1:  # one value too few or too many
        if rng.random() < 0.5:
            del words[1 + pos(rng, len(words) - 1)]
        else:
            words.insert(1 + pos(rng, len(words)), words[-1])
    elif op == 4:  # drop, duplicate or move a line
        r = rng.random()
        if r < 0.4:
            del lines[i]
            return join_header(lines, body)
        j = pos(rng, len(lines))
        if r < 0.7:
            lines.insert(j, lines[i])
        else:
            lines[i], lines[j] = lines[j], lines[i]
        return join_header(lines, body)
    else:  # consistent count change: WIDTH and POINTS together
        n = choice(rng, EXTREME_NUMBERS_TEXT).encode()
        lines = [b"WIDTH " + n if ln.startswith(b"WIDTH") else ln for ln in lines]
        lines = [b"POINTS " + n if ln.startswith(b"POINTS") else ln for ln in lines]
        return join_header(lines, body)
    lines[i] = b" ".join(words)
    return join_header(lines, body)


def pcd_compressed_sizes(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Overwrite the two uint32 sizes that open a ``binary_compressed`` body."""
    split = split_header(data, b"DATA")
    if split is None or b"binary_compressed" not in split[0][-1] or len(split[1]) < 8:
        return pcd_header(data, rng, ctx)
    lines, body = split
    compressed, raw = struct.unpack_from("<II", body)
    pool = (0, 1, 7, 8, 2**31, 2**32 - 1, compressed + 1, compressed - 1, raw + 1, raw * 1000)
    values = [compressed, raw]
    values[pos(rng, 2)] = choice(rng, pool) % 2**32
    return join_header(lines, struct.pack("<II", *values) + body[8:])


def pcd_body_float(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Put NaN, inf or huge float32 bit patterns into a binary body."""
    split = split_header(data, b"DATA")
    if split is None or len(split[1]) < 4:
        return bit_flip(data, rng, ctx)
    lines, body = split
    value = struct.pack("<f", choice(rng, (math.nan, math.inf, -math.inf, 3.4e38, 1e-45)))
    at = 4 * pos(rng, len(body) // 4)
    return join_header(lines, body[:at] + value + body[at + 4 :])


# --- OBJ / STL / LZF ----------------------------------------------------------------------------

_OBJ_CORNERS = (
    "0", "-1", "-999999", "2147483648", "99999999999999999999", "1/2/3/4", "1//", "/1", "a",
    "1e3", "1.5", "1/-1", "--1", "+1", "1/1/1", "٣",
)  # fmt: skip


def obj_tokens(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    lines = split_lines(data)
    faces = [i for i, ln in enumerate(lines) if ln.startswith(b"f ")]
    verts = [i for i, ln in enumerate(lines) if ln.startswith(b"v ")]
    r = rng.random()
    if r < 0.45 and faces:
        i = choice(rng, faces)
        words = lines[i].split()
        words[1 + pos(rng, len(words) - 1)] = choice(rng, _OBJ_CORNERS).encode()
        lines[i] = b" ".join(words)
    elif r < 0.8 and verts:
        i = choice(rng, verts)
        words = lines[i].split()
        if rng.random() < 0.2:
            words = words[: 1 + pos(rng, len(words))] if rng.random() < 0.5 else [*words, b"1"]
        else:
            words[1 + pos(rng, len(words) - 1)] = choice(rng, EXTREME_NUMBERS_TEXT).encode()
        lines[i] = b" ".join(words)
    elif r < 0.9:
        n = int(rng.integers(1, 3000 if not ctx.cli else 50))
        lines.append(b"f " + b" ".join(str(1 + k % 4).encode() for k in range(n)))
    else:
        lines.append(choice(rng, (b"f 1 2", b"v 1 2", b"f", b"v", b"vn 0 0 1", b"f 1/1 2/2 3/3")))
    return b"\n".join(lines)


def stl_binary(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    if len(data) < 84 or (data.lstrip()[:5].lower() == b"solid" and b"facet" in data[:400]):
        return stl_ascii(data, rng, ctx)
    n = struct.unpack_from("<I", data, 80)[0]
    r = rng.random()
    if r < 0.4:
        count = choice(rng, (0, 1, n - 1, n + 1, 2**31, 2**32 - 1, (len(data) - 84) // 50))
        return data[:80] + struct.pack("<I", count % 2**32) + data[84:]
    if r < 0.6:  # a binary file whose header says "solid"
        return b"solid " + data[6:]
    if r < 0.9 and n:
        value = struct.pack("<f", choice(rng, (math.nan, math.inf, -math.inf, 3.4e38, 1e-45)))
        at = 84 + 50 * pos(rng, n) + 4 * pos(rng, 12)
        return data[:at] + value + data[at + 4 :]
    return data[:84] + data[84:] * 2


def stl_ascii(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    lines = split_lines(data)
    r = rng.random()
    verts = [i for i, ln in enumerate(lines) if ln.strip().startswith(b"vertex")]
    if r < 0.5 and verts:
        i = choice(rng, verts)
        words = lines[i].split()
        if rng.random() < 0.3:
            words = words[:3] if rng.random() < 0.5 else [*words, b"1"]
        else:
            words[1 + pos(rng, len(words) - 1)] = choice(rng, EXTREME_NUMBERS_TEXT).encode()
        lines[i] = b" ".join(words)
        return b"\n".join(lines)
    keywords = (b"facet", b"endfacet", b"outer", b"endloop", b"endsolid", b"solid")
    keyed = [i for i, ln in enumerate(lines) if ln.strip().split(b" ")[0] in keywords]
    if not keyed:
        return line_delete(data, rng, ctx)
    i = choice(rng, keyed)
    if rng.random() < 0.5:
        del lines[i]
    else:
        lines.insert(i, lines[i])
    return b"\n".join(lines)


def lzf_stream(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """LZF target files are ``<uint32 expected size><stream>``: change the size or a token."""
    if len(data) < 5:
        return bit_flip(data, rng, ctx)
    expected = struct.unpack_from("<I", data)[0]
    r = rng.random()
    if r < 0.4:
        new = choice(rng, (0, 1, expected - 1, expected + 1, 2**31, 2**32 - 1, expected * 100))
        return struct.pack("<I", new % 2**32) + data[4:]
    buf = bytearray(data)
    at = 4 + pos(rng, len(buf) - 4)
    if r < 0.7:  # a back-reference far behind the output start
        buf[at] = 0xE0 | int(rng.integers(32))
        if at + 1 < len(buf):
            buf[at + 1] = 0xFF
    else:  # a literal run that overruns the stream
        buf[at] = 31
    return bytes(buf)


# --- zip / npy ----------------------------------------------------------------------------------
