"""Every reader, and every CLI command that reads a file, survives a few hundred fuzzed inputs.

A reader may accept a mutated file or refuse it with an ``AffordSimError``; it must never raise
anything else, hang, crash its process or allocate gigabytes. A CLI command must exit 0 or 2
(one line on stderr), never with a traceback. Failures print one reproducer per distinct class
(exception type and innermost afford_sim frame); rerun one with
``python validation/fuzz_readers.py --replay TARGET:SEED:INDEX --out DIR``.
"""

from __future__ import annotations

from typing import Any

import fuzzing
import pytest

SEED = 0
"""The campaign seed of ``conftest.campaign`` (reproducers name it)."""

READERS = [n for n, t in fuzzing.TARGETS.items() if not t.hidden and not t.cli]
CLI_TARGETS = [n for n, t in fuzzing.TARGETS.items() if not t.hidden and t.cli]
_BAD_READER = ("untyped", "memory", "timeout", "crash")
_BAD_CLI = ("traceback", "memory", "timeout", "crash")


def describe_failures(records: list[dict[str, Any]], bad: tuple[str, ...]) -> str:
    """One line per failure class with its reproducer, for assertion messages."""
    summary = fuzzing.summarise([r for r in records if r["outcome"] in bad], SEED)
    return "\n".join(
        f"[{c['outcome']}] {key} x{c['count']}: {c['message'][:120]!r}\n"
        f"    python validation/fuzz_readers.py --replay {c['reproducer']} --out /tmp/case"
        for key, c in summary.classes.items()
    )


def _records(campaign: dict[str, list[dict[str, Any]]], name: str) -> list[dict[str, Any]]:
    if name == "verdicts" and fuzzing.verdicts_reader() is None:
        pytest.skip("afford_sim has no verdicts-file reader to fuzz yet")
    return campaign[name]


@pytest.mark.parametrize("reader", READERS)
def test_reader_raises_only_typed_errors(
    campaign: dict[str, list[dict[str, Any]]], reader: str
) -> None:
    records = _records(campaign, reader)
    assert len(records) >= 100
    bad = [r for r in records if r["outcome"] in _BAD_READER]
    assert not bad, (
        f"{reader}: {len(bad)} of {len(records)} fuzzed inputs ended untyped, out of memory, "
        f"hung or crashed:\n{describe_failures(records, _BAD_READER)}"
    )


@pytest.mark.parametrize("command", CLI_TARGETS)
def test_cli_never_shows_a_traceback(
    campaign: dict[str, list[dict[str, Any]]], command: str
) -> None:
    records = campaign[command]
    assert len(records) >= 10
    bad = [r for r in records if r["outcome"] in _BAD_CLI]
    assert not bad, (
        f"{command}: {len(bad)} of {len(records)} fuzzed inputs ended with a traceback, out of "
        f"memory, hung or crashed:\n{describe_failures(records, _BAD_CLI)}"
    )


def test_the_fuzzer_reaches_past_the_first_check(
    campaign: dict[str, list[dict[str, Any]]],
) -> None:
    """Mutations are not all rejected at once: some inputs still read (the search goes deep)."""
    for name in ("ply", "pcd", "obj", "stl", "npz", "detections", "legacy"):
        ok = sum(r["outcome"] == "ok" for r in campaign[name])
        assert ok > 0, f"{name}: no fuzzed input was accepted; the mutations are too blunt"
