"""The PLY header: elements, properties and the body encoding.

Parsed from the bytes before ``end_header``. Every fault raises
:class:`~afford_sim.errors.FileFormatError` naming the file and the 1-based header line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from afford_sim.errors import FileFormatError

__all__ = ["ENCODINGS", "PLY_TYPES", "PlyElement", "PlyHeader", "PlyProperty", "parse_header"]

PLY_TYPES: dict[str, str] = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
"""PLY type names (both spellings) and their numpy codes, without byte order."""

ENCODINGS: dict[str, str] = {
    "ascii": "",
    "binary_little_endian": "<",
    "binary_big_endian": ">",
}
"""PLY body encodings and the numpy byte-order prefix of each."""

_SUPPORTED_TYPES = ", ".join(PLY_TYPES)


@dataclass(frozen=True)
class PlyProperty:
    """One property of an element.

    Attributes
    ----------
    name : str
        Property name (``x``, ``vertex_indices``, ...).
    code : str
        numpy type code without byte order of a scalar property, or of the items of a list.
    count_code : str or None
        numpy type code of a list's length prefix; ``None`` for a scalar property.
    """

    name: str
    code: str
    count_code: str | None = None

    @property
    def is_list(self) -> bool:
        """Whether the property is a variable-length list."""
        return self.count_code is not None


@dataclass(frozen=True)
class PlyElement:
    """One element of the body: ``count`` records of ``properties``.

    Attributes
    ----------
    name : str
        Element name (``vertex``, ``face``, ...).
    count : int
        Number of records.
    properties : tuple of PlyProperty
        Properties of each record, in file order.
    line : int
        1-based header line of the ``element`` statement.
    """

    name: str
    count: int
    properties: tuple[PlyProperty, ...]
    line: int

    def find(self, name: str) -> PlyProperty | None:
        """Return the property called ``name``, or ``None``."""
        for prop in self.properties:
            if prop.name == name:
                return prop
        return None


@dataclass(frozen=True)
class PlyHeader:
    """A parsed PLY header.

    Attributes
    ----------
    encoding : str
        ``ascii``, ``binary_little_endian`` or ``binary_big_endian``.
    elements : tuple of PlyElement
        Elements in body order.
    body_offset : int
        Byte offset of the first body byte.
    n_lines : int
        Number of header lines, ``end_header`` included.
    """

    encoding: str
    elements: tuple[PlyElement, ...]
    body_offset: int
    n_lines: int

    def element(self, name: str) -> PlyElement | None:
        """Return the element called ``name``, or ``None``."""
        for element in self.elements:
            if element.name == name:
                return element
        return None


def _type_code(word: str, path: Path, lineno: int, line: str) -> str:
    code = PLY_TYPES.get(word)
    if code is None:
        raise FileFormatError(
            f"{path}: line {lineno} ({line!r}): unsupported property type {word!r}; expected "
            f"one of {_SUPPORTED_TYPES}; fix the header or re-export the file",
            path=str(path),
        )
    return code


def _parse_property(words: list[str], path: Path, lineno: int, line: str) -> PlyProperty:
    if len(words) >= 2 and words[1] == "list":
        if len(words) != 5:
            raise FileFormatError(
                f"{path}: line {lineno} ({line!r}): expected 'property list <count type> "
                f"<item type> <name>', found {len(words)} words; fix the header",
                path=str(path),
            )
        count_code = _type_code(words[2], path, lineno, line)
        if count_code[0] == "f":
            raise FileFormatError(
                f"{path}: line {lineno} ({line!r}): a list length must have an integer type, "
                f"found {words[2]!r}; fix the header",
                path=str(path),
            )
        return PlyProperty(words[4], _type_code(words[3], path, lineno, line), count_code)
    if len(words) != 3:
        raise FileFormatError(
            f"{path}: line {lineno} ({line!r}): expected 'property <type> <name>', found "
            f"{len(words)} words; fix the header",
            path=str(path),
        )
    return PlyProperty(words[2], _type_code(words[1], path, lineno, line))


def _header_lines(data: bytes, path: Path) -> tuple[list[str], int]:
    lines: list[str] = []
    pos = 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise FileFormatError(
                f"{path}: truncated header: expected an 'end_header' line, found end of file "
                f"after {len(lines)} header lines; the file is cut short or not a PLY file, "
                "re-export or re-download it",
                path=str(path),
            )
        raw = data[pos:end].rstrip(b"\r")
        pos = end + 1
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError as err:
            raise FileFormatError(
                f"{path}: line {len(lines) + 1}: expected an ASCII header line, found binary "
                "bytes before 'end_header'; the header is truncated or corrupt, re-export it",
                path=str(path),
            ) from err
        lines.append(line)
        if line == "end_header":
            return lines, pos


def parse_header(data: bytes, path: Path) -> PlyHeader:
    """Parse the header at the start of a PLY file.

    Parameters
    ----------
    data : bytes
        The whole file (or at least its header).
    path : pathlib.Path
        The file, for messages.

    Returns
    -------
    header : PlyHeader
        Encoding, elements and where the body starts.

    Raises
    ------
    FileFormatError
        If the magic word, the ``format`` line, an ``element`` or ``property`` line is bad, a
        type is unsupported, or no ``end_header`` line is found.
    """
    if not data.startswith(b"ply"):
        raise FileFormatError(
            f"{path}: line 1: expected the magic word 'ply', found {data[:16]!r}; this is not a "
            "PLY file, check the path or the extension",
            path=str(path),
        )
    lines, body_offset = _header_lines(data, path)
    if lines[0] != "ply":
        raise FileFormatError(
            f"{path}: line 1: expected exactly 'ply', found {lines[0]!r}; fix the header",
            path=str(path),
        )
    encoding: str | None = None
    elements: list[PlyElement] = []
    props: list[PlyProperty] = []
    current: tuple[str, int, int] | None = None  # name, count, line of the open element
    for lineno, line in enumerate(lines[1:-1], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        keyword = words[0]
        if keyword == "format":
            if len(words) != 3 or words[1] not in ENCODINGS:
                raise FileFormatError(
                    f"{path}: line {lineno} ({line!r}): unknown format; expected 'format "
                    f"<{' | '.join(ENCODINGS)}> 1.0'; fix the header",
                    path=str(path),
                )
            encoding = words[1]
        elif keyword == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise FileFormatError(
                    f"{path}: line {lineno} ({line!r}): bad element line; expected 'element "
                    "<name> <count>' with a non-negative integer count; fix the header",
                    path=str(path),
                )
            if current is not None:
                elements.append(PlyElement(current[0], current[1], tuple(props), current[2]))
            current, props = (words[1], int(words[2]), lineno), []
        elif keyword == "property":
            if current is None:
                raise FileFormatError(
                    f"{path}: line {lineno} ({line!r}): a property before any element; "
                    "expected an 'element' line first; fix the header",
                    path=str(path),
                )
            props.append(_parse_property(words, path, lineno, line))
        else:
            raise FileFormatError(
                f"{path}: line {lineno} ({line!r}): unknown header keyword {keyword!r}; "
                "expected format, element, property, comment, obj_info or end_header",
                path=str(path),
            )
    if current is not None:
        elements.append(PlyElement(current[0], current[1], tuple(props), current[2]))
    if encoding is None:
        raise FileFormatError(
            f"{path}: header has no 'format' line; expected 'format <{' | '.join(ENCODINGS)}> "
            "1.0' after 'ply'; fix the header",
            path=str(path),
        )
    return PlyHeader(encoding, tuple(elements), body_offset, len(lines))
