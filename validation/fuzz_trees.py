"""Fuzzing mutations of JSON and TOML documents, and of the legacy format's text tables.

Tree mutators parse the document, change one node (wrong types, 400- and 5000-digit integers,
1e300, NaN, infinities, 1 MB strings, 50,000 levels of nesting, deleted, renamed, repeated or
unknown keys) and serialise it again (TOML with a small writer for the catalogue's schema).
Table mutators edit the ASCII PCD tables of a legacy descriptor row by row, keeping the header
counts consistent so that the reader's deeper consistency rules are reached.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from typing import Any

from fuzz_bytes import (
    EXTREME_NUMBERS_TEXT,
    MutationContext,
    Rng,
    choice,
    join_header,
    line_delete,
    number_replace,
    pos,
    split_header,
    split_lines,
)
from fuzz_geometry import pcd_header

# --- JSON / TOML trees --------------------------------------------------------------------------

_DEEP = "\u0000deep\u0000"
"""Placeholder for a value replaced by 50,000 levels of nesting after serialising."""


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:50]):
            out += _paths(v, (*prefix, i))
    return out


def _get(node: Any, path: tuple[Any, ...]) -> Any:
    for k in path:
        node = node[k]
    return node


def _replacement(rng: Rng, old: Any, toml: bool) -> Any:
    pool: list[Any] = [
        [], {}, "", "A" * 1_000_000, True, 0, -1, 10**400, -(10**400), 1e300, -1e300, 1e-320,
        math.nan, math.inf, -math.inf, "1.0", [old, old], [[1.0, 2.0]], {"x": old}, 2**63,
        [0.0] * 3, [[0.0] * 4] * 4, _DEEP,
    ]  # fmt: skip
    if not toml:
        pool += [None, 10**5000]
    return choice(rng, pool)


def _mutate_tree(doc: Any, rng: Rng, ctx: MutationContext, toml: bool) -> Any:
    paths = _paths(doc)
    path = choice(rng, paths)
    r = rng.random()
    if not path:
        return _replacement(rng, doc, toml) if not toml else doc
    parent, key = _get(doc, path[:-1]), path[-1]
    if r < 0.6:
        parent[key] = _replacement(rng, parent[key], toml)
    elif r < 0.75:
        del parent[key]
    elif r < 0.85 and isinstance(parent, list):
        times = int(rng.integers(2, 20 if ctx.cli else 3_000 if toml else 10_000))  # tomllib: slow
        parent[key:key] = [parent[key]] * times
    elif r < 0.92 and isinstance(parent, dict):
        parent[choice(rng, ("unknown", "", "x" * 300, "pose", "detections"))] = parent[key]
    elif isinstance(parent, dict):  # rename a key
        parent[str(key) + choice(rng, ("_", "s", " "))] = parent.pop(key)
    else:
        parent[key] = _replacement(rng, parent[key], toml)
    return doc


def _nested(rng: Rng) -> str:
    depth = 50_000
    if rng.random() < 0.5:
        return "[" * depth + "]" * depth
    return '{"a": ' * depth + "1" + "}" * depth


def json_tree(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Parse, change one node (types, extremes, deletion, repetition, nesting), serialise."""
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return number_replace(data, rng, ctx)
    doc = _mutate_tree(doc, rng, ctx, toml=False)
    try:
        text = json.dumps(doc, indent=choice(rng, (None, 1)), allow_nan=True)
    except ValueError:  # an int beyond Python's 4300-digit str limit: write it by hand
        text = json.dumps(_strip_huge(doc)).replace('"\\u0000huge\\u0000"', "9" * 5000)
    deep = json.dumps(_DEEP)
    if deep in text:
        text = text.replace(deep, _nested(rng), 1).replace(deep, "0")
    return text.encode("utf-8")


