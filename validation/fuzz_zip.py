"""Fuzzing mutations of zip archives and ``.npy`` members (NPZ clouds and descriptor files).

Parses the central directory by hand (so half-broken archives still parse), patches header
fields (compression method, flag bits, sizes, CRC, offsets, entry counts), renames, drops or
duplicates members, rewrites ``.npy`` headers (huge or negative shapes, object and other
dtypes, versions) and plants deflate bombs. :func:`build_zip` writes archives with fixed
timestamps, so mutated bytes depend on the seed only.
"""

from __future__ import annotations

import io
import re
import struct
import zlib
from dataclasses import dataclass

import numpy as np
from fuzz_bytes import MutationContext, Mutator, Rng, choice, overwrite_int, pos

_EOCD = b"PK\x05\x06"
_CENTRAL = b"PK\x01\x02"
_LOCAL = b"PK\x03\x04"


@dataclass
class ZipMember:
    """One member as stored: name, method, compressed bytes, CRC, uncompressed size."""

    name: bytes
    method: int
    raw: bytes
    crc: int
    size: int


def zip_members(data: bytes) -> list[ZipMember] | None:
    """Members of a zip (from its central directory), or None if it does not parse."""
    e = data.rfind(_EOCD)
    if e < 0 or len(data) < e + 22:
        return None
    n, _, cd_off = struct.unpack_from("<HII", data, e + 10)
    out, at = [], cd_off
    try:
        for _ in range(n):
            if data[at : at + 4] != _CENTRAL:
                return None
            (method, crc, csize, usize, nlen, xlen, clen) = struct.unpack_from(
                "<H4xIIIHHH", data, at + 10
            )
            local = struct.unpack_from("<I", data, at + 42)[0]
            name = data[at + 46 : at + 46 + nlen]
            lnlen, lxlen = struct.unpack_from("<HH", data, local + 26)
            start = local + 30 + lnlen + lxlen
            out.append(ZipMember(name, method, data[start : start + csize], crc, usize))
            at += 46 + nlen + xlen + clen
    except struct.error:
        return None
    return out


def deflate(payload: bytes) -> bytes:
    c = zlib.compressobj(6, zlib.DEFLATED, -15)
    return c.compress(payload) + c.flush()


def member(name: str | bytes, payload: bytes, method: int = 8) -> ZipMember:
    raw = deflate(payload) if method == 8 else payload
    name_b = name.encode("utf-8") if isinstance(name, str) else name
    return ZipMember(name_b, method, raw, zlib.crc32(payload), len(payload))


def build_zip(members: list[ZipMember]) -> bytes:
    """A zip with fixed timestamps (deterministic bytes); sizes taken as given."""
    out, central = io.BytesIO(), io.BytesIO()
    for m in members:
        offset = out.tell()
        fixed = struct.pack("<HHHHHIII", 20, 0, m.method, 0, 0x21, m.crc, len(m.raw) % 2**32,
                            m.size % 2**32)  # fmt: skip
        out.write(_LOCAL + fixed + struct.pack("<HH", len(m.name), 0) + m.name + m.raw)
        central.write(_CENTRAL + struct.pack("<H", 20) + fixed)
        central.write(struct.pack("<HHHHHII", len(m.name), 0, 0, 0, 0, 0, offset) + m.name)
        # the local header's (method, flags...) follow the version; central has one more H
    cd = central.getvalue()
    cd_off = out.tell()
    out.write(cd)
    n = len(members) % 65536
    out.write(_EOCD + struct.pack("<HHHHIIH", 0, 0, n, n, len(cd), cd_off, 0))
    return out.getvalue()


def member_payload(m: ZipMember) -> bytes | None:
    try:
        if m.method == 8:
            return zlib.decompress(m.raw, -15)
        if m.method == 0:
            return m.raw
    except zlib.error:
        return None
    return None


def zero_zip_times(data: bytes) -> bytes:
    """Set the DOS time/date of every header of a zip to 1980-01-01 (deterministic corpus)."""
    buf = bytearray(data)
    e = data.rfind(_EOCD)
    n, _, at = struct.unpack_from("<HII", data, e + 10)
    for _ in range(n):
        nlen, xlen, clen = struct.unpack_from("<HHH", data, at + 28)
        local = struct.unpack_from("<I", data, at + 42)[0]
        buf[at + 12 : at + 16] = buf[local + 10 : local + 14] = struct.pack("<HH", 0, 0x21)
        at += 46 + nlen + xlen + clen
    return bytes(buf)


