"""The paper's figures (§5.1, Figs. 3–9): mean line, shaded ±1 std band, teacher and random levels.

Figures are written as PNG and PDF. The left axis is the normalised score
(teacher policy = 1, uniform-random policy = 0, ALGORITHM.md §8); the right
axis shows the same scale as the raw expected value the paper plots.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FEEDBACK_AXIS = "number of feedbacks"
PAIRS_AXIS = "number of feedbacks (IRLDC, baselines) / extra optimal demonstration pairs (MLIRL)"
SCORE_AXIS = "normalised expected value"


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _levels(ax, baselines):
    ax.axhline(1.0, color="black", ls="--", lw=1.2, label="teacher policy")
    ax.axhline(0.0, color="grey", ls=":", lw=1.2, label="random policy")
    if baselines:
        t, r = baselines["teacher"], baselines["random"]
        sec = ax.secondary_yaxis("right", functions=(lambda n: r + n * (t - r), lambda v: (v - r) / (t - r)))
        sec.set_ylabel("expected value (raw score)")


def save(fig, stem):
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=130)
    fig.savefig(paths[1])
    _pyplot().close(fig)
    return paths


def curves_figure(stem, curves, *, title, xlabel=FEEDBACK_AXIS, baselines=None, labels=None, colors=None,
                  ylim=(-0.35, 1.1)):
    """Learning curves: one mean line with a ±1 std band per curve summary."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    cmap = plt.get_cmap("tab10")
    for i, c in enumerate(curves):
        x, mean, std = np.asarray(c["budgets"]), np.asarray(c["mean"]), np.asarray(c["std"])
        color = colors[i] if colors else cmap(i % 10)
        label = labels[i] if labels else c["method"]
        ax.plot(x, mean, color=color, lw=1.8, label=label)
        ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.13, lw=0)
    _levels(ax, baselines)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(SCORE_AXIS)
    ax.set_title(title, fontsize=10)
    ax.set_ylim(*ylim)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7.5, ncol=2 if len(curves) > 5 else 1)
    fig.tight_layout()
    return save(fig, stem)


def stage1_figure(stem, table, *, baselines=None):
    """Fig. 3: stage-1 (MLIRL) score (a) against optimality per size, (b) against size at 100 %."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.0, 4.2))
    sizes = sorted({p["steps"] for p in table if p["optimality"] < 1.0})
    cmap = plt.get_cmap("viridis")
    for i, n in enumerate(sizes):
        pts = sorted((p for p in table if p["steps"] == n), key=lambda p: p["optimality"])
        o = np.array([p["optimality"] for p in pts]) * 100
        m, s = np.array([p["mean"] for p in pts]), np.array([p["std"] for p in pts])
        color = cmap(i / max(len(sizes) - 1, 1))
        a.plot(o, m, "o-", color=color, ms=3.5, label=f"{n} steps")
        a.fill_between(o, m - s, m + s, color=color, alpha=0.12, lw=0)
    a.set_xlabel("optimality degree of the demonstrations (%)")
    a.set_title("(a) stage 1 against optimality", fontsize=10)
    pts = sorted((p for p in table if p["optimality"] == 1.0), key=lambda p: p["steps"])
    n = np.array([p["steps"] for p in pts])
    m, s = np.array([p["mean"] for p in pts]), np.array([p["std"] for p in pts])
    b.plot(n, m, "o-", color="tab:blue", ms=3.5, label="optimal demonstrations")
    b.fill_between(n, m - s, m + s, color="tab:blue", alpha=0.13, lw=0)
    b.set_xlabel("demonstration size (state-action steps)")
    b.set_title("(b) stage 1 against size (100 % optimal)", fontsize=10)
    for ax in (a, b):
        _levels(ax, baselines)
        ax.set_ylabel(SCORE_AXIS)
        ax.set_ylim(-0.6, 1.1)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7.5)
    fig.tight_layout()
    return save(fig, stem)


def needed_figure(stem, steps, needed, *, title):
    """Fig. 6a: critiques IRLDC needs to reach teacher level against the demonstration size."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    steps, needed = np.asarray(steps, dtype=float), np.asarray(needed, dtype=float)
    ax.plot(steps, needed, "o-", color="tab:blue")
    ax.set_xlabel("optimal demonstration steps")
    ax.set_ylabel("feedbacks to reach teacher level (mean ≥ 0.98)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, stem)
