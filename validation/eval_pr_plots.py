"""The four PNGs of ``validation/eval_pr.py``: PR curves, per-affordance precision, keypoint
reduction and time per test point, drawn from its JSON-ready result dict (matplotlib, Agg).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def _save(fig: Any, path: Path) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def _plot_pr_curves(res: dict[str, Any], out: Path, paper_auc: Mapping[str, float]) -> str:
    import matplotlib.pyplot as plt

    variants = list(res["variants"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    for ax, key, title in zip(
        axes,
        ("any_orientation", "orientation_match"),
        ("TP: ground truth positive", "TP: positive and same orientation"),
        strict=True,
    ):
        for v in variants:
            d = res["variants"][v][key]
            c = d["curve"]
            ax.step(
                c["recall"],
                c["precision"],
                where="post",
                label=f"{v} (AUC {d['auc']:.3f}"
                + (f"; paper {paper_auc[v]:.4f})" if v in paper_auc else ")"),
            )
        ax.set_xlabel("recall")
        ax.set_title(title)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_ylabel("precision")
    fig.suptitle(
        f"PR vs single-affordance ground truth: {res['n_test_points']} test points, "
        f"{res['n_scenes']} scenes, {res['n_gt_positive']} positive pairs"
    )
    return _save(fig, out / "pr_curves.png")


def _plot_per_affordance_precision(res: dict[str, Any], out: Path) -> str:
    import matplotlib.pyplot as plt

    variants = list(res["variants"])
    names = res["affordances"]
    shown = [i for i, n in enumerate(names)
             if res["gt_positive_per_affordance"][n] > 0
             or any(res["variants"][v]["any_orientation"]["per_affordance_predicted"][n]
                    for v in variants)]  # fmt: skip
    fig, ax = plt.subplots(figsize=(max(8, 0.32 * len(shown) * len(variants) / 1.5), 5.5))
    w = 0.8 / len(variants)
    x = np.arange(len(shown))
    for j, v in enumerate(variants):
        pa = res["variants"][v]["any_orientation"]["per_affordance_precision"]
        vals = [np.nan if pa[names[i]] is None else pa[names[i]] for i in shown]
        ax.bar(x + (j - (len(variants) - 1) / 2) * w, vals, w, label=v)
    ax.set_xticks(x, [names[i] for i in shown], rotation=90, fontsize=7)
    ax.set_ylabel(f"precision at score >= {res['config']['precision_threshold']}")
    ax.set_ylim(0, 1.05)
    ax.set_title(
        "Per-affordance precision (affordances with a GT positive or a prediction; "
        "missing bar = no prediction)",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    return _save(fig, out / "per_affordance_precision.png")


def _plot_keypoint_reduction(res: dict[str, Any], out: Path) -> str:
    import matplotlib.pyplot as plt

    variants = list(res["variants"])
    red = res["keypoint_reduction"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    n_in = red[variants[0]]["n_keypoints_in"]
    labels = ["input keypoints", *variants]
    vals = [n_in, *[red[v]["n_cells"] for v in variants]]
    bars = ax.bar(labels, vals, color=["grey", *[f"C{i}" for i in range(len(labels) - 1)]])
    for b, v in zip(bars[1:], variants, strict=True):
        ax.annotate(f"{red[v]['reduction']:.2f}x\n{red[v]['n_entries']:,} entries",
                    (b.get_x() + b.get_width() / 2, b.get_height()), ha="center", va="bottom",
                    fontsize=8)  # fmt: skip
    ax.annotate(f"{n_in:,}", (bars[0].get_x() + bars[0].get_width() / 2, n_in), ha="center",
                va="bottom", fontsize=8)  # fmt: skip
    ax.set_ylabel("cells (all 8 orientations)")
    ax.tick_params(axis="x", labelsize=8, labelrotation=20)
    ax.set_title(f"Keypoint reduction, {len(res['affordances'])} affordances")
    return _save(fig, out / "keypoint_reduction.png")


def _plot_time_per_point(res: dict[str, Any], out: Path) -> str:
    import matplotlib.pyplot as plt

    tpp = res["time_per_test_point_s"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    labels = list(tpp)
    colours = ["grey", *[f"C{i}" for i in range(len(labels) - 1)]]
    bars = ax.bar(labels, [tpp[k] * 1e3 for k in labels], color=colours)
    for b, k in zip(bars, labels, strict=True):
        ax.annotate(
            f"{tpp[k] * 1e3:.0f} ms",
            (b.get_x() + b.get_width() / 2, b.get_height()),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_ylabel("ms per test point (all affordances x 8 orientations)")
    ax.set_title(f"Time per test point ({res['config'].get('machine', '')})")
    ax.tick_params(axis="x", labelsize=8, labelrotation=20)
    return _save(fig, out / "time_per_point.png")


def plot_all(res: dict[str, Any], out: Path, paper_auc: Mapping[str, float]) -> list[str]:
    """Write the four PNGs into ``out``; returns their paths (``paper_auc`` labels the curves)."""
    import matplotlib

    matplotlib.use("Agg")
    return [
        _plot_pr_curves(res, out, paper_auc),
        _plot_per_affordance_precision(res, out),
        _plot_keypoint_reduction(res, out),
        _plot_time_per_point(res, out),
    ]
