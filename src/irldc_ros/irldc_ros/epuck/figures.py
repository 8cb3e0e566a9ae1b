"""Pictures of an arena session: the learned reward over the arena, and a camera frame with the tracked pose.

Plain Python (matplotlib with the Agg backend, OpenCV); no rclpy, so a
notebook or a test draws the same pictures from saved θ and frames.

- :func:`reward_figure`: each cell coloured by its learned reward ``θ·φ``
  (the arena's layout, first row of the printed map at the top, as in the
  domain file), its feature and value written in it, and an arrow to the cell
  the greedy policy of ``θ`` drives the robot to from there (§8's greedy
  policy, :func:`irldc_core.evaluation.greedy_policy`, followed through its
  rotations on the nominal motion until it moves or stays); a dot where it
  stays.
- :func:`camera_figure`: an ``overhead_camera/image_raw`` frame with the arena
  outline and the ``epuck/pose`` of that frame drawn on it
  (:func:`irldc_ros.epuck.tracking.draw_pose`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from irldc_core.domains.arena import N_HEADINGS, ArenaWorld, encode_state
from irldc_core.evaluation import greedy_policy

from . import tracking
from .layout import arena_layout
from .robot import MARKER_HEIGHT


def greedy_moves(world: ArenaWorld, policy):
    """``(rows, cols)`` of the cell index the greedy ``policy (n,)`` leads to from each cell
    (:meth:`irldc_core.domains.arena.ArenaWorld.greedy_moves`)."""
    return world.greedy_moves(policy)


def reward_figure(path, world: ArenaWorld, theta, *, mdp=None, title=None):
    """Write a PNG of ``θ·φ`` per cell with the greedy policy's moves; returns ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    theta = np.asarray(theta, dtype=float)
    mdp = world.mdp if mdp is None else mdp
    per_cell = theta[world.cell_feature[::N_HEADINGS]].reshape(world.rows, world.cols)
    dest = greedy_moves(world, greedy_policy(mdp, theta))
    goal = world.is_goal[::N_HEADINGS].reshape(world.rows, world.cols)

    fig, ax = plt.subplots(figsize=(5.6, 5.2), dpi=120)
    span = float(np.abs(per_cell).max()) or 1.0
    # Row 0 is at the bottom of the arena (y up): origin="lower" draws it there.
    image = ax.imshow(per_cell, origin="lower", cmap="RdYlGn", vmin=-span, vmax=span,
                      extent=(0, world.cols, 0, world.rows))
    for row in range(world.rows):
        for col in range(world.cols):
            feature = world.feature_of(encode_state(row, col, 0, world.cols))
            ax.text(col + 0.5, row + 0.8, feature, ha="center", va="center", fontsize=7, color="0.15")
            ax.text(col + 0.5, row + 0.2, f"{per_cell[row, col]:.2f}", ha="center", va="center", fontsize=7,
                    color="0.15")
            if goal[row, col]:
                continue
            d_row, d_col = divmod(int(dest[row, col]), world.cols)
            if (d_row, d_col) == (row, col):
                ax.plot(col + 0.5, row + 0.5, "o", color="k", ms=4)
            else:
                ax.annotate("", xy=(col + 0.5 + 0.4 * (d_col - col), row + 0.5 + 0.4 * (d_row - row)),
                            xytext=(col + 0.5 - 0.15 * (d_col - col), row + 0.5 - 0.15 * (d_row - row)),
                            arrowprops=dict(arrowstyle="-|>", color="k", lw=1.4))
    ax.set_xticks(np.arange(world.cols + 1))
    ax.set_yticks(np.arange(world.rows + 1))
    ax.grid(color="k", lw=0.5, alpha=0.4)
    ax.set_xlabel("col  (x, cells of %.2f m)" % world.cell_size)
    ax.set_ylabel("row  (y)")
    fig.colorbar(image, ax=ax, shrink=0.8, label="learned reward  θ·φ")
    names = ", ".join(f"{f} {t:+.2f}" for f, t in zip(world.feature_names, theta))
    ax.set_title(title or f"{world.name}: learned reward and greedy moves\nθ = {names}", fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def camera_figure(path, rgb, K, world: ArenaWorld, pose, *, marker_height=MARKER_HEIGHT, D=None):
    """Write a PNG of the camera frame ``rgb (h, w, 3)`` with ``pose (x, y, yaw)`` drawn; returns ``path``.

    The calibration comes from the frame itself (the arena's black frame) and
    ``K`` (and the lens's ``D``, if any), as in the tracker node.
    """
    import cv2

    calibration = tracking.calibrate(rgb, np.asarray(K, dtype=float).reshape(3, 3), (world.width, world.height),
                                     D, arena_layout(world.spec))
    out = tracking.draw_pose(rgb, calibration, pose, marker_height)
    if pose is not None:
        text = f"{world.describe(world.pose_to_state(*pose))}  ({pose[0]:.3f}, {pose[1]:.3f}) m"
        (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        cv2.rectangle(out, (4, 4), (12 + w, 14 + h), (0, 0, 0), -1)
        cv2.putText(out, text, (8, 10 + h), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(out, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: could not write the image")
    return path
