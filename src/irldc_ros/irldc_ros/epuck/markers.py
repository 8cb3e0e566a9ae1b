"""The e-puck's two top-plate markers in a frame, checked against what they must look like.

Colour by hue and saturation (HSV), not by fixed RGB bounds, so a brighter or dimmer light
(×0.5–1.5) or a colour cast moves no floor colour into a marker's range: the yellow disc is
hue 18–42 (OpenCV's 0–180) and saturation ≥ 140, which also leaves out a hand's skin (hue
5–20, saturation 40–150); the magenta disc hue 128–172, leaving out the floor's blue (≈ 114)
and red (≈ 0). Then the blobs must be the markers: each one's area within a range of what a
disc of its radius covers there (from the calibration's scale at that point), and the two
centroids the front marker's offset apart (±35 %) in frame ``arena``. A frame where no pair
passes is a miss (None), never a guess: a hand over half a disc, a blob of the wrong size or
a pair the wrong distance apart is reported lost, not as a pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .robot import CENTRE_MARKER_RADIUS, FRONT_MARKER_OFFSET, FRONT_MARKER_RADIUS


@dataclass(frozen=True)
class MarkerColours:
    """HSV ranges of the two markers (OpenCV: hue 0–180, saturation and value 0–255) and the blob checks."""
    yellow_lo: tuple = (18, 140, 50)
    yellow_hi: tuple = (42, 255, 255)
    magenta_lo: tuple = (128, 90, 40)
    magenta_hi: tuple = (172, 255, 255)
    min_area: int = 6               # pixels; smaller blobs are noise
    area_range: tuple = (0.45, 1.8)  # a blob's area over a whole disc's, at that point of the image
    offset_tolerance: float = 0.35   # relative, on the distance between the two centroids
    search: int = 60                 # px around the centre marker searched for the front one


def _blobs(mask, min_area, offset=(0, 0)):
    """``[(area, centroid_uv)]`` of the mask's blobs, in the frame's pixels."""
    u0, v0, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return []
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask[v0:v0 + h, u0:u0 + w], connectivity=8)
    shift = np.array([u0 + offset[0], v0 + offset[1]], np.float64)
    return [(int(stats[i, cv2.CC_STAT_AREA]), centroids[i] + shift) for i in range(1, n)
            if stats[i, cv2.CC_STAT_AREA] >= min_area]


def _disc_area(calibration, uv, radius, height):
    """Pixels a disc of ``radius`` at ``height`` covers around image point ``uv`` (the local scale²)."""
    centre = calibration.to_arena([uv], height)[0]
    ring = centre + radius * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    p = calibration.to_image(ring, height)
    (a, b), (c, d) = p[0] - p[2], p[1] - p[3]
    return 0.5 * abs(a * d - b * c) * math.pi / 2.0            # the rhombus' area × π/2


def find_markers(rgb, calibration=None, height=0.0, *, colours=MarkerColours()):
    """Image centroids ``(centre_uv, front_uv)`` of the yellow and magenta markers, or None.

    With ``calibration`` each blob's size and the pair's distance are checked (module text); without
    it the largest yellow blob and the magenta blob nearest it are taken.
    """
    c = colours
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    yellows = _blobs(cv2.inRange(hsv, c.yellow_lo, c.yellow_hi), c.min_area)
    yellows.sort(key=lambda b: -b[0])
    h, w = hsv.shape[:2]
    for area, centre in yellows[:4]:
        if calibration is not None:
            expected = _disc_area(calibration, centre, CENTRE_MARKER_RADIUS, height)
            if not c.area_range[0] <= area / expected <= c.area_range[1]:
                continue
        u0, v0 = max(0, int(centre[0]) - c.search), max(0, int(centre[1]) - c.search)
        u1, v1 = min(w, int(centre[0]) + c.search), min(h, int(centre[1]) + c.search)
        magenta = cv2.inRange(np.ascontiguousarray(hsv[v0:v1, u0:u1]), c.magenta_lo, c.magenta_hi)
        fronts = _blobs(magenta, max(3, c.min_area // 2), (u0, v0))
        fronts.sort(key=lambda b: np.hypot(*(b[1] - centre)))
        for f_area, front in fronts[:3]:
            if calibration is not None and not _plausible(calibration, height, centre, front, f_area, c):
                continue
            return centre, front
    return None


def _plausible(calibration, height, centre, front, front_area, c):
    expected = _disc_area(calibration, front, FRONT_MARKER_RADIUS, height)
    if not c.area_range[0] * 0.7 <= front_area / expected <= c.area_range[1]:
        return False
    a, b = calibration.to_arena([centre, front], height)
    return abs(np.hypot(*(b - a)) / FRONT_MARKER_OFFSET - 1.0) <= c.offset_tolerance
