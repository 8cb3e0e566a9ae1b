"""The overhead-camera tracker: the e-puck's pose in frame ``arena`` from pixels (OpenCV only).

Plain Python (no rclpy), so tests and ``benchmarks/bench_tracker.py`` run it
on rendered frames.

Calibration (:func:`calibrate`), from what the image and ``camera_info`` give
and never from the simulator: the arena sits inside a black frame; the inner
edge of that frame is the arena's outline. Each side's edge pixels are fitted
with a line (moved half a pixel onto the true edge, which lies between the
last frame pixel and the first floor pixel) and the four intersections are
the arena's corners, matched to frame ``arena`` by the camera's mounting (the
image's up is +y). The corners give the floor homography ``H = K [r1 r2 t]``;
with the intrinsics ``K`` from ``camera_info`` it splits into the camera's
pose, and the plane at the markers' height ``h`` maps by
``H_h = K [r1 r2 (h·r3 + t)]``: without that parallax correction a marker
51 mm up, seen from 1 m, would read 2.5 mm off per 50 mm from the image
centre.

Detection (:func:`find_markers`): the top plate carries a yellow disc over
the point midway between the wheels and a smaller magenta disc ahead of it
(``urdf/epuck.urdf``); neither colour is on the floor. The pose is the yellow
centroid, the heading the direction from it to the magenta centroid, both
mapped through ``H_h``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional

import cv2
import numpy as np


class TrackingError(RuntimeError):
    """The image does not show what the tracker needs (the arena frame or the robot)."""


class Pose2D(NamedTuple):
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Calibration:
    """The floor homography and the camera pose it implies."""
    K: np.ndarray                   # (3, 3) intrinsics
    H_floor: np.ndarray             # (3, 3) arena (x, y, 1) -> image (u, v, 1)
    R: np.ndarray                   # (3, 3) arena -> camera rotation
    t: np.ndarray                   # (3,) arena origin in the camera frame, m
    corners: np.ndarray             # (4, 2) image corners: (0,0), (W,0), (W,H), (0,H) of the arena

    def plane_homography(self, height):
        """Arena ``(x, y, 1)`` at ``height`` above the floor → image ``(u, v, 1)``."""
        return self.K @ np.column_stack([self.R[:, 0], self.R[:, 1], height * self.R[:, 2] + self.t])

    @property
    def camera_height(self):
        """The camera's height above the floor (m), from the decomposition."""
        return float(-(self.R.T @ self.t)[2])

    def to_arena(self, uv, height=0.0):
        """Image points ``(N, 2)`` → arena points ``(N, 2)`` on the plane at ``height``."""
        pts = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, np.linalg.inv(self.plane_homography(height))).reshape(-1, 2)

    def to_image(self, xy, height=0.0):
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, self.plane_homography(height)).reshape(-1, 2)


@dataclass(frozen=True)
class MarkerColours:
    """Colour rules for the two markers (rgb8), chosen so no floor colour passes either."""
    dark_max: int = 60              # black frame: every channel below this
    yellow_min_rg: tuple = (100, 60)
    yellow_max_b: int = 60
    magenta_min_rb: tuple = (100, 100)
    magenta_max_g: int = 60
    min_area: int = 12              # pixels; smaller blobs are noise


