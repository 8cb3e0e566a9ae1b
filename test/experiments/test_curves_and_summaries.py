"""Reading learning curves at fixed budgets and the numbers RESULTS.md quotes (hand-checkable)."""

import math

import numpy as np
import pytest

from irldc_core.experiments.curves import at_budgets, first_reach
from irldc_core.experiments.grid import Row
from irldc_core.experiments.summary import below_everywhere, crossing_ratio, curve_summary


def test_curve_at_a_budget_is_the_learner_after_its_last_update_within_it():
    crit = [0, 10, 20, 35]
    score = [0.1, 0.5, 0.7, 0.9]
    np.testing.assert_array_equal(at_budgets(crit, score, [0, 5, 10, 30, 35, 50]), [0.1, 0.1, 0.5, 0.7, 0.9, 0.9])


def test_curve_must_start_at_zero_critiques():
    with pytest.raises(ValueError, match="starts with the record at 0"):
        at_budgets([10, 20], [0.1, 0.2], [0, 10])


def test_first_reach_is_the_first_budget_at_the_level_or_nan():
    assert first_reach([0, 10, 20], [0.5, 0.98, 0.99]) == 10
    assert math.isnan(first_reach([0, 10, 20], [0.5, 0.6, 0.97]))


def test_first_reach_interpolated_lies_on_the_chord():
    assert first_reach([0, 10, 20], [0.0, 0.4, 0.8], 0.6, interpolate=True) == pytest.approx(15.0)


def _rows(method, values_by_rep, extra=False):
    out = []
    for rep, values in enumerate(values_by_rep):
        for b, v in zip((0, 10, 20), values):
            out.append(Row("s", method, "P", rep, 0 if extra else b, b if extra else 0, v, v))
    return out


def test_curve_summary_reports_the_mean_curve_and_when_it_reaches_teacher_level():
    rows = _rows("m", [[0.2, 0.97, 1.0], [0.4, 0.99, 1.0]])
    c = curve_summary(rows, "m", "P")
    assert c["mean"] == pytest.approx([0.3, 0.98, 1.0])
    assert c["std"] == pytest.approx([0.1, 0.01, 0.0])
    assert c["teacher_level_at"] == 10 and c["runs_reaching_teacher_level"] == 1.0
    assert c["median_first_reach"] == 15.0


def test_eq15_ratio_divides_the_critiques_by_the_extra_pairs_needed_for_one_score():
    feedback = curve_summary(_rows("f", [[0.0, 0.3, 0.6]]), "f", "P")
    pairs = curve_summary(_rows("d", [[0.0, 0.9, 1.0]], extra=True), "d", "P")
    (r,) = crossing_ratio(feedback, pairs, [0.6])
    assert r["critiques"] == pytest.approx(20.0)
    assert r["extra_pairs"] == pytest.approx(10 * 0.6 / 0.9)
    assert r["ratio"] == pytest.approx(3.0)


def test_below_everywhere_lists_the_budgets_where_a_curve_is_not_below():
    low = curve_summary(_rows("a", [[0.5, 0.2, 0.9]]), "a", "P")
    high = curve_summary(_rows("b", [[0.1, 0.3, 0.9]]), "b", "P")
    assert below_everywhere(low, high) == [20]        # budget 0 is stage 1, not compared
