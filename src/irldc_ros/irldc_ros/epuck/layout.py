"""Which way round the arena lies in the image, from its cells: the floor's layout read against the domain's.

The frame alone gives four corners but not which is the arena's ``(0, 0)``: a square arena looks
the same from a camera turned by 90°, and the default (the image's up is +y) is only a mounting
rule. The cells settle it without knowing their colours' RGB under this light: for each of the
four ways round, the cells are grouped by the feature the domain gives them and the spread of
the colours within the groups measured; the right way round is the one whose groups are
uniform (every white cell looks like every other white cell, under any light or cast). A
floor whose best grouping leaves most of the colour variation inside the groups is not this
domain's arena (another arena, or not an arena): :class:`~.tracking.TrackingError` says so.
"""

from __future__ import annotations

import cv2
import numpy as np

MIN_EXPLAINED = 0.75        # the share of the cells' colour variance the right grouping must explain
MARGIN = 1.5                # the right way round: this much less spread within its groups than the next best


def arena_layout(spec):
    """A domain spec's cells as rows × cols of feature names (row 0 at ``y = 0``), as :func:`best_turn` reads them."""
    return [[spec.cell(r, c) for c in range(spec.cols)] for r in range(spec.rows)]


def cell_colours(rgb, to_image, rows, cols, cell):
    """``(rows, cols, 3)`` mean colour of a patch a third of a cell across at each cell's centre.

    ``to_image``: arena points ``(N, 2)`` on the floor → image points (a calibration's ``to_image``)."""
    out = np.zeros((rows, cols, 3))
    h, w = rgb.shape[:2]
    offsets = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]) * cell / 6.0
    for r in range(rows):
        for c in range(cols):
            centre = np.array([(c + 0.5) * cell, (r + 0.5) * cell])
            uv = np.round(to_image(centre + offsets)).astype(int)
            uv[:, 0], uv[:, 1] = np.clip(uv[:, 0], 0, w - 1), np.clip(uv[:, 1], 0, h - 1)
            out[r, c] = rgb[uv[:, 1], uv[:, 0]].mean(axis=0)
    return out


def spread(colours, labels):
    """Within-group sum of squares of ``colours (n, 3)`` grouped by ``labels (n,)``."""
    total = 0.0
    for label in set(labels):
        group = colours[labels == label]
        total += float(((group - group.mean(axis=0)) ** 2).sum())
    return total


def best_turn(rgb, corners, make_calibration, layout, cell):
    """The number of quarter turns ``k`` of ``corners`` that lays the domain's ``layout`` (rows × cols of
    feature names) onto the floor, and the calibration it gives; TrackingError if none fits."""
    from .tracking import TrackingError
    rows, cols = len(layout), len(layout[0])
    labels = np.array([name for row in layout for name in row])
    results = []
    for k in range(4):
        if rows != cols and k % 2:
            continue                              # a rectangle turned a quarter does not fit its frame
        cal = make_calibration(np.roll(corners, -k, axis=0))
        colours = cell_colours(rgb, cal.to_image, rows, cols, cell).reshape(-1, 3)
        results.append((spread(colours, labels), k, cal, colours))
    results.sort(key=lambda r: r[0])
    (best, k, cal, colours), runner_up = results[0], (results[1][0] if len(results) > 1 else np.inf)
    total = float(((colours - colours.mean(axis=0)) ** 2).sum())
    if len(set(labels)) > 1 and total > 0 and best > (1.0 - MIN_EXPLAINED) * total:
        raise TrackingError(f"the floor's cells do not show this domain's layout (its colours explain "
                            f"{100 * (1 - best / total):.0f} % of the cells' variation, {100 * MIN_EXPLAINED:.0f} % "
                            "needed): another arena, or not an arena?")
    if not best * MARGIN <= runner_up:
        return 0, results[[r[1] for r in results].index(0)][2]     # a symmetric layout: the mounting rule
    return k, cal


def smooth(rgb):
    """The frame a little blurred, so a cell's mean is not one noisy pixel's."""
    return cv2.blur(rgb, (5, 5)).astype(np.float64)
