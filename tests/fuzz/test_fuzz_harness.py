"""The fuzz harness itself: reproducible cases, outcome classes, a runner that survives anything."""

from __future__ import annotations

import contextlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import fuzz_readers
import fuzz_zip
import fuzzing
import numpy as np
import pytest

from afford_sim.errors import FileFormatError
from afford_sim.io.atomic import atomic_write

# --- cases --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["ply", "pcd", "agglomerated", "legacy", "detections", "catalogue"]
)
def test_same_seed_and_index_give_the_same_bytes(corpus: Any, name: str) -> None:
    target = fuzzing.TARGETS[name]
    for index in range(20):
        a = fuzzing.make_case(target, corpus, 3, index)
        b = fuzzing.make_case(target, corpus, 3, index)
        assert a.files == b.files and a.mutations == b.mutations
    other = [fuzzing.make_case(target, corpus, 4, i).files for i in range(20)]
    same = [fuzzing.make_case(target, corpus, 3, i).files for i in range(20)]
    assert other != same  # another seed, other cases


def test_the_corpus_is_rebuilt_byte_for_byte(corpus: Any) -> None:
    """Replays rebuild the corpus, so it must not depend on the time (zip dates, timings)."""
    assert fuzzing.build_corpus().digest() == corpus.digest()


def test_seeds_read_cleanly(corpus: Any, tmp_path: Path) -> None:
    """Unmutated seeds are valid input: fuzzing starts from files the readers accept."""
    for name in ("ply", "pcd", "lzf", "obj", "stl", "npz", "tensor", "agglomerated", "legacy",
                 "detections", "catalogue"):  # fmt: skip
        target = fuzzing.TARGETS[name]
        for k, seed in enumerate(corpus.seeds[target.corpus[0]]):
            case = fuzzing.Case(name, 0, k, seed.name, dict(seed.files), seed.main, [])
            folder = fuzzing.write_case(case, target, corpus, tmp_path / f"{name}-{k}")
            outcome = fuzzing.classify_call(lambda t=target, f=folder, c=case: t.run(f, c.main))
            assert outcome.outcome == "ok", (name, seed.name, outcome)


def test_build_zip_is_read_by_zipfile() -> None:
    payload = fuzz_zip.npy_bytes(np.arange(6.0).reshape(2, 3))
    data = fuzz_zip.build_zip([fuzz_zip.member("points.npy", payload)])
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        assert zf.read("points.npy") == payload
    members = fuzz_zip.zip_members(data)
    assert members is not None and fuzz_zip.member_payload(members[0]) == payload


def test_deflated_zeros_inflate_to_zeros() -> None:
    import zlib

    size = 5 << 20
    out = zlib.decompressobj(-15).decompress(fuzz_zip.deflated_zeros(size))
    assert len(out) == size and not any(out[:: 1 << 16])


def test_split_cases_shares_the_total() -> None:
    names = ["ply", "tensor", "cli_validate"]
    counts = fuzzing.split_cases(1000, names)
    assert sum(counts.values()) == 1000
    assert abs(counts["ply"] - counts["tensor"]) <= 1
    assert abs(counts["ply"] - 4 * counts["cli_validate"]) <= 4  # a CLI target: a quarter


# --- outcome classes ----------------------------------------------------------------------------


def test_keyerror_is_untyped_and_names_the_innermost_afford_sim_frame(tmp_path: Path) -> None:
    def write(handle: Any) -> None:
        raise KeyError("x")

    outcome = fuzzing.classify_call(lambda: atomic_write(tmp_path / "a.bin", write))
    assert outcome.outcome == "untyped"
    assert outcome.key.startswith("KeyError @ afford_sim/io/atomic.py:")
    assert outcome.key.endswith("(atomic_write)")


def test_file_format_error_is_typed(tmp_path: Path) -> None:
    def read() -> None:
        raise FileFormatError("corrupt", path="x")

    assert fuzzing.classify_call(read).outcome == "typed"


def test_memory_error_is_a_memory_failure() -> None:
    def grab() -> None:
        raise MemoryError("Unable to allocate 3 GiB")

    assert fuzzing.classify_call(grab).outcome == "memory"


@pytest.mark.parametrize(
    ("result", "expected"),
    [
        (fuzzing.CliResult(0, "wrote x\n", ""), "ok"),
        (fuzzing.CliResult(2, "", "afford-sim: error: x.ply: corrupt\n"), "typed"),
        (fuzzing.CliResult(1, "", "boom\n"), "traceback"),
        (fuzzing.CliResult(2, "", "Traceback (most recent call last):\n  ...\n"), "traceback"),
    ],
)
def test_cli_exit_codes(result: fuzzing.CliResult, expected: str) -> None:
    assert fuzzing.classify_call(lambda: result, cli=True).outcome == expected


