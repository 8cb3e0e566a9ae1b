"""The overhead-camera tracker: the e-puck's pose in frame ``arena`` from pixels (OpenCV only).

Plain Python (no rclpy), so tests and ``benchmarks/bench_tracker*.py`` run it
on rendered frames.

Calibration (:func:`calibrate`), from what the image and ``camera_info`` give
and never from the simulator. The lens first: with ``camera_info``'s plumb-bob
``D`` the frame is undistorted (``cv2.undistort``) so the arena's sides are
straight. The arena sits inside a black frame; the inner edge of that frame is
the arena's outline. The frame is found on the brightest channel of each pixel
(``max(r, g, b)``: every floor colour is bright in one of them) below a
threshold set from the image itself — 30 % of the way from its dark level to
its floor's level — so a dimmer or brighter light moves the threshold with it;
a median filter takes out sensor noise. Each side of the outline is then
located to a fraction of a pixel on intensity profiles across it: the point
where each profile crosses halfway between the frame's level and the floor's
next to it (which a symmetric blur does not move), robustly fitted with a line;
the four intersections are the arena's corners, matched to frame ``arena`` by
the camera's mounting (the image's up is +y). The corners give the floor
homography ``H = K [r1 r2 t]``; with the intrinsics ``K`` it splits into the
camera's pose, and the plane at the markers' height ``h`` maps by
``H_h = K [r1 r2 (h·r3 + t)]``: without that parallax correction a marker 51 mm
up, seen from 1 m, would read 2.5 mm off per 50 mm from the image centre. A
tilted camera is the same homography: nothing assumes the camera looks straight
down.

Detection (:mod:`.markers`): a yellow disc over the point midway between the
wheels and a smaller magenta disc ahead of it, found by hue, checked for size and
spacing; the pose is the yellow centroid, the heading the direction from it to
the magenta centroid, both undistorted and mapped through ``H_h``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple, Optional

import cv2
import numpy as np

from .layout import best_turn, smooth
from .markers import MarkerColours, find_markers

__all__ = ["Calibration", "MarkerColours", "Pose2D", "TrackingError", "calibrate", "draw_pose", "estimate_pose",
           "find_markers"]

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
    corners: np.ndarray             # (4, 2) undistorted image corners: (0,0), (W,0), (W,H), (0,H) of the arena
    D: Optional[np.ndarray] = None  # plumb-bob distortion of the image, None: none
    probes: Optional[np.ndarray] = None   # (N, 2) int pixels across the frame's inner edge, as the camera shows them
    probe_dark: Optional[np.ndarray] = None   # (N,) bool: that probe lies on the frame (else on the floor)
    threshold: float = 0.0          # the frame's threshold on max(r, g, b)

    def plane_homography(self, height):
        """Arena ``(x, y, 1)`` at ``height`` above the floor → image ``(u, v, 1)``."""
        return self.K @ np.column_stack([self.R[:, 0], self.R[:, 1], height * self.R[:, 2] + self.t])

    @property
    def size(self):
        """The arena's ``(width, height)``, m (the corner the homography maps to ``corners[2]``)."""
        far = cv2.perspectiveTransform(self.corners[2].reshape(1, 1, 2), np.linalg.inv(self.H_floor)).ravel()
        return float(far[0]), float(far[1])

    @property
    def camera_height(self):
        """The camera's height above the floor (m), from the decomposition."""
        return float(-(self.R.T @ self.t)[2])

    def undistort(self, uv):
        """Image points ``(N, 2)`` as the pinhole camera of ``K`` would have seen them."""
        pts = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        if self.D is None:
            return pts
        return cv2.undistortPoints(pts, self.K, self.D, P=self.K)

    def to_arena(self, uv, height=0.0):
        """Image points ``(N, 2)`` (as the camera gives them) → arena points ``(N, 2)`` on the plane at ``height``."""
        return cv2.perspectiveTransform(self.undistort(uv), np.linalg.inv(self.plane_homography(height))).reshape(-1, 2)

    def to_image(self, xy, height=0.0):
        """Arena points ``(N, 2)`` at ``height`` → image points ``(N, 2)``, distorted as the camera shows them."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 1, 2)
        return _distort(self.K, self.D, cv2.perspectiveTransform(pts, self.plane_homography(height)).reshape(-1, 2))

    def frame_holds(self, rgb, fraction=0.8):
        """Whether the arena's frame is still where this calibration puts it (the camera was not moved).

        Pixels 4 px either side of the frame's inner edge must still be dark and bright: a shift of a
        few pixels (a few mm) fails it, a hand over part of one side does not."""
        if self.probes is None:
            return True
        u, v = self.probes[:, 0], self.probes[:, 1]
        dark = rgb[v, u].max(axis=1) < self.threshold
        return float(np.mean(dark == self.probe_dark)) >= fraction


def _distort(K, D, uv):
    """Ideal (pinhole) image points ``(N, 2)`` → as a camera of distortion ``D`` shows them."""
    if D is None:
        return uv
    xyz = cv2.convertPointsToHomogeneous(cv2.undistortPoints(uv.reshape(-1, 1, 2), K, None))   # K⁻¹
    return cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), K, D)[0].reshape(-1, 2)


DARK_FRACTION = 0.3              # the frame's threshold: this far from the dark level to the floor's
PROFILE_HALF = 10.0             # px each side of a side's first guess searched for its edge
MIN_CONTRAST = 25.0             # grey levels between the frame and the floor for a profile to count


def calibrate(rgb, K, arena_size, D=None, layout=None) -> Calibration:
    """The :class:`Calibration` of one frame; :class:`TrackingError` (saying why) if the arena frame is not seen.

    ``rgb``: ``(h, w, 3)`` uint8; ``K``: ``(3, 3)`` and ``D`` (plumb-bob, None or zeros: none) from
    ``camera_info``; ``arena_size``: ``(width, height)`` in metres (``cols·cell``, ``rows·cell``).
    ``layout``: the domain's cells (rows × cols of feature names, row 0 at ``y = 0``): which way round the
    arena lies is then read from the floor (:mod:`.layout`), else taken from the mounting (image-up +y).
    """
    K = np.asarray(K, dtype=np.float64)
    D = None if D is None or not np.any(D) else np.asarray(D, dtype=np.float64).ravel()
    if D is not None:                # the edges replicated: no black border to take for the arena's frame
        maps = cv2.initUndistortRectifyMap(K, D, None, K, (rgb.shape[1], rgb.shape[0]), cv2.CV_16SC2)
        rgb = cv2.remap(rgb, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    bright = cv2.max(cv2.max(rgb[:, :, 0], rgb[:, :, 1]), rgb[:, :, 2])
    bright = cv2.medianBlur(bright, 5)
    dark_level, floor_level = np.percentile(bright, [2, 50])
    if floor_level - dark_level < 2 * MIN_CONTRAST:
        raise TrackingError(f"no contrast in the image (dark {dark_level:.0f}, median {floor_level:.0f} of 255): "
                            "a covered lens or no light")
    threshold = dark_level + DARK_FRACTION * (floor_level - dark_level)
    dark = (bright < threshold).astype(np.uint8) * 255
    approx = _outline(dark)
    corners = _order_corners(_refine_corners(bright.astype(np.float32), approx.astype(np.float64)))
    w, h = arena_size
    arena = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])

    def calibration(corners, D=None):
        H = cv2.getPerspectiveTransform(arena.astype(np.float32), corners.astype(np.float32)).astype(np.float64)
        R, t = _decompose(K, H)
        return Calibration(K, H, R, t, corners, D)
    if layout is not None:
        turn, _ = best_turn(smooth(rgb), corners, calibration, layout, w / len(layout[0]))
        corners = np.roll(corners, -turn, axis=0)
    probes, dark = _probes(corners, K, D, rgb.shape)
    return replace(calibration(corners, D), probes=probes, probe_dark=dark, threshold=float(threshold))


def _probes(corners, K, D, shape, per_side=16, offset=4.0):
    """Pixels ``offset`` px outside (dark: the frame) and inside (the floor) each side, in the camera's image."""
    centre = corners.mean(axis=0)
    points, dark = [], []
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        normal = np.array([b[1] - a[1], a[0] - b[0]]) / np.linalg.norm(b - a)
        if normal @ (centre - a) < 0:
            normal = -normal
        for s in np.linspace(0.15, 0.85, per_side):
            p = a + s * (b - a)
            points += [p - offset * normal, p + offset * normal]
            dark += [True, False]
    uv = np.round(_distort(K, D, np.array(points))).astype(int)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < shape[1]) & (uv[:, 1] >= 0) & (uv[:, 1] < shape[0])
    return uv[inside], np.array(dark)[inside]


