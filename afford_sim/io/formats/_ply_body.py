"""Decoding the records of one PLY element from a binary body (ASCII: :mod:`._ply_ascii`).

Scalar-only elements are read with one structured numpy view. Elements with list properties
(faces) are first tried with the list lengths of their first record: if every record has the
same lengths, as in an all-triangle mesh, one structured view reads them all; otherwise a
per-record loop walks the body. Either way the offset after the element comes back, so unknown
elements, list properties included, are skipped exactly.

Declared counts are checked before anything is allocated: ``count`` times the smallest record
(every list empty) must fit in the body, and the decoded arrays in
:data:`~afford_sim.io._files.MEMORY_BUDGET_BYTES`. A list length is read as an index into the
body, so one that runs past its end is a truncated body, never a huge allocation.
"""

from __future__ import annotations

import math
import struct
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afford_sim.errors import FileFormatError
from afford_sim.io._files import check_budget
from afford_sim.io.formats._ply_header import PlyElement

__all__ = [
    "ElementData",
    "as_length",
    "bad_length",
    "check_declared",
    "empty_element",
    "read_element_binary",
    "truncated",
]

_STRUCT_CHARS = {
    "i1": "b",
    "u1": "B",
    "i2": "h",
    "u2": "H",
    "i4": "i",
    "u4": "I",
    "f4": "f",
    "f8": "d",
}


@dataclass
class ElementData:
    """The decoded records of one element.

    Attributes
    ----------
    scalars : dict of str to (count,) ndarray
        Scalar properties in their declared type (integers as int64 for ASCII bodies).
    lists : dict of str to tuple of ((count,) int64, (total,) ndarray)
        List properties as per-record lengths and the concatenated items.
    """

    scalars: dict[str, NDArray[np.generic]] = field(default_factory=dict)
    lists: dict[str, tuple[NDArray[np.int64], NDArray[np.generic]]] = field(default_factory=dict)


def truncated(path: Path, element: PlyElement, found: int) -> FileFormatError:
    """Return the error of a body that ends after ``found`` complete records."""
    return FileFormatError(
        f"{path}: truncated body: expected {element.count} '{element.name}' records (header "
        f"line {element.line}), found {found} complete records; the file is cut short, "
        "re-export or re-download it",
        path=str(path),
    )


def bad_length(path: Path, element: PlyElement, record: int, value: object) -> FileFormatError:
    """Return the error of a list length that is not a non-negative integer."""
    return FileFormatError(
        f"{path}: '{element.name}' record {record}: expected a non-negative integer list "
        f"length, found {value}; the body is corrupt, re-export the file",
        path=str(path),
    )


def _min_record_bytes(element: PlyElement) -> int:
    """Bytes of the smallest binary record of ``element``: every list empty."""
    return sum(
        np.dtype(p.count_code if p.count_code is not None else p.code).itemsize
        for p in element.properties
    )


