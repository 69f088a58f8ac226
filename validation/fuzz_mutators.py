"""The registry of fuzzing mutations: which mutators apply to which seed format, and how often.

A corpus seed names the format of each of its files (``ply``, ``pcd``, ``descriptor``, ``json``
...); :func:`mutate` draws one mutator of that format with the weights below.
"""

from __future__ import annotations

import numpy as np
from fuzz_arrays import descriptor_arrays
from fuzz_bytes import BYTE_MUTATORS, TEXT_MUTATORS, MutationContext, Mutator, Rng
from fuzz_geometry import (
    lzf_stream,
    obj_tokens,
    pcd_body_float,
    pcd_compressed_sizes,
    pcd_header,
    ply_header,
    ply_list_count,
    stl_ascii,
    stl_binary,
)
from fuzz_trees import csv_cells, json_tree, table_rows, table_value, toml_tree
from fuzz_zip import ZIP_MUTATORS

# --- registry -----------------------------------------------------------------------------------

MUTATORS: dict[str, list[tuple[Mutator, float]]] = {
    "bytes": BYTE_MUTATORS,
    "text": [*TEXT_MUTATORS, *BYTE_MUTATORS],
    "ply": [(ply_header, 6), (ply_list_count, 1.5), *TEXT_MUTATORS, *BYTE_MUTATORS],
    "pcd": [
        (pcd_header, 6),
        (pcd_compressed_sizes, 2),
        (pcd_body_float, 1),
        *TEXT_MUTATORS,
        *BYTE_MUTATORS,
    ],
    "obj": [(obj_tokens, 6), *TEXT_MUTATORS, *BYTE_MUTATORS],
    "stl": [(stl_binary, 4), (stl_ascii, 3), *TEXT_MUTATORS, *BYTE_MUTATORS],
    "lzf": [(lzf_stream, 6), *BYTE_MUTATORS],
    "npz": [*ZIP_MUTATORS, (descriptor_arrays, 3), *BYTE_MUTATORS],
    "descriptor": [(descriptor_arrays, 20), *ZIP_MUTATORS, *BYTE_MUTATORS],
    "json": [(json_tree, 12), *TEXT_MUTATORS, *BYTE_MUTATORS],
    "toml": [(toml_tree, 12), *TEXT_MUTATORS, *BYTE_MUTATORS],
    "table": [(table_rows, 3), (table_value, 6), (pcd_header, 3), *TEXT_MUTATORS],
    "csv": [(csv_cells, 5), *TEXT_MUTATORS],
}
"""Weighted mutators of each seed format."""


def mutate(data: bytes, fmt: str, rng: Rng, ctx: MutationContext) -> tuple[bytes, str]:
    """Apply one mutator of format ``fmt``; return the bytes and the mutator's name."""
    table = MUTATORS[fmt]
    weights = np.array([w for _, w in table], dtype=np.float64)
    fn = table[int(rng.choice(len(table), p=weights / weights.sum()))][0]
    return fn(data, rng, ctx), fn.__name__
