"""Decoding the records of one PLY element from an ASCII body.

The body is split into float64 tokens (:func:`ascii_tokens`, about 1 MB of text at a time, so
the words of a large body never sit in one Python list). Elements whose records all
have the list lengths of the first record are read as one reshaped block; others with a
per-record loop. Declared counts are checked against the tokens before decoding, so a corrupt
count fails at once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from afford_sim.errors import FileFormatError
from afford_sim.io.formats._ply_body import (
    ElementData,
    as_length,
    bad_length,
    check_declared,
    empty_element,
    truncated,
)
from afford_sim.io.formats._ply_header import PlyElement

__all__ = ["ascii_tokens", "read_element_ascii"]

_MAX_ASCII_INT = 2**53
"""Largest integer an ASCII body gives exactly (tokens are parsed as float64)."""
_CHUNK_BYTES = 1 << 20
"""Body bytes split into words at a time by :func:`ascii_tokens`."""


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
    parts: list[NDArray[np.float64]] = []
    start, line, n = offset, first_line, len(data)
    while start < n:  # ~1 MB at a time: the list of split words stays small
        end = data.find(b"\n", min(start + _CHUNK_BYTES, n))
        end = n if end < 0 else end
        chunk = data[start:end]
        try:
            parts.append(np.array(chunk.split(), dtype=np.float64))
        except (ValueError, OverflowError) as err:
            raise _bad_token(chunk, line, path) from err
        line += chunk.count(b"\n")  # the next chunk starts on the \n that ends this line
        start = end
    return np.concatenate(parts) if parts else np.zeros(0)


def _bad_token(chunk: bytes, first_line: int, path: Path) -> FileFormatError:
    for i, text in enumerate(chunk.splitlines()):
        for word in text.split():
            try:
                float(word)
            except ValueError:
                return FileFormatError(
                    f"{path}: line {first_line + i}: expected numbers, found "
                    f"{word.decode('ascii', 'replace')!r}; the body is corrupt, re-export the file",
                    path=str(path),
                )
    last = first_line + chunk.count(b"\n")
    return FileFormatError(  # pragma: no cover - numpy and float() disagree
        f"{path}: lines {first_line}-{last}: expected numbers, found a token numpy cannot "
        "read; the body is corrupt, re-export the file",
        path=str(path),
    )


def _cast_ascii(
    values: NDArray[np.float64], code: str, path: Path, element: PlyElement
) -> NDArray[np.generic]:
    if code[0] == "f":
        with np.errstate(over="ignore"):  # beyond float32: inf, refused or dropped later
            return values.astype(code)
    if values.size and not np.all(values == np.floor(values)):
        raise FileFormatError(
            f"{path}: '{element.name}' (header line {element.line}): expected integers for an "
            "integer property, found fractional or NaN values; the body is corrupt",
            path=str(path),
        )
    if values.size and not np.all(np.abs(values) <= _MAX_ASCII_INT):
        raise FileFormatError(
            f"{path}: '{element.name}' (header line {element.line}): expected integers for an "
            f"integer property, found a value beyond +-2^53 ({np.abs(values).max():g}); the "
            "body is corrupt, re-export the file",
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
        If the body cannot hold ``element.count`` records (checked before decoding them), ends
        before them, a list length is not a non-negative integer, or the records exceed the
        memory budget.
    """
    if element.count == 0 or not element.properties:
        return empty_element(element), cursor  # a record without properties takes no token
    props = element.properties
    n = len(tokens)
    check_declared(element, len(props), n - cursor, path)
    # list lengths of the first record, then try "every record alike"
    lengths: list[int] = []
    pos = cursor
    for prop in props:
        k = as_length(float(tokens[pos])) if prop.is_list and pos < n else None
        if k is not None:
            lengths.append(k)
            pos += 1 + k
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
        raise truncated(path, element, (n - cursor) // max(width, 1))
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
                raise truncated(path, element, record)
            if not prop.is_list:
                values[j].append(tokens[pos : pos + 1])
                pos += 1
                continue
            k_value = float(tokens[pos])
            k_or_none = as_length(k_value)
            if k_or_none is None:
                raise bad_length(path, element, record, k_value)
            k = k_or_none
            if pos + 1 + k > n:
                raise truncated(path, element, record)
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