def calibrate(rgb, K, arena_size, *, colours=MarkerColours()) -> Calibration:
    """The :class:`Calibration` of one frame; :class:`TrackingError` if the arena frame is not seen.

    ``rgb``: ``(h, w, 3)`` uint8; ``K``: ``(3, 3)`` from ``camera_info``;
    ``arena_size``: ``(width, height)`` in metres (``cols·cell``, ``rows·cell``).
    """
    dark = cv2.inRange(rgb, (0, 0, 0), (colours.dark_max - 1,) * 3)
    contours, hierarchy = cv2.findContours(dark, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hierarchy is None:
        raise TrackingError("no dark frame around the arena in the image")
    holes = [c for c, h in zip(contours, hierarchy[0]) if h[3] >= 0]
    if not holes:
        raise TrackingError("the dark frame around the arena is not closed in the image")
    hole = max(holes, key=cv2.contourArea)
    if cv2.contourArea(hole) < 0.05 * rgb.shape[0] * rgb.shape[1]:
        raise TrackingError("the arena covers less than 5 % of the image")
    approx = cv2.approxPolyDP(hole, 0.02 * cv2.arcLength(hole, True), True).reshape(-1, 2)
    if len(approx) != 4:
        raise TrackingError(f"the arena's outline has {len(approx)} corners, not 4")
    corners = _refine_corners(hole.reshape(-1, 2).astype(np.float64), approx.astype(np.float64))
    corners = _order_corners(corners)
    w, h = arena_size
    arena = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    H = cv2.getPerspectiveTransform(arena.astype(np.float32), corners.astype(np.float32)).astype(np.float64)
    R, t = _decompose(np.asarray(K, dtype=np.float64), H)
    return Calibration(np.asarray(K, dtype=np.float64), H, R, t, corners)


def _refine_corners(points, approx):
    """Intersect lines fitted to each side's edge pixels, moved half a pixel into the hole."""
    centre = approx.mean(axis=0)
    lines = []
    for i in range(4):
        a, b = approx[i], approx[(i + 1) % 4]
        ab = b - a
        length = np.linalg.norm(ab)
        s = (points - a) @ ab / length ** 2
        rel = points - a
        dist = np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / length
        side = points[(s > 0.1) & (s < 0.9) & (dist < 3.0)]
        if len(side) < 10:
            raise TrackingError("an arena side is too short to fit")
        vx, vy, x0, y0 = cv2.fitLine(side.astype(np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
        normal = np.array([-vy, vx])
        offset = normal @ np.array([x0, y0])
        if normal @ centre < offset:             # normal points into the hole
            normal, offset = -normal, -offset
        lines.append((normal, offset + 0.5))
    corners = []
    for i in range(4):
        (n1, c1), (n2, c2) = lines[i - 1], lines[i]
        corners.append(np.linalg.solve(np.array([n1, n2]), np.array([c1, c2])))
    return np.array(corners)


def _order_corners(corners):
    """Arena (0,0), (W,0), (W,H), (0,H): image bottom-left, bottom-right, top-right, top-left."""
    u, v = corners[:, 0], corners[:, 1]
    return corners[[np.argmin(u - v), np.argmax(u + v), np.argmax(u - v), np.argmin(u + v)]]


def _decompose(K, H):
    """``H = λ K [r1 r2 t]`` → ``R, t`` (Zhang's planar pose), ``R`` re-orthonormalised."""
    M = np.linalg.solve(K, H)
    lam = 2.0 / (np.linalg.norm(M[:, 0]) + np.linalg.norm(M[:, 1]))
    if M[2, 2] < 0:                              # the arena is in front of the camera
        lam = -lam
    r1, r2, t = lam * M[:, 0], lam * M[:, 1], lam * M[:, 2]
    U, _, Vt = np.linalg.svd(np.column_stack([r1, r2, np.cross(r1, r2)]))
    R = U @ Vt
    return R, t


def _blob_centroid(mask, min_area, near=None):
    """Sub-pixel centroid of the largest blob (or the blob nearest ``near``), or None."""
    # Label only the box around the lit pixels: a tenth of the cost of labelling the frame.
    u0, v0, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return None
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask[v0:v0 + h, u0:u0 + w], connectivity=8)
    centroids = centroids + (u0, v0)
    best, best_key = None, None
    for i in range(1, n):
        area = stats[i, cv2.CC_STAT_AREA]
        if area < min_area:
            continue
        key = -area if near is None else np.hypot(*(centroids[i] - near))
        if best_key is None or key < best_key:
            best, best_key = i, key
    return None if best is None else centroids[best]


def find_markers(rgb, *, colours=MarkerColours()):
    """Image centroids ``(centre_uv, front_uv)`` of the yellow and magenta markers, or None."""
    c = colours
    yellow = cv2.inRange(rgb, (c.yellow_min_rg[0] + 1, c.yellow_min_rg[1] + 1, 0), (255, 255, c.yellow_max_b - 1))
    centre = _blob_centroid(yellow, c.min_area)
    if centre is None:
        return None
    # Only look for the front marker near the centre marker: a few dozen pixels, not the frame.
    h, w = yellow.shape
    half = 60
    u0, v0 = max(0, int(centre[0]) - half), max(0, int(centre[1]) - half)
    u1, v1 = min(w, int(centre[0]) + half), min(h, int(centre[1]) + half)
    magenta = cv2.inRange(np.ascontiguousarray(rgb[v0:v1, u0:u1]),
                          (c.magenta_min_rb[0] + 1, 0, c.magenta_min_rb[1] + 1), (255, c.magenta_max_g - 1, 255))
    front = _blob_centroid(magenta, max(3, c.min_area // 4),
                           near=np.array([centre[0] - u0, centre[1] - v0]))
    if front is None:
        return None
    return centre, front + (u0, v0)


def estimate_pose(rgb, calibration: Calibration, marker_height, *, colours=MarkerColours()) -> Optional[Pose2D]:
    """The robot's pose in frame ``arena``, or None when the markers are not both seen."""
    found = find_markers(rgb, colours=colours)
    if found is None:
        return None
    centre, front = calibration.to_arena(np.array(found), marker_height)
    d = front - centre
    return Pose2D(float(centre[0]), float(centre[1]), math.atan2(d[1], d[0]))


def draw_pose(rgb, calibration: Calibration, pose, marker_height, *, colour=(255, 120, 0)):
    """A copy of ``rgb`` with the arena outline and the tracked pose (arrow) drawn on it."""
    out = np.ascontiguousarray(rgb).copy()
    cv2.polylines(out, [np.round(calibration.corners).astype(np.int32)], True, (0, 200, 255), 1, cv2.LINE_AA)
    if pose is not None:
        x, y, yaw = pose
        tip = (x + 0.05 * math.cos(yaw), y + 0.05 * math.sin(yaw))
        (u0, v0), (u1, v1) = calibration.to_image([(x, y), tip], marker_height)
        cv2.arrowedLine(out, (int(round(u0)), int(round(v0))), (int(round(u1)), int(round(v1))), colour, 2,
                        cv2.LINE_AA, tipLength=0.3)
    return out