def _header_fields(data: bytes) -> list[tuple[int, str]]:
    """Byte offsets of patchable fields in local and central headers and the end record."""
    fields: list[tuple[int, str]] = []
    for sig, base in ((_LOCAL, 6), (_CENTRAL, 8)):
        start = 0
        while (i := data.find(sig, start)) >= 0:
            fields += [(i + base, "flags"), (i + base + 2, "method"), (i + base + 8, "crc"),
                       (i + base + 12, "csize"), (i + base + 16, "usize"),
                       (i + base + 20, "namelen")]  # fmt: skip
            if sig == _CENTRAL:
                fields.append((i + 42, "offset"))
            start = i + 4
    e = data.rfind(_EOCD)
    if e >= 0:
        fields += [(e + 8, "entries"), (e + 10, "entries"), (e + 12, "cdsize"),
                   (e + 16, "cdoffset"), (e + 20, "commentlen")]  # fmt: skip
    return fields


_WIDTH = {"flags": 2, "method": 2, "namelen": 2, "entries": 2, "commentlen": 2}


def zip_field(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Patch a header field: compression method, flag bits, sizes, CRC, offsets, counts."""
    fields = _header_fields(data)
    if not fields:
        return overwrite_int(data, rng, ctx)
    at, kind = choice(rng, fields)
    width = _WIDTH.get(kind, 4)
    old = int.from_bytes(data[at : at + width], "little")
    if kind == "method":
        new = choice(rng, (0, 1, 6, 8, 9, 12, 14, 93, 95, 98, 99, 0xFFFF))
    elif kind == "flags":
        new = old | choice(rng, (0x1, 0x8, 0x20, 0x40, 0x800, 0x2000, 0xFFFF))
    else:
        new = choice(rng, (0, 1, old + 1, old - 1, old * 1000, 2**31, 2**32 - 1, 0xFFFF))
    new %= 1 << (8 * width)
    return data[:at] + new.to_bytes(width, "little") + data[at + width :]


_MEMBER_NAMES = (
    "points", "points.npy.npy", "POINTS.npy", "../points.npy", "a/b/points.npy", "meta.npy",
    "x" * 300 + ".npy", ".npy", "normals.npy", "\u00e9.npy",
)  # fmt: skip


def zip_members_edit(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Rename, delete, duplicate, reorder or add members (rebuilt with fixed timestamps)."""
    members = zip_members(data)
    if not members:
        return zip_field(data, rng, ctx)
    i = pos(rng, len(members))
    op = int(rng.integers(6))
    if op <= 1:
        members[i].name = choice(rng, _MEMBER_NAMES).encode("utf-8")
    elif op == 2 and len(members) > 1:
        del members[i]
    elif op == 3:
        members.insert(pos(rng, len(members) + 1), members[i])
    elif op == 4:
        members.reverse()
    else:
        payload = choice(rng, (b"not an npy", npy_bytes(np.arange(6.0).reshape(2, 3)), b""))
        members.append(member(choice(rng, ("extra.npy", "junk.txt", "points.npy")), payload))
    return build_zip(members)


def npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=True)
    return buf.getvalue()


def _npy_split(payload: bytes) -> tuple[int, str, bytes] | None:
    """(major version, header text, body) of an ``.npy`` payload."""
    if payload[:6] != b"\x93NUMPY" or len(payload) < 10:
        return None
    major = payload[6]
    if major == 1:
        hlen, start = struct.unpack_from("<H", payload, 8)[0], 10
    else:
        if len(payload) < 12:
            return None
        hlen, start = struct.unpack_from("<I", payload, 8)[0], 12
    return major, payload[start : start + hlen].decode("latin-1"), payload[start + hlen :]


def _npy_join(major: int, header: str, body: bytes) -> bytes:
    raw = header.encode("latin-1")
    if major == 1 and len(raw) < 65536:
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(raw)) + raw + body
    version = bytes([major if major != 1 else 2, 0])
    return b"\x93NUMPY" + version + struct.pack("<I", len(raw)) + raw + body