def _strip_huge(node: Any) -> Any:
    if isinstance(node, int) and not isinstance(node, bool) and abs(node) > 10**4000:
        return "\u0000huge\u0000"
    if isinstance(node, dict):
        return {k: _strip_huge(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_strip_huge(v) for v in node]
    return node


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _toml_str(key)


def _toml_str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"')
    out = "".join(c if c >= " " or c == "\t" else f"\\u{ord(c):04x}" for c in out)
    return f'"{out}"'


def toml_value(v: Any) -> str:
    """A TOML value (inline tables for dicts); enough for the catalogue's schema."""
    if v is _DEEP:
        return "[" * 50_000 + "]" * 50_000
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v) if abs(v) < 10**4000 else "9" * 5000
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        pairs = ", ".join(f"{_toml_key(str(k))} = {toml_value(x)}" for k, x in v.items())
        return "{ " + pairs + " }"
    return _toml_str(str(v))


def toml_dumps(doc: dict[str, Any]) -> str:
    """Top-level scalars, then ``[table]``s, then ``[[array of tables]]``."""
    lines, tables, arrays = [], [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{_toml_key(k)} = {toml_value(v)}")
    for k, v in tables:
        lines += ["", f"[{_toml_key(k)}]"]
        lines += [f"{_toml_key(a)} = {toml_value(b)}" for a, b in v.items()]
    for k, items in arrays:
        for item in items:
            lines += ["", f"[[{_toml_key(k)}]]"]
            lines += [f"{_toml_key(a)} = {toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def toml_tree(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError, ValueError):
        return number_replace(data, rng, ctx)
    doc = _mutate_tree(doc, rng, ctx, toml=True)
    if not isinstance(doc, dict):
        return data
    return toml_dumps(doc).encode("utf-8")


# --- legacy tables ------------------------------------------------------------------------------


def table_rows(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Drop or repeat body rows of an ASCII PCD table and keep WIDTH/POINTS consistent."""
    split = split_header(data, b"DATA")
    if split is None:
        return line_delete(data, rng, ctx)
    lines, body = split
    rows = [r for r in body.split(b"\n") if r]
    if not rows:
        return pcd_header(data, rng, ctx)
    k = 1 + int(rng.geometric(0.5))
    if rng.random() < 0.5:
        rows = rows[:-k] if rng.random() < 0.5 else rows[k:]
    else:
        i = pos(rng, len(rows))
        rows[i:i] = [rows[i]] * k
    n = str(len(rows)).encode()
    lines = [b"WIDTH " + n if ln.startswith(b"WIDTH") else ln for ln in lines]
    lines = [b"POINTS " + n if ln.startswith(b"POINTS") else ln for ln in lines]
    return join_header(lines, b"\n".join(rows) + b"\n")


def table_value(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    """Replace one number of an ASCII PCD table's body (ids, counts, weights, coordinates)."""
    split = split_header(data, b"DATA")
    if split is None:
        return number_replace(data, rng, ctx)
    lines, body = split
    rows = body.split(b"\n")
    filled = [i for i, r in enumerate(rows) if r.strip()]
    if not filled:
        return pcd_header(data, rng, ctx)
    i = choice(rng, filled)
    words = rows[i].split()
    pool = (*EXTREME_NUMBERS_TEXT, "8", "9", "0.0000000000", "-0.5000000000", "2.0000000000")
    words[pos(rng, len(words))] = choice(rng, pool).encode()
    rows[i] = b" ".join(words)
    return join_header(lines, b"\n".join(rows))


def csv_cells(data: bytes, rng: Rng, ctx: MutationContext) -> bytes:
    lines = split_lines(data)
    filled = [i for i, ln in enumerate(lines) if ln.strip()]
    if not filled:
        return data + b"a,b,c\n"
    i = choice(rng, filled)
    cells = lines[i].split(b",")
    r = rng.random()
    if r < 0.5:
        cells[pos(rng, len(cells))] = choice(rng, (b"", b'"a,b"', b'"', b" ", b"A" * 10_000,
                                                     b"\xff", b"Place", b"1"))  # fmt: skip
    elif r < 0.75:
        cells.append(b"extra")
    else:
        cells = cells[:-1]
    lines[i] = b",".join(cells)
    return b"\n".join(lines)
