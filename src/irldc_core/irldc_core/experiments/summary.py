"""Numbers a write-up quotes, computed from a study's rows (JSON-ready).

Every curve is summarised the same way (:func:`curve_summaries`); the
``findings_*`` functions add what one headline claim of ALGORITHM.md §11
needs. They only read rows; nothing here runs an experiment.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from .curves import TEACHER_LEVEL, first_reach, mean_std


def _num(x):
    """A JSON-safe float (None for nan)."""
    x = float(x)
    return None if math.isnan(x) else x


def curve_matrix(rows, method, point):
    """``(budgets (B,), matrix (reps, B))`` of the normalised score for one method at one point."""
    sel = [r for r in rows if r.method == method and r.point == point]
    if not sel:
        raise KeyError(f"no rows for method {method!r} at point {point!r}")
    xs = sorted({r.critiques + r.extra_pairs for r in sel})
    reps = sorted({r.repetition for r in sel})
    col = {x: i for i, x in enumerate(xs)}
    rep = {r: i for i, r in enumerate(reps)}
    m = np.full((len(reps), len(xs)), np.nan)
    for r in sel:
        m[rep[r.repetition], col[r.critiques + r.extra_pairs]] = r.normalised
    if np.isnan(m).any():
        raise ValueError(f"{method} at {point}: repetitions were read at different budgets")
    return np.array(xs), m


def groups(rows):
    """``(method, point)`` pairs in the order the rows list them."""
    return list(OrderedDict.fromkeys((r.method, r.point) for r in rows))


def curve_summary(rows, method, point, level=TEACHER_LEVEL):
    xs, m = curve_matrix(rows, method, point)
    mean, std = mean_std(m)
    per_run = np.array([first_reach(xs, run, level) for run in m])
    reached = ~np.isnan(per_run)
    extra = any(r.extra_pairs for r in rows if r.method == method and r.point == point)
    return {
        "method": method, "point": point, "repetitions": int(m.shape[0]),
        "x": "extra_pairs" if extra else "critiques",
        "budgets": xs.tolist(), "mean": mean.tolist(), "std": std.tolist(),
        "start_mean": float(mean[0]), "start_std": float(std[0]),
        "final_mean": float(mean[-1]), "final_std": float(std[-1]),
        # the first budget at which the MEAN over repetitions is at teacher level (§11)
        "teacher_level_at": _num(first_reach(xs, mean, level)),
        "runs_reaching_teacher_level": float(reached.mean()),
        "median_first_reach": _num(np.median(np.where(reached, per_run, np.inf))) if reached.mean() >= 0.5 else None,
    }


def curve_summaries(rows):
    return [curve_summary(rows, method, point) for method, point in groups(rows)]


class MissingArm(KeyError):
    """A summary needs the curve of an arm the run left out (``irldc-experiment --method``)."""

    def __str__(self):
        return self.args[0]


def find(curves, method, point=None):
    for c in curves:
        if c["method"] == method and (point is None or c["point"] == point):
            return c
    raise MissingArm(f"no curve for {method!r}" + ("" if point is None else f" at {point!r}"))


def mean_at(curve, budget):
    """Mean normalised score at a budget (the last budget ≤ ``budget``)."""
    xs = np.asarray(curve["budgets"])
    i = int(np.searchsorted(xs, budget, side="right")) - 1
    return curve["mean"][max(i, 0)]


def below_everywhere(lower, upper, *, skip_zero=True):
    """Budgets (> 0) at which ``lower``'s mean is not below ``upper``'s."""
    xs = [x for x in lower["budgets"] if x in set(upper["budgets"]) and (x > 0 or not skip_zero)]
    return [x for x in xs if not mean_at(lower, x) < mean_at(upper, x)]


def crossing_ratio(critique_curve, pairs_curve, levels):
    """Critiques over extra optimal pairs needed to reach the same mean score (paper eq. 15, §10).

    Both crossings are interpolated linearly between budgets; a level is skipped
    when one curve starts above it or never reaches it.
    """
    out = []
    for level in levels:
        if critique_curve["mean"][0] >= level or pairs_curve["mean"][0] >= level:
            continue
        nf = first_reach(critique_curve["budgets"], critique_curve["mean"], level, interpolate=True)
        nd = first_reach(pairs_curve["budgets"], pairs_curve["mean"], level, interpolate=True)
        out.append({"level": level, "critiques": _num(nf), "extra_pairs": _num(nd),
                    "ratio": _num(nf / nd) if nd and not math.isnan(nf) and not math.isnan(nd) else None})
    return out


def area(curve):
    """Mean of the mean curve over its budgets (a single number for 'learns faster')."""
    return float(np.mean(curve["mean"]))
