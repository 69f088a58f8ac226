"""Figures of ``eval_detection.py``: AP, precision, recall, physics precision; the plots."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import eval_pr as ep
import numpy as np

from afford_sim.kinds import CHECKABLE_KINDS

KINDS = ("Place", "Hang", "Fill", "Sit")


def _nan_none(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def summarise(
    thresholds: Mapping[str, float],
    scenes: Sequence[Any],
    scores: Sequence[dict[str, np.ndarray]],
    verdicts: Sequence[dict[str, dict[str, list[str]]]],
    names: Sequence[str],
    variants: Sequence[str],
) -> dict[str, Any]:
    """Figures of every variant over a set of scenes (see the module docstring)."""
    out: dict[str, Any] = {"variants": {}, "per_affordance": {}, "curves": {}}
    for v in variants:
        fig: dict[str, Any] = {"threshold": thresholds[v]}
        per_aff: dict[str, Any] = {}
        curves: dict[str, Any] = {}
        for kind in KINDS:
            pooled_s, pooled_l, aps, sources = [], [], [], {"generated": [], "real": []}
            for j, name in enumerate(names):
                if not name.startswith(kind + "-"):
                    continue
                rows = [
                    (sc[v][:, j].max(axis=1), scene.labels[name], scene.kind == "sensor")
                    for scene, sc in zip(scenes, scores, strict=True)
                    if name in scene.labels
                ]
                if not rows:
                    continue
                s = np.concatenate([r[0] for r in rows])
                lab = np.concatenate([r[1] for r in rows])
                ap = ep.pr_curve(s, lab, int(lab.sum()))["ap"]
                per_aff[name] = {"ap": _nan_none(ap), "n_pos": int(lab.sum()), "n": len(lab)}
                if lab.any():
                    aps.append(ap)
                for src, real in (("generated", False), ("real", True)):
                    sel = [r for r in rows if r[2] == real]
                    ls = np.concatenate([r[1] for r in sel]) if sel else np.zeros(0, bool)
                    if ls.any():
                        ss = np.concatenate([r[0] for r in sel])
                        sources[src].append(ep.pr_curve(ss, ls, int(ls.sum()))["ap"])
                pooled_s.append(s)
                pooled_l.append(lab)
            key = kind.lower()
            if not pooled_s:
                fig[f"{key}_ap"] = None
                continue
            s, lab = np.concatenate(pooled_s), np.concatenate(pooled_l)
            c = ep.pr_curve(s, lab, int(lab.sum()))
            sel = s >= thresholds[v]
            tp = int((sel & lab).sum())
            fig[f"{key}_ap"] = _nan_none(float(np.mean(aps))) if aps else None
            fig[f"{key}_ap_pooled"] = _nan_none(c["ap"])
            fig[f"{key}_precision"] = tp / int(sel.sum()) if sel.any() else None
            fig[f"{key}_recall"] = tp / int(lab.sum()) if lab.any() else None
            fig[f"{key}_positives"] = int(lab.sum())
            fig[f"{key}_pairs"] = len(lab)
            if kind == "Place":
                for src, vals in sources.items():
                    fig[f"place_ap_{src}"] = float(np.mean(vals)) if vals else None
            curves[kind] = ep._thin(c, 200)
        stable = {kind: [0, 0] for kind in CHECKABLE_KINDS}
        for ver in verdicts:
            for name, vs in ver.get(v, {}).items():
                cell = stable[name.split("-", 1)[0]]
                cell[0] += sum(x == "stable" for x in vs)
                cell[1] += len(vs)
        n_ok, n_all = sum(c[0] for c in stable.values()), sum(c[1] for c in stable.values())
        fig["physics_precision_at_8"] = n_ok / n_all if n_all else None
        fig["physics_checks"] = n_all
        for kind, (a, b) in stable.items():
            fig[f"physics_precision_at_8_{kind.lower()}"] = a / b if b else None
        out["variants"][v] = fig
        out["per_affordance"][v] = per_aff
        out["curves"][v] = curves
    return out


def plot_all(res: dict[str, Any], out: Path, suffix: str) -> list[str]:
    """PR curves per kind, per-affordance AP and physics precision bars (dev split)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dev = res["dev"]
    variants = list(dev["variants"])
    paths = []
    fig, axes = plt.subplots(1, len(KINDS), figsize=(5 * len(KINDS), 4.5), sharey=True)
    for ax, kind in zip(axes, KINDS, strict=True):
        for v in variants:
            c = dev["curves"][v].get(kind)
            if c:
                ap = dev["variants"][v].get(f"{kind.lower()}_ap")
                ax.step(
                    c["recall"],
                    c["precision"],
                    where="post",
                    label=f"{v} ({'-' if ap is None else f'{ap:.2f}'})",
                )
        ax.set_title(f"{kind} (pooled pairs; legend: mean AP)")
        ax.set_xlabel("recall")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("precision")
    fig.tight_layout()
    paths.append(str(out / f"eval_detection_pr{suffix}.png"))
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    names = res["affordances"]
    fig, ax = plt.subplots(figsize=(12, 4.5))
    w = 0.8 / len(variants)
    x = np.arange(len(names))
    for k, v in enumerate(variants):
        vals = [dev["per_affordance"][v].get(n, {}).get("ap") for n in names]
        ax.bar(
            x + (k - (len(variants) - 1) / 2) * w,
            [np.nan if a is None else a for a in vals],
            w,
            label=v,
        )
    ax.set_xticks(x, names, rotation=30, fontsize=8)
    ax.set_ylabel("average precision")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, ncol=4)
    ax.set_title("AP per affordance against independent ground truth (dev split)")
    fig.tight_layout()
    paths.append(str(out / f"eval_detection_ap{suffix}.png"))
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    keys = [
        "physics_precision_at_8",
        *(f"physics_precision_at_8_{k.lower()}" for k in CHECKABLE_KINDS),
    ]
    w = 0.8 / len(keys)
    x = np.arange(len(variants))
    for k, key in enumerate(keys):
        vals = [dev["variants"][v].get(key) for v in variants]
        ax.bar(
            x + (k - (len(keys) - 1) / 2) * w,
            [np.nan if a is None else a for a in vals],
            w,
            label="all" if key == keys[0] else key.rsplit("_", 1)[-1],
        )
    ax.set_xticks(x, variants, rotation=20, fontsize=8)
    ax.set_ylabel("stable / validated, top 8")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8)
    ax.set_title("Physics-validated precision of the top-8 detections (MuJoCo, dev split)")
    fig.tight_layout()
    paths.append(str(out / f"eval_detection_physics{suffix}.png"))
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


