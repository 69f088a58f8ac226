"""Cache files written by several threads at once (the threaded physics stage): each whole."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from afford_sim.validation.rigid_body import _read_cached_pieces, _write_cached_pieces


def test_cache_writers_racing_on_one_entry_all_succeed(tmp_path: Path) -> None:
    """Threads that decompose the same object at once (the threaded physics stage) each write
    the same cache entry: every write succeeds and the entry is whole (a shared temporary name
    made all but one rename fail)."""
    pieces = tuple(np.random.default_rng(k).normal(size=(40, 3)) for k in range(30))
    path = tmp_path / "cache" / "tight-same.npz"
    errors: list[BaseException] = []
    start = threading.Barrier(8)

    def write() -> None:
        start.wait()
        try:
            for _ in range(20):
                _write_cached_pieces(path, pieces)
        except BaseException as err:
            errors.append(err)

    threads = [threading.Thread(target=write) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[0]
    got = _read_cached_pieces(path)
    assert len(got) == len(pieces)
    assert all(np.array_equal(a, b) for a, b in zip(got, pieces, strict=True))
    assert sorted(p.name for p in path.parent.iterdir()) == ["tight-same.npz"]  # no temporaries
