"""Fuzzing campaign over every afford_sim reader and the CLI commands that read files.

Usage::

    python validation/fuzz_readers.py --cases 10000 [--seed 0] [--reader ply ...] [--workers 2]
    python validation/fuzz_readers.py --replay ply:0:17 [--out DIR]
    python validation/fuzz_readers.py --list

The cases (``--cases``, the total) are shared among the readers, CLI targets getting a quarter
of a reader's share each. The campaign prints a table of outcomes per target, every distinct
failure class (exception type and innermost afford_sim frame) with one reproducer, and ends
with one JSON line::

    {"cases": n, "untyped": n, "cli_tracebacks": n, "slow": n, "memory": n, "max_case_s": f,
     "per_reader": {...}, "classes": {...}, ...}

Targets: 0 untyped, 0 CLI tracebacks, 0 memory (no allocation above 2 GB), 0 slow (no case
above 5 s). It exits 0 after a complete campaign whatever the numbers (they are the result), 2
on bad options. ``--replay TARGET:SEED:INDEX`` rebuilds one case, writes its files to ``--out``
(a folder) and runs it in this process, printing the traceback. Harness: ``validation/fuzzing.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fuzz_targets
import fuzzing


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=2000, help="total cases (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--reader", action="append", metavar="NAME",
                   help="target to fuzz (repeatable; default all, see --list)")  # fmt: skip
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument(
        "--case-timeout",
        type=float,
        default=fuzzing.CASE_TIMEOUT_S,
        metavar="S",
        help=f"kill a case after S seconds (default {fuzzing.CASE_TIMEOUT_S:g})",
    )
    p.add_argument("--replay", metavar="TARGET:SEED:INDEX", help="rebuild and run one case")
    p.add_argument("--out", metavar="DIR", help="with --replay: folder for the case's files")
    p.add_argument("--list", action="store_true", help="list the targets and exit")
    return p


def _check(args: argparse.Namespace, parser: argparse.ArgumentParser) -> list[str]:
    if args.cases < 1:
        parser.error(f"--cases: expected a positive count, found {args.cases}")
    if args.seed < 0:
        parser.error(f"--seed: expected a non-negative integer, found {args.seed}")
    if args.workers < 1:
        parser.error(f"--workers: expected at least 1, found {args.workers}")
    if not args.case_timeout > 0:
        parser.error(f"--case-timeout: expected a positive time, found {args.case_timeout}")
    names = args.reader or fuzzing.default_targets()
    unknown = [n for n in names if n not in fuzzing.TARGETS]
    if unknown:
        parser.error(
            f"--reader: unknown {', '.join(unknown)}; known: "
            f"{', '.join(n for n in fuzzing.TARGETS if not n.startswith('_'))}"
        )
    if "verdicts" in names and fuzzing.verdicts_reader() is None:
        parser.error("--reader verdicts: afford_sim has no verdicts-file reader yet "
                     f"(looked for {', '.join(fuzz_targets.VERDICT_READERS)})")  # fmt: skip
    return list(dict.fromkeys(names))


def _replay(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    try:
        name, seed, index = args.replay.rsplit(":", 2)
        int(seed), int(index)
    except ValueError:
        parser.error(f"--replay: expected TARGET:SEED:INDEX, found {args.replay!r}")
    if name not in fuzzing.TARGETS:
        parser.error(f"--replay: unknown target {name!r}")
    out = Path(args.out) if args.out else None
    if out is not None and (out.is_file() or (out.is_dir() and any(out.iterdir()))):
        parser.error(f"--out: {out} exists and is not an empty folder; choose a new folder")
    case, outcome = fuzzing.replay(args.replay, out)
    folder = out or "(a temporary folder)"
    print(f"case {case.reproducer}: seed {case.seed_name!r}, mutations {case.mutations}")
    print(f"files in {folder}: {', '.join(sorted(case.files))}; main {case.main or '(folder)'}")
    print(f"outcome {outcome.outcome} in {outcome.elapsed_s:.3f} s {outcome.key}")
    if outcome.message:
        print(f"message: {outcome.message}")
    if outcome.detail:
        print(outcome.detail)
    return 0


def _table(summary: fuzzing.Summary) -> str:
    cols = ("cases", *fuzzing.OUTCOMES, "slow", "max_s")
    width = max(len(n) for n in summary.per_target) + 2
    lines = ["target".ljust(width) + "".join(c.rjust(10) for c in cols)]
    for name, row in summary.per_target.items():
        cells = [f"{row[c]:.2f}" if c == "max_s" else str(row[c]) for c in cols]
        lines.append(name.ljust(width) + "".join(c.rjust(10) for c in cells))
    return "\n".join(lines)


def _classes(summary: fuzzing.Summary) -> str:
    if not summary.classes:
        return "no failure classes"
    lines = [f"{len(summary.classes)} distinct failure classes:"]
    order = sorted(summary.classes.items(), key=lambda kv: (kv[1]["outcome"], -kv[1]["count"]))
    for key, c in order:
        lines.append(f"  [{c['outcome']}] {key}  x{c['count']} in {', '.join(c['targets'])}")
        lines.append(f"      {c['message'][:160]!r}")
        lines.append(
            f"      reproduce: python validation/fuzz_readers.py --replay "
            f"{c['reproducer']} --out /tmp/fuzz-case  ({'; '.join(c['mutations'])})"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.list:
        for name in fuzzing.TARGETS:
            if not name.startswith("_"):
                t = fuzzing.TARGETS[name]
                print(f"{name:24s} {'cli' if t.cli else 'reader':6s} corpus {', '.join(t.corpus)}")
        return 0
    if args.replay:
        return _replay(args, parser)
    names = _check(args, parser)
    counts = fuzzing.split_cases(args.cases, names)
    t0 = time.perf_counter()
    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.perf_counter()
        if now - last[0] > 10 or done == total:
            last[0] = now
            print(f"  {done}/{total} cases, {now - t0:.0f} s", file=sys.stderr, flush=True)

    print(f"fuzzing {sum(counts.values())} cases over {len(names)} targets, seed {args.seed}, "
          f"{args.workers} workers", file=sys.stderr)  # fmt: skip
    corpus = fuzzing.build_corpus()
    records = fuzzing.run_campaign(
        counts, seed=args.seed, workers=args.workers, case_timeout_s=args.case_timeout,
        corpus=corpus, progress=progress,
    )  # fmt: skip
    summary = fuzzing.summarise(records, args.seed)
    print(_table(summary))
    print()
    print(_classes(summary))
    print("slowest cases: " + ", ".join(f"{c['reproducer']} {c['s']:.2f} s ({c['outcome']})"
                                         for c in summary.slowest))  # fmt: skip
    skipped: dict[str, Any] = {}
    if "verdicts" not in names and fuzzing.verdicts_reader() is None:
        skipped["verdicts"] = "afford_sim has no verdicts-file reader"
    doc = {
        **summary.totals(), "per_reader": summary.per_target, "classes": summary.classes,
        "slowest": summary.slowest, "seed": args.seed, "corpus_sha256": corpus.digest(),
        "skipped": skipped, "wall_s": round(time.perf_counter() - t0, 1),
    }  # fmt: skip
    print(json.dumps(doc, sort_keys=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
