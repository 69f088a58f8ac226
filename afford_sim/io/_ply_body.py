"""Decoding the records of one PLY element, binary or ASCII.

Scalar-only elements are read with one structured numpy view. Elements with list properties
(faces) are first tried with the list lengths of their first record: if every record has the
same lengths, as in an all-triangle mesh, one structured view reads them all; otherwise a
per-record loop walks the body. Either way the offset after the element comes back, so unknown
elements, list properties included, are skipped exactly.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afford_sim.errors import FileFormatError
from afford_sim.io._ply_header import PlyElement

__all__ = ["ElementData", "ascii_tokens", "read_element_ascii", "read_element_binary"]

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


def _truncated(path: Path, element: PlyElement, found: int) -> FileFormatError:
    return FileFormatError(
        f"{path}: truncated body: expected {element.count} '{element.name}' records (header "
        f"line {element.line}), found {found} complete records; the file is cut short, "
        "re-export or re-download it",
        path=str(path),
    )


def _bad_length(path: Path, element: PlyElement, record: int, value: float) -> FileFormatError:
    return FileFormatError(
        f"{path}: '{element.name}' record {record}: expected a non-negative integer list "
        f"length, found {value}; the body is corrupt, re-export the file",
        path=str(path),
    )


def _empty(element: PlyElement) -> ElementData:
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
        if k < 0:
            return []
        lengths.append(k)
        pos += size + k * np.dtype(prop.code).itemsize
    return lengths


def _read_binary_loop(
    buf: bytes, offset: int, element: PlyElement, bo: str, path: Path
) -> tuple[ElementData, int]:
    props = element.properties
    values: list[list[float | int]] = [[] for _ in props]
    counts: list[list[int]] = [[] for _ in props]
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
                    raise _truncated(path, element, record)
                values[j].append(s.unpack_from(buf, pos)[0])
                pos += s.size
                continue
            c = count_structs[j]
            if pos + c.size > n:
                raise _truncated(path, element, record)
            k = c.unpack_from(buf, pos)[0]
            pos += c.size
            if k < 0:
                raise _bad_length(path, element, record, k)
            items = item_structs.get((j, k))
            if items is None:
                items = item_structs[(j, k)] = struct.Struct(f"{bo}{k}{_STRUCT_CHARS[prop.code]}")
            if pos + items.size > n:
                raise _truncated(path, element, record)
            values[j].extend(items.unpack_from(buf, pos))
            counts[j].append(k)
            pos += items.size
    out = ElementData()
    for j, prop in enumerate(props):
        array = np.array(values[j], dtype=prop.code)
        if prop.count_code is None:
            out.scalars[prop.name] = array
        else:
            out.lists[prop.name] = (np.array(counts[j], dtype=np.int64), array)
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
        If the body ends before ``element.count`` records, or a list length is negative.
    """
    if element.count == 0:
        return _empty(element), offset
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
            raise _truncated(path, element, (len(buf) - offset) // max(dtype.itemsize, 1))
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


def ascii_tokens(data: bytes, offset: int, path: Path, first_line: int) -> NDArray[np.float64]:
    """Split an ASCII body into numbers.

    Parameters
    ----------
    data : bytes
        The whole file.
    offset : int
        Byte offset of the body.
    path : pathlib.Path
        The file, for messages.
    first_line : int
        1-based file line number of the body's first line.

    Returns
    -------
    tokens : (t,) float64
        Every whitespace-separated number of the body, in order.

    Raises
    ------
    FileFormatError
        If a token is not a number; the message gives its line.
    """
    body = data[offset:]
    try:
        return np.array(body.split(), dtype=np.float64)
    except ValueError as err:
        for i, line in enumerate(body.splitlines()):
            for word in line.split():
                try:
                    float(word)
                except ValueError:
                    raise FileFormatError(
                        f"{path}: line {first_line + i}: expected numbers, found "
                        f"{word.decode('ascii', 'replace')!r}; the body is corrupt, "
                        "re-export the file",
                        path=str(path),
                    ) from err
        raise  # pragma: no cover - numpy and float() disagree


def _cast_ascii(
    values: NDArray[np.float64], code: str, path: Path, element: PlyElement
) -> NDArray[np.generic]:
    if code[0] == "f":
        return values.astype(code)
    if values.size and not np.all(values == np.floor(values)):
        raise FileFormatError(
            f"{path}: '{element.name}' (header line {element.line}): expected integers for an "
            "integer property, found fractional values; the body is corrupt",
            path=str(path),
        )
    return values.astype(np.int64)


def read_element_ascii(
    tokens: NDArray[np.float64], cursor: int, element: PlyElement, path: Path
) -> tuple[ElementData, int]:
    """Decode the records of one element from ASCII body tokens.

    Parameters
    ----------
    tokens : (t,) float64
        All numbers of the body, from :func:`ascii_tokens`.
    cursor : int
        Index of the element's first token.
    element : PlyElement
        The element's header description.
    path : pathlib.Path
        The file, for messages.

    Returns
    -------
    data : ElementData
        The element's properties.
    end : int
        Index of the first token after the element.

    Raises
    ------
    FileFormatError
        If the body ends before ``element.count`` records, or a list length is bad.
    """
    if element.count == 0:
        return _empty(element), cursor
    props = element.properties
    n = len(tokens)
    # list lengths of the first record, then try "every record alike"
    lengths: list[int] = []
    pos = cursor
    for prop in props:
        if prop.is_list and pos < n and tokens[pos] >= 0 and tokens[pos] == int(tokens[pos]):
            lengths.append(int(tokens[pos]))
            pos += 1 + lengths[-1]
        else:
            pos += 1
    width = sum(1 if not p.is_list else 0 for p in props) + sum(1 + k for k in lengths)
    n_lists = sum(p.is_list for p in props)
    if len(lengths) == n_lists and cursor + element.count * width <= n:
        block = tokens[cursor : cursor + element.count * width].reshape(element.count, width)
        out = ElementData()
        col = 0
        it = iter(lengths)
        fixed = True
        for prop in props:
            if not prop.is_list:
                out.scalars[prop.name] = _cast_ascii(block[:, col], prop.code, path, element)
                col += 1
                continue
            k = next(it)
            if not np.all(block[:, col] == k):
                fixed = False
                break
            items = block[:, col + 1 : col + 1 + k].reshape(-1)
            out.lists[prop.name] = (
                np.full(element.count, k, dtype=np.int64),
                _cast_ascii(items, prop.code, path, element),
            )
            col += 1 + k
        if fixed:
            return out, cursor + element.count * width
    if n_lists == 0:
        raise _truncated(path, element, (n - cursor) // max(width, 1))
    return _read_ascii_loop(tokens, cursor, element, path)


def _read_ascii_loop(
    tokens: NDArray[np.float64], cursor: int, element: PlyElement, path: Path
) -> tuple[ElementData, int]:
    props = element.properties
    values: list[list[NDArray[np.float64]]] = [[] for _ in props]
    counts: list[list[int]] = [[] for _ in props]
    n = len(tokens)
    pos = cursor
    for record in range(element.count):
        for j, prop in enumerate(props):
            if pos >= n:
                raise _truncated(path, element, record)
            if not prop.is_list:
                values[j].append(tokens[pos : pos + 1])
                pos += 1
                continue
            k_value = float(tokens[pos])
            if k_value < 0 or k_value != int(k_value):
                raise _bad_length(path, element, record, k_value)
            k = int(k_value)
            if pos + 1 + k > n:
                raise _truncated(path, element, record)
            values[j].append(tokens[pos + 1 : pos + 1 + k])
            counts[j].append(k)
            pos += 1 + k
    out = ElementData()
    for j, prop in enumerate(props):
        flat = np.concatenate(values[j]) if values[j] else np.zeros(0)
        array = _cast_ascii(flat, prop.code, path, element)
        if prop.is_list:
            out.lists[prop.name] = (np.array(counts[j], dtype=np.int64), array)
        else:
            out.scalars[prop.name] = array
    return out, pos