def check_declared(element: PlyElement, min_record: int, available: int, path: Path) -> None:
    """Refuse ``count`` records that cannot fit in the ``available`` body, or in memory.

    ``min_record`` and ``available`` are bytes for a binary body, tokens for an ASCII one.
    """
    if element.count * min_record > available:
        raise truncated(path, element, available // max(min_record, 1))
    # decoded as at most 8 bytes per value, and an 8-byte length per list
    check_budget(
        element.count * 8 * len(element.properties),
        path,
        f"element '{element.name}' (header line {element.line}) of {element.count} records",
    )


def as_length(value: float) -> int | None:
    """Return ``value`` as a list length, or ``None`` if not a finite non-negative integer."""
    if not math.isfinite(value) or value < 0 or value != math.floor(value):
        return None
    return int(value)


def empty_element(element: PlyElement) -> ElementData:
    """Return zero-length arrays of every property of ``element``."""
    out = ElementData()
    for prop in element.properties:
        if prop.is_list:
            out.lists[prop.name] = (np.zeros(0, np.int64), np.zeros(0, prop.code))
        else:
            out.scalars[prop.name] = np.zeros(0, prop.code)
    return out


def _record_dtype(element: PlyElement, byte_order: str, lengths: list[int]) -> np.dtype[np.void]:
    fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
    it = iter(lengths)
    for i, prop in enumerate(element.properties):
        if prop.count_code is None:
            fields.append((f"p{i}", byte_order + prop.code))
        else:
            fields.append((f"c{i}", byte_order + prop.count_code))
            fields.append((f"p{i}", byte_order + prop.code, (next(it),)))
    return np.dtype(fields)


def _first_lengths_binary(buf: bytes, offset: int, element: PlyElement, bo: str) -> list[int]:
    """List lengths of the first record, or ``[]`` when they cannot be read."""
    lengths = []
    pos = offset
    for prop in element.properties:
        if prop.count_code is None:
            pos += np.dtype(prop.code).itemsize
            continue
        size = np.dtype(prop.count_code).itemsize
        if pos + size > len(buf):
            return []
        k = int(np.frombuffer(buf, bo + prop.count_code, 1, pos)[0])
        pos += size + k * np.dtype(prop.code).itemsize
        if k < 0 or pos > len(buf):
            return []  # the per-record loop names the fault
        lengths.append(k)
    return lengths


def _read_binary_loop(
    buf: bytes, offset: int, element: PlyElement, bo: str, path: Path
) -> tuple[ElementData, int]:
    props = element.properties
    # compact typed arrays (not lists of Python numbers): memory stays a small multiple of the body
    values = [array(_STRUCT_CHARS[p.code]) for p in props]
    counts = [array("q") for _ in props]
    scalar_structs = [struct.Struct(bo + _STRUCT_CHARS[p.code]) for p in props]
    count_structs = [struct.Struct(bo + _STRUCT_CHARS[p.count_code or "u1"]) for p in props]
    item_structs: dict[tuple[int, int], struct.Struct] = {}
    n = len(buf)
    pos = offset
    for record in range(element.count):
        for j, prop in enumerate(props):
            if prop.count_code is None:
                s = scalar_structs[j]
                if pos + s.size > n:
                    raise truncated(path, element, record)
                values[j].append(s.unpack_from(buf, pos)[0])
                pos += s.size
                continue
            c = count_structs[j]
            if pos + c.size > n:
                raise truncated(path, element, record)
            k = c.unpack_from(buf, pos)[0]
            pos += c.size
            if k < 0:
                raise bad_length(path, element, record, k)
            if pos + k * np.dtype(prop.code).itemsize > n:
                raise truncated(path, element, record)
            items = item_structs.get((j, k))
            if items is None:
                items = item_structs[(j, k)] = struct.Struct(f"{bo}{k}{_STRUCT_CHARS[prop.code]}")
            if pos + items.size > n:
                raise truncated(path, element, record)
            values[j].extend(items.unpack_from(buf, pos))
            counts[j].append(k)
            pos += items.size
    out = ElementData()
    for j, prop in enumerate(props):
        column = np.array(values[j], dtype=prop.code)  # copies through the buffer protocol
        if prop.count_code is None:
            out.scalars[prop.name] = column
        else:
            out.lists[prop.name] = (np.array(counts[j], dtype=np.int64), column)
    return out, pos


def read_element_binary(
    buf: bytes, offset: int, element: PlyElement, byte_order: str, path: Path
) -> tuple[ElementData, int]:
    """Decode the records of one element from a binary body.

    Parameters
    ----------
    buf : bytes
        The whole file.
    offset : int
        Byte offset of the element's first record.
    element : PlyElement
        The element's header description.
    byte_order : str
        ``<`` or ``>``.
    path : pathlib.Path
        The file, for messages.

    Returns
    -------
    data : ElementData
        The element's properties.
    end : int
        Byte offset just after the element.

    Raises
    ------
    FileFormatError
        If the body cannot hold ``element.count`` records (checked before decoding them), ends
        before them, a list length is negative, or the records exceed the memory budget.
    """
    if element.count == 0 or not element.properties:
        return empty_element(element), offset  # a record without properties takes no byte
    check_declared(element, _min_record_bytes(element), len(buf) - offset, path)
    has_lists = any(p.is_list for p in element.properties)
    lengths = _first_lengths_binary(buf, offset, element, byte_order) if has_lists else []
    if not has_lists or lengths:
        dtype = _record_dtype(element, byte_order, lengths)
        need = element.count * dtype.itemsize
        if offset + need <= len(buf):
            records = np.frombuffer(buf, dtype=dtype, count=element.count, offset=offset)
            list_columns = [f"c{i}" for i, p in enumerate(element.properties) if p.is_list]
            fixed = all(
                bool(np.all(records[c] == k)) for c, k in zip(list_columns, lengths, strict=True)
            )
            if fixed:
                return _split_fixed(element, records, lengths), offset + need
        elif not has_lists:
            raise truncated(path, element, (len(buf) - offset) // max(dtype.itemsize, 1))
    return _read_binary_loop(buf, offset, element, byte_order, path)


def _split_fixed(element: PlyElement, records: NDArray[np.void], lengths: list[int]) -> ElementData:
    out = ElementData()
    it = iter(lengths)
    for i, prop in enumerate(element.properties):
        column = np.ascontiguousarray(records[f"p{i}"])
        if prop.count_code is None:
            out.scalars[prop.name] = column.astype(column.dtype.newbyteorder("="))
        else:
            counts = np.full(len(records), next(it), dtype=np.int64)
            items = column.reshape(-1)
            out.lists[prop.name] = (counts, items.astype(items.dtype.newbyteorder("=")))
    return out