_SHAPES = (
    "(4611686018427387904, 3)", "(2147483648, 3)", "(10000000, 3)", "(-1, 3)", "(0, 3)", "(3,)",
    "()", "(" + "1, " * 40 + ")", "(1, 1, 3)", "(3, 4)", "(9223372036854775807,)", "(2, -2)",
    "(1e3, 3)", "None", "(100000000,)",
)  # fmt: skip
_DESCRS = (
    "'|O'", "'<U8'", "'|S4'", "'>f8'", "'<f2'", "'<c16'", "'|b1'", "'<i8'", "'<M8[s]'",
    "'<m8[s]'", "'|V24'", "[('x', '<f8')]", "'bogus'", "'<f16'", "'<u8'", "'|u1'", "''",
)  # fmt: skip


def npy_header(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Edit one member's ``.npy`` header: shape, dtype, Fortran order, version, or the dict."""
    members = zip_members(data)
    if not members:
        return zip_field(data, rng, ctx)
    i = pos(rng, len(members))
    payload = member_payload(members[i])
    split = _npy_split(payload) if payload is not None else None
    if split is None:
        return zip_members_edit(data, rng, ctx)
    major, header, body = split
    op = int(rng.integers(6))
    if op <= 1:
        header = re.sub(r"'shape': \([^)]*\)", f"'shape': {choice(rng, _SHAPES)}", header)
    elif op <= 3:
        header = re.sub(r"'descr': ('[^']*'|\[.*?\])", f"'descr': {choice(rng, _DESCRS)}",
                        header)  # fmt: skip
    elif op == 4:
        header = header.replace("False", choice(rng, ("True", "1", "'yes'")))
    else:
        header = choice(rng, ("{}", "[1, 2]", "{'descr': '<f8'}", "__import__('os')",
                               header + " " * 70_000, header[: len(header) // 2]))  # fmt: skip
    new_major = choice(rng, (1, 1, 1, 2, 3, 9)) if op == 5 else major
    members[i] = member(members[i].name, _npy_join(new_major, header, body))
    return build_zip(members)


_ZEROS_CHUNK = 1 << 20


def deflated_zeros(size: int) -> bytes:
    """A raw deflate stream of ``size`` zero bytes, built without compressing them all.

    After a sync flush, the block that encodes the next megabyte of zeros only refers back to
    zeros, so the same bytes encode every further megabyte.
    """
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    zeros = bytes(_ZEROS_CHUNK)
    first = c.compress(zeros) + c.flush(zlib.Z_SYNC_FLUSH)
    repeat = c.compress(zeros) + c.flush(zlib.Z_SYNC_FLUSH)
    chunks = max(1, size // _ZEROS_CHUNK)
    return first + repeat * (chunks - 1) + c.flush(zlib.Z_FINISH)


def npy_bomb(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Replace a member by a deflate bomb: a float64 ``(n, 3)`` array of 512 MiB or 3 GiB zeros.

    The CRC is not computed (that would read gigabytes); a reader gets the allocation and the
    decompression before it could notice.
    """
    members = zip_members(data)
    if not members:
        return zip_field(data, rng, ctx)
    size = choice(rng, (512 << 20, 3 << 30))
    rows = size // 24
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, 3), }}"
    header += " " * (-(len(header) + 11) % 64) + "\n"
    head = _npy_join(1, header, b"")
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    stream = c.compress(head) + c.flush(zlib.Z_SYNC_FLUSH)
    body = deflated_zeros(size)
    i = pos(rng, len(members))
    declared = len(head) + size if rng.random() < 0.7 else 1000
    members[i] = ZipMember(members[i].name, 8, stream + body, 0, declared)
    return build_zip(members)


def not_a_zip(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """A bare ``.npy``, a pickle, gzip, an empty file, or an archive's tail only."""
    members = zip_members(data) or []
    payloads = [p for m in members if (p := member_payload(m)) is not None]
    choices = [
        b"", b"\x80\x04\x95\x05\x00\x00\x00\x00\x00\x00\x00K\x01.", b"\x1f\x8b\x08\x00" + data[:64],
        data[len(data) // 2 :], npy_bytes(np.arange(9.0).reshape(3, 3)), b"PK\x05\x06" + bytes(18),
    ]  # fmt: skip
    choices += payloads[:2]
    return choice(rng, choices)


ZIP_MUTATORS: list[tuple[Mutator, float]] = [
    (zip_field, 3),
    (zip_members_edit, 2),
    (npy_header, 4),
    (npy_bomb, 0.15),
    (not_a_zip, 0.5),
]
