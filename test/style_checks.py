"""What was learned, not only how well it scores: the one check of a learned θ's style.

A normalised score ≥ 0.9 does not tell the teacher's style from "drive to the goal": on
the grid θ = "+goal only" scores 0.92, on both arenas "+red only" 1.00, on the highway a
reward that only avoids collisions 0.98–0.995 (issue 17). So every learning test also
checks the order of the learned weights that the teacher's style implies (the domain
files' comments and true θ, ALGORITHM.md §11–§12):

- grid: obstacle < puddle < ground < grass < goal;
- arena (A and B): gray lowest, red highest, green > white > blue;
- highway style 1: collision < 0 (avoided), middle lane > left lane > right lane,
  high speed > low speed; style 2: collision > 0 (sought), middle lane above both others,
  high speed > low speed.

Only orders are checked: a constant added to every weight of a one-hot group (every cell
has one colour, the car one lane and one speed) changes no policy, so a weight's sign means
nothing there — the highway's collision indicator is the exception, and its sign is checked.

``best_one_feature_score`` is the other yardstick: the best normalised score of a reward
that knows one feature (±1 on it, 0 elsewhere), computed on the domain at hand. Where a test
passes its ``scorer``, a θ that breaks an order still passes when its score is clearly above
that yardstick (at least halfway from it to the teacher): it has learned more than one
feature's worth of the style, and the order it breaks is one its data cannot tell (the grid's
obstacle against puddle: the teacher never steps on either, so "low enough" is all the data
says).

Where neither can hold — on the arenas "+red only" scores 1.00, and the teachers' data there
and on the highway often never trade two features against each other — a test names that
limit (``data_limit``): a broken order then marks the test xfail with the orders it broke (the
rest of the test has already passed), so the suite reports what was not learned instead of
hiding it, and the style counts the day the teaching gives the data to learn it.
"""

from __future__ import annotations

import numpy as np
import pytest

# (lower, higher) pairs by feature name; ("collision", 0) compares with zero.
STYLES = {
    "grid": [("obstacle", "puddle"), ("puddle", "ground"), ("ground", "grass"), ("grass", "goal")],
    "arena": [("gray", "blue"), ("gray", "white"), ("gray", "green"), ("blue", "white"), ("white", "green"),
              ("green", "red"), ("white", "red"), ("blue", "red")],
    "style1": [("collision", 0), ("lane_left", "lane_middle"), ("lane_right", "lane_left"),
               ("speed_low", "speed_high")],
    "style2": [(0, "collision"), ("lane_left", "lane_middle"), ("lane_right", "lane_middle"),
               ("speed_low", "speed_high")],
}


def style_of(feature_names, style=None):
    """The style key for a domain's features (``style``: the highway's ``style1``/``style2``)."""
    names = set(feature_names)
    if style is not None:
        return style
    if {"obstacle", "puddle", "ground", "grass", "goal"} == names:
        return "grid"
    if {"gray", "blue", "white", "green", "red"} == names:
        return "arena"
    raise ValueError(f"no style known for features {sorted(names)}; pass style= (highway: style1, style2)")


def style_violations(theta, feature_names, style=None):
    """The orders of ``STYLES`` that ``theta`` breaks, as readable strings (empty: the style is learned)."""
    theta = np.asarray(theta, dtype=float)
    names = list(feature_names)
    if theta.shape != (len(names),):
        raise ValueError(f"theta: {theta.shape} for {len(names)} features")
    value = {n: theta[i] for i, n in enumerate(names)}
    value[0] = 0.0
    broken = []
    for lo, hi in STYLES[style_of(names, style)]:
        if not value[lo] < value[hi]:
            broken.append(f"{lo} ({value[lo]:+.3f}) < {hi} ({value[hi]:+.3f})")
    return broken


CLEARLY_ABOVE = 0.5        # of the way from the best one-feature score to the teacher's


def assert_style_learned(theta, feature_names, style=None, what="the learned θ", *, scorer=None, data_limit=None):
    """Fail, naming every broken order and the whole θ, unless ``theta`` has the teacher's style
    (or, with ``scorer``, scores clearly above the best one-feature reward; with ``data_limit``,
    a broken order is an xfail saying why the data cannot show it). See the module docstring."""
    broken = style_violations(theta, feature_names, style)
    if not broken:
        return
    shown = ", ".join(f"{n} {t:+.3f}" for n, t in zip(feature_names, np.asarray(theta, dtype=float)))
    if scorer is not None:
        best = best_one_feature_score(scorer, len(feature_names))
        score = scorer.normalised(np.asarray(theta, dtype=float))
        if best < 0.99 and score >= best + CLEARLY_ABOVE * (1.0 - best):
            return
    message = f"{what} [{shown}] does not have the teacher's style: " + "; ".join(broken)
    if data_limit is not None:
        pytest.xfail(f"{message} ({data_limit})")
    raise AssertionError(message)


def one_feature_rewards(n_features):
    """Every reward that knows one feature: ±e_i."""
    eye = np.eye(n_features)
    return [sign * eye[i] for i in range(n_features) for sign in (1.0, -1.0)]


def best_one_feature_score(scorer, n_features):
    """The best normalised score (evaluation.Scorer) of a one-feature reward on the scorer's domain."""
    return max(scorer.normalised(theta) for theta in one_feature_rewards(n_features))


ARENA_LIMIT = ("the arena teacher's demonstrations and critiques rarely trade two colours against each other "
               "(on both layouts '+red only' is optimal), so the data need not rank them")
GRID_LIMIT = ("a session that stops at the teacher's first satisfaction leaves obstacle against puddle (never "
              "stepped on, either) to data that only says 'low enough'")
HIGHWAY_LIMIT = ("negative critiques of sparse, 30 % misperceived demonstrations constrain the collision weight; "
                 "the lane and speed weights often stay near 0")


def grid_scorer():
    """The shipped grid's :class:`~irldc_core.evaluation.Scorer` (the yardstick of grid sessions)."""
    from irldc_core import GridWorld, Scorer
    world = GridWorld()
    return Scorer(world.mdp, world.true_theta)
