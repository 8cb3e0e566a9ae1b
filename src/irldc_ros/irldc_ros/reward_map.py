"""``irldc/reward_map``: the estimated reward per cell as RViz markers.

One ``CUBE_LIST`` (a tile per cell, coloured from blue = lowest to red =
highest estimated reward, ``R_θ(s) = θ·φ(s)`` averaged over actions and
headings) and one text label per cell with the value. Cell ``(row, col)`` is
centred at ``((col + ½)·cell, (row + ½)·cell)`` in ``frame_id``, the arena
frame of ARCHITECTURE.md.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray


def cell_rewards(world, theta):
    """``(rows, cols)`` mean ``R_θ`` per cell."""
    R = world.mdp.reward(np.asarray(theta, dtype=float))          # (n, k)
    per_state = R.mean(axis=1)
    cells = world.rows * world.cols
    return per_state.reshape(cells, -1).mean(axis=1).reshape(world.rows, world.cols)


def _colour(x):
    """Blue (0) → white (½) → red (1)."""
    if x < 0.5:
        t = x / 0.5
        return ColorRGBA(r=t, g=t, b=1.0, a=0.9)
    t = (1.0 - x) / 0.5
    return ColorRGBA(r=1.0, g=t, b=t, a=0.9)


def reward_map(world, theta, *, frame_id="arena", cell=1.0, stamp=None) -> MarkerArray:
    values = cell_rewards(world, theta)
    lo, hi = float(values.min()), float(values.max())
    span = hi - lo if hi > lo else 1.0
    tiles = Marker(type=Marker.CUBE_LIST, action=Marker.ADD, ns="reward", id=0)
    tiles.header.frame_id = frame_id
    if stamp is not None:
        tiles.header.stamp = stamp
    tiles.pose.orientation.w = 1.0
    tiles.scale.x = tiles.scale.y = 0.95 * cell
    tiles.scale.z = 0.01 * cell
    out = MarkerArray()
    out.markers.append(tiles)
    for r in range(world.rows):
        for c in range(world.cols):
            x, y = (c + 0.5) * cell, (r + 0.5) * cell
            tiles.points.append(Point(x=x, y=y, z=0.0))
            tiles.colors.append(_colour((values[r, c] - lo) / span))
            label = Marker(type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, ns="reward_value",
                           id=r * world.cols + c, text=f"{values[r, c]:.1f}")
            label.header = tiles.header
            label.pose.position = Point(x=x, y=y, z=0.05 * cell)
            label.pose.orientation.w = 1.0
            label.scale.z = 0.3 * cell
            label.color = ColorRGBA(r=0.0, g=0.0, b=0.0, a=1.0)
            out.markers.append(label)
    return out
