"""Scores of feature masks and distance functions against ground truth.

Masks are scored against "within r of a sharp edge" (precision, recall, F1,
MCC); distance functions by RMSE against the true distance truncated at a cap
(the largest neighbourhood radius), as DEF (Matveev et al. 2022) scores
distance-to-feature fields.
"""
from __future__ import annotations

import math

import numpy as np


def _as_bool(a, name):
    arr = np.asarray(a)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    return arr.astype(bool)


def mask_scores(mask, truth) -> dict:
    """Confusion counts, precision, recall, F1 and Matthews correlation of a mask.

    Parameters
    ----------
    mask, truth : (N,) bool arrays
        Predicted and true feature points.

    Returns
    -------
    dict
        ``tp, fp, fn, tn, precision, recall, f1, mcc``; a ratio with a zero
        denominator is 0 (F1 of two empty masks is 1).
    """
    m, t = _as_bool(mask, "mask"), _as_bool(truth, "truth")
    if m.shape != t.shape:
        raise ValueError(f"mask and truth differ in length: {m.size} vs {t.size}")
    tp = int(np.count_nonzero(m & t))
    fp = int(np.count_nonzero(m & ~t))
    fn = int(np.count_nonzero(~m & t))
    tn = int(m.size - tp - fp - fn)
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * tp / (2 * tp + fp + fn) if (2 * tp + fp + fn) else 1.0
    den = math.sqrt(float(tp + fp) * (tp + fn) * (tn + fp) * (tn + fn))
    mcc = (tp * tn - fp * fn) / den if den else 0.0
    return {"tp": tp, "fp": fp, "fn": fn, "tn": tn, "precision": precision, "recall": recall,
            "f1": f1, "mcc": mcc}


def f1_score(mask, truth) -> float:
    """F1 of a mask against the truth (see :func:`mask_scores`).

    Parameters
    ----------
    mask, truth : (N,) bool arrays
        Predicted and true feature points.

    Returns
    -------
    float
        2 TP / (2 TP + FP + FN); 1 where both are empty.
    """
    return mask_scores(mask, truth)["f1"]


def best_threshold(values, truth, thresholds=None) -> tuple[float, float]:
    """Best F1 over thresholds of ``values <= threshold``.

    Parameters
    ----------
    values : (N,) float array
        A distance function (NaN never flagged).
    truth : (N,) bool array
    thresholds : array_like, optional
        Candidates; default: 200 quantiles of the finite values.

    Returns
    -------
    (f1, threshold)
    """
    v = np.asarray(values, dtype=np.float64)
    t = _as_bool(truth, "truth")
    finite = np.isfinite(v)
    if thresholds is None:
        thresholds = np.unique(np.quantile(v[finite], np.linspace(0, 1, 201))) if finite.any() else [0.0]
    # sweep: sort once, count positives below each threshold
    order = np.argsort(np.where(finite, v, np.inf), kind="stable")
    vs = np.where(finite, v, np.inf)[order]
    ts = t[order]
    cum_tp = np.concatenate([[0], np.cumsum(ts)])
    total_t = int(t.sum())
    best = (-1.0, float(thresholds[0]))
    for th in thresholds:
        k = int(np.searchsorted(vs, th, side="right"))
        tp = int(cum_tp[k])
        f1 = 2 * tp / (k + total_t) if (k + total_t) else 1.0
        if f1 > best[0]:
            best = (f1, float(th))
    return best


def distance_rmse(estimate, truth_distance, cap) -> float:
    """RMSE of a distance function against the true distance, both truncated at ``cap``.

    Only points whose true distance is at most ``cap`` count (farther points
    cannot be resolved by a neighbourhood of radius ``cap``).  Negative
    estimates (the paper's -max replacement) count as 0.

    Parameters
    ----------
    estimate, truth_distance : (N,) float arrays (same units)
    cap : float or (N,) float array
        Truncation radius: one value (e.g. the largest neighbourhood radius of
        the cloud) or one per point (e.g. each point's own k_max radius).
    """
    e = np.asarray(estimate, dtype=np.float64)
    d = np.asarray(truth_distance, dtype=np.float64)
    c = np.broadcast_to(np.asarray(cap, dtype=np.float64), e.shape)
    e = np.clip(e, 0.0, c)
    sel = (d <= c) & np.isfinite(e)
    if not sel.any():
        return 0.0
    return float(np.sqrt(np.mean((e[sel] - np.minimum(d[sel], c[sel])) ** 2)))


def _points_along(a, b, step):
    """The midpoints of pieces at most ``step`` long that cut the segments ``a[i] -> b[i]``, and
    the length each one stands for."""
    seg = b - a
    length = np.linalg.norm(seg, axis=1)
    per = np.maximum(1, np.ceil(length / step).astype(np.int64))
    sid = np.repeat(np.arange(len(a)), per)
    t = (np.concatenate([np.arange(m) for m in per]) + 0.5) / per[sid]  # midpoints of the pieces
    return a[sid] + t[:, None] * seg[sid], (length / per)[sid]


def line_scores(vertices, edges, truth_a, truth_b, r: float) -> dict:
    """Precision, recall and F1 of feature lines against true sharp edges, by length.

    Parameters
    ----------
    vertices : (m, 3) float array
        Line vertices (``FeatureLines.vertices``).
    edges : (e, 2) int array
        Line segments as vertex index pairs (``FeatureLines.edges``).
    truth_a, truth_b : (t, 3) float arrays
        True sharp edges as segments ``truth_a[i] -> truth_b[i]`` (for a mesh:
        ``v[fastfeat.datasets.sharp_edges(v, f)].transpose(1, 0, 2)``).
    r : float
        Tolerance (input units): line length within ``r`` of a true edge is
        correct, true edge length within ``r`` of a line is found.

    Returns
    -------
    dict
        ``precision`` (fraction of the lines' length near a true edge),
        ``recall`` (fraction of the true edges' length near a line), ``f1``,
        ``chamfer`` (mean of the two mean distances, input units: lines to truth
        and truth to lines, each length-weighted) and ``length`` (of the lines).
    """
    from fastfeat.datasets import distance_to_segments

    v = np.asarray(vertices, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    ta, tb = np.asarray(truth_a, dtype=np.float64), np.asarray(truth_b, dtype=np.float64)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"r must be a finite number > 0, got {r}")
    step = r / 4
    if e.shape[0] == 0 or ta.shape[0] == 0:
        return {"precision": 0.0, "recall": 0.0, "f1": 0.0, "chamfer": math.inf,
                "length": 0.0}
    lp, lw = _points_along(v[e[:, 0]], v[e[:, 1]], step)
    tp, tw = _points_along(ta, tb, step)
    d_line = distance_to_segments(lp, ta, tb)
    d_truth = distance_to_segments(tp, v[e[:, 0]], v[e[:, 1]])
    precision = float(lw[d_line <= r].sum() / lw.sum())
    recall = float(tw[d_truth <= r].sum() / tw.sum())
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    chamfer = 0.5 * (float((lw * d_line).sum() / lw.sum()) + float((tw * d_truth).sum() / tw.sum()))
    return {"precision": precision, "recall": recall, "f1": f1, "chamfer": chamfer, "length": float(lw.sum())}