def _outline(dark):
    """The arena's four corners (rough): the innermost large hole in the dark mask that has four."""
    contours, hierarchy = cv2.findContours(dark, cv2.RETR_TREE, cv2.CHAIN_APPROX_NONE)
    if hierarchy is None:
        raise TrackingError("no dark frame around the arena in the image")
    parent = hierarchy[0][:, 3]

    def depth(i):
        d = 0
        while parent[i] >= 0:
            i, d = parent[i], d + 1
        return d
    large = [i for i in range(len(contours)) if depth(i) % 2 == 1
             and cv2.contourArea(contours[i]) >= 0.05 * dark.shape[0] * dark.shape[1]]
    if not large:
        raise TrackingError("no closed dark frame around an arena covering 5 % of the image (a side out of "
                            "view or covered?)")
    found = []
    for i in sorted(large, key=lambda i: (-depth(i), -cv2.contourArea(contours[i]))):
        approx = cv2.approxPolyDP(contours[i], 0.02 * cv2.arcLength(contours[i], True), True).reshape(-1, 2)
        if len(approx) == 4 and cv2.isContourConvex(approx):
            return approx
        found.append(len(approx))
    raise TrackingError(f"the arena's outline has {found[0]} corners, not 4 (covered, or out of view?)")


def _refine_corners(bright, approx):
    """Intersect lines fitted to each side's edge, found on profiles across it (module text)."""
    centre = approx.mean(axis=0)
    offsets = np.arange(-PROFILE_HALF, PROFILE_HALF + 1e-9, 0.25)
    outer, inner = offsets < -0.6 * PROFILE_HALF, offsets > 0.6 * PROFILE_HALF
    lines = []
    for i in range(4):
        a, b = approx[i], approx[(i + 1) % 4]
        along = b - a
        normal = np.array([-along[1], along[0]]) / np.linalg.norm(along)
        if normal @ (centre - a) < 0:                 # the normal points into the arena
            normal = -normal
        s = np.linspace(0.1, 0.9, 64)
        base = a + s[:, None] * along
        pts = base[:, None, :] + offsets[None, :, None] * normal
        profiles = cv2.remap(bright, pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32),
                             cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        low, high = profiles[:, outer].mean(axis=1), profiles[:, inner].mean(axis=1)
        edge = []
        for k in np.flatnonzero(high - low > MIN_CONTRAST):
            level = 0.5 * (low[k] + high[k])
            above = profiles[k] >= level
            j = np.flatnonzero(~above[:-1] & above[1:])           # dark → bright crossings
            if len(j) == 0:
                continue
            j = j[np.argmin(np.abs(offsets[j]))]
            p0, p1 = profiles[k, j], profiles[k, j + 1]
            o = offsets[j] + (level - p0) / (p1 - p0) * (offsets[j + 1] - offsets[j])
            edge.append(base[k] + o * normal)
        if len(edge) < 12:
            raise TrackingError(f"an arena side is not seen clearly enough to fit ({len(edge)} of 64 profiles "
                                "across it)")
        vx, vy, x0, y0 = cv2.fitLine(np.array(edge, np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        n = np.array([-vy, vx], np.float64)
        lines.append((n, float(n @ np.array([x0, y0]))))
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


def estimate_pose(rgb, calibration: Calibration, marker_height, *, colours=MarkerColours()) -> Optional[Pose2D]:
    """The robot's pose in frame ``arena``, or None when the markers are not both seen."""
    found = find_markers(rgb, calibration, marker_height, colours=colours)
    if found is None:
        return None
    centre, front = calibration.to_arena(np.array(found), marker_height)
    d = front - centre
    return Pose2D(float(centre[0]), float(centre[1]), math.atan2(d[1], d[0]))


def draw_pose(rgb, calibration: Calibration, pose, marker_height, *, colour=(255, 120, 0)):
    """A copy of ``rgb`` with the arena outline and the tracked pose (arrow) drawn on it."""
    out = np.ascontiguousarray(rgb).copy()
    w, h = calibration.size
    outline = calibration.to_image([(x, 0.0) for x in np.linspace(0, w, 13)] + [(w, y) for y in np.linspace(0, h, 13)]
                                   + [(x, h) for x in np.linspace(w, 0, 13)] + [(0.0, y) for y in np.linspace(h, 0, 13)])
    cv2.polylines(out, [np.round(outline).astype(np.int32)], True, (0, 200, 255), 1, cv2.LINE_AA)
    if pose is not None:
        x, y, yaw = pose
        tip = (x + 0.05 * math.cos(yaw), y + 0.05 * math.sin(yaw))
        (u0, v0), (u1, v1) = calibration.to_image([(x, y), tip], marker_height)
        cv2.arrowedLine(out, (int(round(u0)), int(round(v0))), (int(round(u1)), int(round(v1))), colour, 2,
                        cv2.LINE_AA, tipLength=0.3)
    return out