def test_an_exception_escaping_the_cli_is_a_traceback() -> None:
    outcome = fuzzing.classify_call(lambda: {}["k"], cli=True)
    assert outcome.outcome == "traceback" and outcome.key.startswith("KeyError @ ")


def test_the_cli_runner_captures_a_real_command(corpus: Any, tmp_path: Path) -> None:
    target = fuzzing.TARGETS["cli_catalogue"]
    seed = corpus.seeds["catalogue"][0]
    case = fuzzing.Case(target.name, 0, 0, seed.name, dict(seed.files), seed.main, [])
    folder = fuzzing.write_case(case, target, corpus, tmp_path)
    outcome = fuzzing.classify_call(lambda: target.run(folder, case.main), cli=True)
    assert outcome.outcome == "ok" and "Place-bowl" in outcome.detail
    (folder / case.main).write_text("format = [", encoding="utf-8")
    outcome = fuzzing.classify_call(lambda: target.run(folder, case.main), cli=True)
    assert outcome.outcome == "typed" and "afford-sim: error:" in outcome.message


# --- the runner ---------------------------------------------------------------------------------


def test_runner_records_hangs_crashes_and_allocations_and_goes_on(corpus: Any) -> None:
    counts = {"_selftest_keyerror": 2, "_selftest_typed": 2, "_selftest_crash": 1,
              "_selftest_hang": 1, "_selftest_memory": 1, "_selftest_slow": 1}  # fmt: skip
    records = fuzzing.run_campaign(counts, seed=0, workers=2, case_timeout_s=3.0, corpus=corpus)
    assert len(records) == sum(counts.values())
    got = {(r["target"], r["index"]): r["outcome"] for r in records}
    assert got == {
        ("_selftest_keyerror", 0): "untyped", ("_selftest_keyerror", 1): "untyped",
        ("_selftest_typed", 0): "typed", ("_selftest_typed", 1): "typed",
        ("_selftest_crash", 0): "crash", ("_selftest_hang", 0): "timeout",
        ("_selftest_memory", 0): "memory", ("_selftest_slow", 0): "ok",
    }  # fmt: skip
    summary = fuzzing.summarise(records, 0, slow_s=1.0)
    assert summary.per_target["_selftest_slow"]["slow"] == 1
    totals = summary.totals()
    assert totals["untyped"] == 2 and totals["crashed"] == 1 and totals["timeouts"] == 1
    assert totals["memory"] == 1
    key = next(k for k, c in summary.classes.items() if c["outcome"] == "untyped")
    assert summary.classes[key]["count"] == 2
    assert summary.classes[key]["reproducer"] == "_selftest_keyerror:0:0"


def test_replay_writes_the_case(corpus: Any, tmp_path: Path) -> None:
    case, outcome = fuzzing.replay("ply:0:5", tmp_path / "case", corpus)
    expected = fuzzing.make_case(fuzzing.TARGETS["ply"], corpus, 0, 5)
    assert (tmp_path / "case" / case.main).read_bytes() == expected.files[case.main]
    assert outcome.outcome in fuzzing.OUTCOMES


# --- the campaign script ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [["--cases", "0"], ["--seed", "-1"], ["--workers", "0"], ["--reader", "nope"],
     ["--replay", "ply:x"], ["--case-timeout", "0"]],
)  # fmt: skip
def test_script_refuses_bad_options(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        fuzz_readers.main(argv)
    assert info.value.code == 2
    assert "error:" in capsys.readouterr().err


def test_script_ends_with_one_json_line(capsys: pytest.CaptureFixture[str]) -> None:
    with contextlib.redirect_stderr(io.StringIO()):
        code = fuzz_readers.main(["--cases", "12", "--reader", "lzf", "--reader", "stl",
                                  "--workers", "1"])  # fmt: skip
    assert code == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    doc = json.loads(last)
    for key in ("cases", "untyped", "cli_tracebacks", "slow", "memory", "max_case_s",
                "per_reader", "classes"):  # fmt: skip
        assert key in doc
    assert doc["cases"] == 12 and set(doc["per_reader"]) == {"lzf", "stl"}


def test_a_campaign_leaves_this_processs_thread_variables_alone(
    campaign: Any, threads_at_start: dict[str, str | None]
) -> None:
    # The workers get one thread per pool through their environment at spawn. Left set here,
    # NUMBA_NUM_THREADS=1 gave a later numba pool one thread, and numba then refused every
    # later compile ("Cannot set NUMBA_NUM_THREADS to a different value ...").
    import os

    assert campaign  # the session's campaign has run
    assert {v: os.environ.get(v) for v in fuzzing._THREAD_VARIABLES} == threads_at_start
