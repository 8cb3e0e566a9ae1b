"""Aligning learning curves and reading them (RESULTS.md, ALGORITHM.md §11).

A teaching run records ``(critiques used, normalised score)`` after every
update, at critique counts that depend on the run. To average repetitions the
curve is read at fixed budgets ``0, 10, 20, …``: the score at budget ``b`` is
the score of the learner after its last update that used at most ``b``
critiques — what a teacher who stopped at ``b`` would be left with.
"""

from __future__ import annotations

import math

import numpy as np

TEACHER_LEVEL = 0.98     # ALGORITHM.md §11: "teacher level" = mean normalised score ≥ 0.98


def at_budgets(critiques, scores, budgets):
    """``(len(budgets),)`` step-function reading of a curve recorded at ``critiques``.

    ``critiques`` must be non-decreasing and start at 0 (the stage-1 record).
    """
    critiques = np.asarray(critiques)
    scores = np.asarray(scores, dtype=float)
    if len(critiques) == 0 or critiques[0] != 0:
        raise ValueError("a teaching curve starts with the record at 0 critiques")
    if np.any(np.diff(critiques) < 0):
        raise ValueError("critique counts of a teaching curve must not decrease")
    idx = np.searchsorted(critiques, np.asarray(budgets), side="right") - 1
    return scores[idx]


def first_reach(budgets, values, level=TEACHER_LEVEL, *, interpolate=False):
    """The first budget where ``values ≥ level`` (nan if never).

    ``interpolate=True`` places the crossing on the straight line between the
    two budgets around it (used to compare two curves on different grids).
    """
    budgets = np.asarray(budgets, dtype=float)
    values = np.asarray(values, dtype=float)
    hit = np.flatnonzero(values >= level)
    if hit.size == 0:
        return math.nan
    i = int(hit[0])
    if not interpolate or i == 0:
        return float(budgets[i])
    x0, x1, y0, y1 = budgets[i - 1], budgets[i], values[i - 1], values[i]
    return float(x0 + (level - y0) / (y1 - y0) * (x1 - x0))


def mean_std(matrix):
    """Mean and (population) standard deviation over repetitions (rows)."""
    matrix = np.asarray(matrix, dtype=float)
    return matrix.mean(axis=0), matrix.std(axis=0)
