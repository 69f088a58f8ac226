"""Where the best-scored mistakes of ``eval_detection.py`` lie, by test-point group.

Reads the finished scene units of a full (or ``--quick``) evaluation run and, for each variant
and affordance asked for, prints the pooled AP over the generated rooms, the AP within one
test-point group (default ``hook``), how the positives spread over the groups, and the groups
of the negatives among the ``--top`` best-scored test points.

The units keep labels and scores per test point, not the sampler's tags. The groups are
recovered from the sampler's order (:func:`afford_sim.evaluation.test_points.sample_from_masks`:
support, hook, tap, seat, then uniform, in the counts of the run's ``room_points``). That is
exact when every targeted tag found enough candidates; a room short of, say, hook candidates
shifts the later groups. Rooms with another number of test points (the captures) are skipped.

Usage::

    python validation/eval_detection_groups.py [--units validation/results/eval_detection_units]
        [--variants single agglomeration_1cm] [--affordances Hang-mug Hang-handbag Fill-cup]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from eval_detection import AFFORDANCES, ep
from eval_detection_jobs import ROOM_POINTS

GROUP_ORDER = ("support", "hook", "tap", "seat", "uniform")


def average_precision(y: np.ndarray, s: np.ndarray) -> float:
    """AP of scores ``s`` against booleans ``y``, as the evaluation computes it (NaN without a
    positive): ``eval_pr.pr_curve``."""
    return float(ep.pr_curve(s, y, int(y.sum()))["ap"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--units", type=Path,
                    default=Path(__file__).parent / "results" / "eval_detection_units")
    ap.add_argument("--mode", choices=sorted(ROOM_POINTS), default="full")
    ap.add_argument("--variants", nargs="+", default=["single", "agglomeration_1cm"])
    ap.add_argument("--affordances", nargs="+", default=["Hang-mug", "Hang-handbag", "Fill-cup"])
    ap.add_argument("--group", default="hook")
    ap.add_argument("--top", type=int, default=100)
    args = ap.parse_args()

    counts = ROOM_POINTS[args.mode]
    groups = np.concatenate([[g] * int(counts.get(g, 0)) for g in GROUP_ORDER])
    units = sorted(p for p in (args.units / "units").glob("*") if (p / "scores.npz").exists())
    if not units:
        raise SystemExit(f"{args.units}: no finished units; run validation/eval_detection.py first")
    out = []
    for variant in args.variants:
        for aff in args.affordances:
            a = AFFORDANCES.index(aff)
            ys, ss = [], []
            for unit in units:
                row = json.loads((unit / "scene.json").read_text())["row"]
                if row["n_test_points"] != len(groups):
                    continue
                z = np.load(unit / "scores.npz")
                ys.append(z[f"label/{aff}"].astype(bool))
                ss.append(z[f"score/{variant}"][:, a].max(axis=-1))
            y, s = np.concatenate(ys), np.concatenate(ss)
            g = np.tile(groups, len(ys))
            top = np.argsort(-s, kind="stable")[: args.top]
            inside = g == args.group
            res = {"variant": variant, "affordance": aff, "rooms": len(ys),
                   "positives": int(y.sum()), "ap": average_precision(y, s),
                   f"ap_in_{args.group}": average_precision(y[inside], s[inside]),
                   "positives_by_group": dict(Counter(g[y].tolist())),
                   f"top{args.top}_negatives_by_group": dict(Counter(g[top][~y[top]].tolist()))}
            out.append(res)
            print(f"{variant:24s} {aff:14s} rooms {len(ys)} positives {res['positives']:4d} "
                  f"AP {res['ap']:.3f}, within {args.group} {res[f'ap_in_{args.group}']:.3f}; "
                  f"positives {res['positives_by_group']}; negatives in the top {args.top} "
                  f"{res[f'top{args.top}_negatives_by_group']}")
    print(json.dumps({"groups": list(GROUP_ORDER), "results": out}))


if __name__ == "__main__":
    main()
