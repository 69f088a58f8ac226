"""The multi-label saliency data set from single-affordance predictions (it-method.md §5.1).

Pure numpy: the caller scores test points of a scene (single iTs, or an agglomerated descriptor
for speed) and passes the ``(n, n_aff, n_o)`` scores here.

1. :func:`label_predictions`: per affordance, the accepted predictions (``max_o S > threshold``)
   on test points at least ``min_height_m`` above the scene floor; positives are those scoring
   at or above the affordance's 75th percentile (in this scene), with their best orientation.
   Background points are test points accepted for **no** affordance (the authors took
   low-scoring *accepted* predictions as "negatives", bug 12; ours are true negatives).
2. :func:`build_examples`: affordances from rarest to commonest take positive test points in
   descending score until each has ``max_per_affordance`` examples, never reusing a point. An
   example is a random subset of exactly ``n_points`` scene points within the crop radius of
   the test point, minus the test point (a crop with fewer points is skipped), labelled
   multi-hot over every affordance positive there plus a background slot, with the orientation
   of each positive label (-1 elsewhere). Then ``floor(mean examples per affordance)``
   background examples (skipped, not padded with noise, when a crop is too small).

A second labelling, which the paper could not make (deviation, issue 13 item 1):
:func:`label_truth` takes the *independent* ground truth of generated rooms (annotations and
exact solids, :func:`afford_sim.evaluation.truth.orientation_labels`) instead of iT scores.
Every point the truth accepts is a positive (there is no score to take a percentile of); its
orientation is the centre of the longest circular run of accepted yaws (the yaw with the most
margin either side), and it ranks by the fraction of accepted yaws.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from afford_sim._checks import check_points, check_shape
from afford_sim._typing import Array, Points3
from afford_sim.errors import ConfigError, ShapeError

__all__ = [
    "DatasetConfig",
    "PredictionLabels",
    "SaliencyDataset",
    "build_examples",
    "concatenate_datasets",
    "label_predictions",
    "label_truth",
    "split_mask",
]


@dataclass(frozen=True)
class DatasetConfig:
    """Parameters of the data set.

    Attributes
    ----------
    n_points : int
        Points per example (2048 in §5.1).
    crop_radius_m : float
        Crop radius about the test point, metres (the authors' 0.806884 = half the largest
        query diagonal; the command passes the library's).
    threshold : float
        A prediction is accepted when its best-orientation score exceeds this (0.5).
    positive_percentile : float
        Positives score at or above this percentile of an affordance's accepted scores (75).
    min_height_m : float
        Predictions lower than the scene floor plus this are dropped (0.2 m).
    max_per_affordance : int
        Examples per affordance (512 in §5.1).
    background : bool
        Add background examples.
    """

    n_points: int = 2048
    crop_radius_m: float = 0.806884
    threshold: float = 0.5
    positive_percentile: float = 75.0
    min_height_m: float = 0.2
    max_per_affordance: int = 512
    background: bool = True

    def __post_init__(self) -> None:
        if self.n_points < 1:
            raise ConfigError(f"n_points: expected >= 1, found {self.n_points}")
        if not self.crop_radius_m > 0:
            raise ConfigError(f"crop_radius_m: expected > 0 m, found {self.crop_radius_m}")
        if not 0 <= self.positive_percentile <= 100:
            raise ConfigError(
                f"positive_percentile: expected 0..100, found {self.positive_percentile}"
            )
        if self.max_per_affordance < 1:
            raise ConfigError(f"max_per_affordance: expected >= 1, found "
                              f"{self.max_per_affordance}")


@dataclass(frozen=True)
class PredictionLabels:
    """Positives and background among a scene's test points.

    Attributes
    ----------
    positive : (n, n_aff) bool
        Test point ``i`` is a positive of affordance ``a``.
    orientation : (n, n_aff) int64
        Best orientation of each positive, -1 elsewhere.
    score : (n, n_aff) float64
        Best-orientation score (ranks the positives).
    background : (n,) bool
        Accepted for no affordance (and above the height bound).
    """

    positive: NDArray[np.bool_]
    orientation: NDArray[np.int64]
    score: Array
    background: NDArray[np.bool_]


@dataclass(frozen=True)
class SaliencyDataset:
    """Multi-label examples (``N`` examples, ``P`` points, ``A`` affordances).

    Attributes
    ----------
    points : (N, P, 3) float32
        Crops centred on their test point (test-point frame = world axes), metres.
    labels : (N, A + 1) uint8
        Multi-hot labels; column ``A`` is background.
    orientations : (N, A) int8
        Orientation of each positive label, -1 elsewhere.
    test_points : (N, 3) float64
        The test point of each example, world frame of its scene, metres.
    scene_ids : (N,) int64
        Index of each example's scene in ``meta["scenes"]``.
    names : list of (str, str)
        ``(affordance, object)`` of each label column ``0..A-1``.
    meta : dict
        JSON-serialisable provenance (scenes, seeds, config, labeller).
    """

    points: NDArray[np.float32]
    labels: NDArray[np.uint8]
    orientations: NDArray[np.int8]
    test_points: Points3
    scene_ids: NDArray[np.int64]
    names: list[tuple[str, str]]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_affordances(self) -> int:
        """Affordance label columns (background excluded)."""
        return len(self.names)

    def __len__(self) -> int:
        """Return the number of examples."""
        return len(self.labels)

    def examples_per_label(self) -> NDArray[np.int64]:
        """Count the examples of each label: (A + 1,) int64, background last."""
        return np.asarray(self.labels.sum(axis=0), dtype=np.int64)

    def subset(self, rows: NDArray[np.int64]) -> SaliencyDataset:
        """Return the examples at ``rows`` (same names and meta)."""
        return SaliencyDataset(
            self.points[rows], self.labels[rows], self.orientations[rows],
            self.test_points[rows], self.scene_ids[rows], self.names, self.meta,
        )  # fmt: skip


def label_predictions(
    scores: Array, test_points: Points3, floor_z: float, config: DatasetConfig | None = None
) -> PredictionLabels:
    """Label a scene's test points from their single-affordance scores (§5.1 steps 2-3).

    Parameters
    ----------
    scores : (n, n_aff, n_o) float64
        Score of every (test point, affordance, orientation), in [0, 1].
    test_points : (n, 3) float64
        Test points, world frame (z up), metres.
    floor_z : float
        Lowest z of the scene, metres.
    config : DatasetConfig, optional
        Threshold, percentile and height bound.

    Returns
    -------
    labels : PredictionLabels
    """
    config = DatasetConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim != 3 or len(s) != len(pts):
        raise ShapeError(
            f"scores: expected shape ({len(pts)}, n_aff, n_o), found {s.shape}; score every "
            "test point for every affordance and orientation",
            name="scores", expected=(len(pts), None, None), actual=s.shape,
        )  # fmt: skip
    best = s.max(axis=2)
    best_o = s.argmax(axis=2).astype(np.int64)
    high = pts[:, 2] >= floor_z + config.min_height_m
    accepted = (best > config.threshold) & high[:, None]
    positive = np.zeros_like(accepted)
    for a in range(s.shape[1]):
        acc = accepted[:, a]
        if acc.any():
            cut = np.percentile(best[acc, a], config.positive_percentile)
            positive[:, a] = acc & (best[:, a] >= cut)
    orientation = np.where(positive, best_o, -1)
    background = high & ~(best > config.threshold).any(axis=1)
    return PredictionLabels(positive, orientation, best, background)


def _central_yaw(accepted: NDArray[np.bool_]) -> int:
    """Centre of the longest circular run of True in an (n_o,) row (-1 when none is True).

    An even run has two middles; the first one (counter-clockwise order) is taken.
    """
    n = len(accepted)
    if not accepted.any():
        return -1
    if accepted.all():
        return 0
    start = int(np.flatnonzero(~accepted)[0]) + 1  # a run never wraps past this False
    best_len, best_mid, run = 0, -1, 0
    for k in range(n):
        o = (start + k) % n
        run = run + 1 if accepted[o] else 0
        if run > best_len:
            best_len, best_mid = run, (o - run // 2) % n
    return best_mid


def label_truth(
    orientation_truth: NDArray[np.bool_],
    test_points: Points3,
    floor_z: float,
    config: DatasetConfig | None = None,
) -> PredictionLabels:
    """Label a scene's test points from independent ground truth instead of iT scores.

    Parameters
    ----------
    orientation_truth : (n, n_aff, n_o) bool
        True where affordance ``a`` holds at test point ``i`` with the object turned by
        orientation ``o`` (:func:`afford_sim.evaluation.truth.orientation_labels` per
        affordance, stacked on axis 1).
    test_points : (n, 3) float64
        Test points, world frame (z up), metres.
    floor_z : float
        Lowest z of the scene, metres.
    config : DatasetConfig, optional
        Only ``min_height_m`` is used (the same height bound as :func:`label_predictions`).

    Returns
    -------
    labels : PredictionLabels
        Positives where the truth holds at some orientation (above the height bound), the
        central accepted yaw as orientation, the fraction of accepted yaws as score;
        background where no affordance holds.

    Raises
    ------
    ShapeError
        If ``orientation_truth`` is not ``(n, n_aff, n_o)`` for the ``n`` test points.
    """
    config = DatasetConfig() if config is None else config
    pts = check_points(test_points, "test_points")
    truth = np.asarray(orientation_truth)
    if truth.ndim != 3 or len(truth) != len(pts) or truth.dtype != np.bool_:
        raise ShapeError(
            f"orientation_truth: expected a bool array of shape ({len(pts)}, n_aff, n_o), "
            f"found {truth.dtype} {truth.shape}; stack orientation_labels() of every affordance "
            "on axis 1",
            name="orientation_truth", expected=(len(pts), None, None), actual=truth.shape,
        )  # fmt: skip
    high = pts[:, 2] >= floor_z + config.min_height_m
    positive = truth.any(axis=2) & high[:, None]
    orientation = np.full(positive.shape, -1, dtype=np.int64)
    for i, a in zip(*np.nonzero(positive), strict=True):
        orientation[i, a] = _central_yaw(truth[i, a])
    score = truth.mean(axis=2).astype(np.float64)
    background = high & ~truth.any(axis=(1, 2))
    return PredictionLabels(positive, orientation, score, background)


def _crop(
    tree: cKDTree, scene: Points3, centre: Array, config: DatasetConfig, rng: np.random.Generator
) -> NDArray[np.float32] | None:
    """``n_points`` random scene points within the crop radius, minus ``centre``, or None."""
    idx = np.asarray(tree.query_ball_point(centre, config.crop_radius_m), dtype=np.int64)
    if len(idx) < config.n_points:
        return None
    pick = rng.choice(idx, size=config.n_points, replace=False)
    return np.asarray(scene[pick] - centre, dtype=np.float32)


def build_examples(
    scene_points: Points3,
    test_points: Points3,
    labels: PredictionLabels,
    names: Sequence[tuple[str, str]],
    config: DatasetConfig | None = None,
    rng: np.random.Generator | None = None,
    *,
    scene_id: int = 0,
) -> SaliencyDataset:
    """Cut the examples of one scene (§5.1 steps 5-6).

    Parameters
    ----------
    scene_points : (m, 3) float64
        Scene cloud, world frame, metres.
    test_points : (n, 3) float64
        The labelled test points, world frame, metres.
    labels : PredictionLabels
        From :func:`label_predictions` on the same test points.
    names : sequence of (str, str)
        ``(affordance, object)`` of each affordance column.
    config : DatasetConfig, optional
        Crop size and counts.
    rng : numpy.random.Generator, optional
        Draws the crop subsets (``None``: ``default_rng()``).
    scene_id : int
        Stored with every example.

    Returns
    -------
    dataset : SaliencyDataset
        This scene's examples (possibly none).
    """
    config = DatasetConfig() if config is None else config
    rng = np.random.default_rng() if rng is None else rng
    scene = check_points(scene_points, "scene_points")
    pts = check_points(test_points, "test_points")
    n_aff = len(names)
    check_shape(labels.positive, (len(pts), n_aff), "labels.positive")
    tree = cKDTree(scene)
    used = np.zeros(len(pts), dtype=bool)
    crops: list[NDArray[np.float32]] = []
    rows: list[int] = []
    per_aff = np.zeros(n_aff, dtype=np.int64)
    for a in np.argsort(labels.positive.sum(axis=0), kind="stable"):
        cand = np.flatnonzero(labels.positive[:, a] & ~used)
        cand = cand[np.argsort(-labels.score[cand, a], kind="stable")]
        for i in cand:
            if per_aff[a] >= config.max_per_affordance:
                break
            crop = _crop(tree, scene, pts[i], config, rng)
            used[i] = True
            if crop is None:
                continue
            crops.append(crop)
            rows.append(int(i))
            per_aff += labels.positive[i]
    label = np.zeros((len(rows), n_aff + 1), dtype=np.uint8)
    orient = np.full((len(rows), n_aff), -1, dtype=np.int8)
    if rows:
        label[:, :n_aff] = labels.positive[rows]
        orient[:] = labels.orientation[rows]
    if config.background:
        have = per_aff[per_aff > 0]
        n_bg = int(np.floor(have.mean())) if len(have) else 0
        bg_rows: list[int] = []
        for i in rng.permutation(np.flatnonzero(labels.background & ~used)):
            if len(bg_rows) >= n_bg:
                break
            crop = _crop(tree, scene, pts[i], config, rng)
            if crop is not None:
                crops.append(crop)
                bg_rows.append(int(i))
        bg = np.zeros((len(bg_rows), n_aff + 1), dtype=np.uint8)
        bg[:, n_aff] = 1
        label = np.concatenate([label, bg])
        orient = np.concatenate([orient, np.full((len(bg_rows), n_aff), -1, np.int8)])
        rows += bg_rows
    points = np.stack(crops) if crops else np.zeros((0, config.n_points, 3), np.float32)
    return SaliencyDataset(
        points=points, labels=label, orientations=orient,
        test_points=pts[rows] if rows else np.zeros((0, 3)),
        scene_ids=np.full(len(rows), scene_id, dtype=np.int64), names=list(names),
    )  # fmt: skip


def concatenate_datasets(
    parts: Sequence[SaliencyDataset], meta: dict[str, Any] | None = None
) -> SaliencyDataset:
    """Join per-scene data sets with the same names into one (``meta`` replaces theirs)."""
    if not parts:
        raise ConfigError("parts: expected at least one data set, found none")
    names = parts[0].names
    for p in parts:
        if p.names != names:
            raise ConfigError("parts: data sets label different affordances; build them from "
                              "the same library")
    return SaliencyDataset(
        points=np.concatenate([p.points for p in parts]),
        labels=np.concatenate([p.labels for p in parts]),
        orientations=np.concatenate([p.orientations for p in parts]),
        test_points=np.concatenate([p.test_points for p in parts]),
        scene_ids=np.concatenate([p.scene_ids for p in parts]),
        names=list(names), meta=dict(meta or {}),
    )  # fmt: skip


def split_mask(n: int, test_fraction: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Draw an (n,) bool held-out mask with ``round(test_fraction * n)`` True entries."""
    if not 0.0 < test_fraction < 1.0:
        raise ConfigError(f"test_fraction: expected a value in (0, 1), found {test_fraction}")
    mask = np.zeros(n, dtype=bool)
    mask[rng.permutation(n)[: round(test_fraction * n)]] = True
    return mask
