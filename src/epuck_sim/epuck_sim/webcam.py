"""What a webcam over a real arena sees, made from the sim's ideal frames: the degradation suite.

The geometry of a real mounting (a tilted camera, a bending lens) is the
:class:`~epuck_sim.simulation.CameraModel`'s (``tilt_deg``, ``tilt_azimuth_deg``,
``k1``): pybullet renders through the tilted pose, and the lens is a plumb-bob
radial distortion ``x_d = x_u (1 + k1 r²)`` applied here by remapping the ideal
image, the ``D`` the sim's ``camera_info`` carries. The rest is the image's
(:class:`Degradation`), applied in this order, as a sensor would: motion blur
(a line of ``blur`` px at ``blur_angle``), brightness ``light`` times a colour
``cast`` per channel, Gaussian noise of σ ``noise`` (of 255), then a JPEG round
trip at ``jpeg_quality`` (0: none). The ground truth stays the simulator's pose.

Plain OpenCV and numpy (no rclpy, no pybullet): tests and benchmarks call
:class:`Webcam` on rendered frames; the ``sim`` node applies it before publishing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Degradation:
    light: float = 1.0                    # brightness gain
    cast: tuple = (1.0, 1.0, 1.0)         # gains on r, g, b (a colour cast)
    noise: float = 0.0                    # σ of additive Gaussian noise, of 255
    blur: float = 0.0                     # px, length of a linear motion blur (below 1: none)
    blur_angle: float = 0.0               # degrees from the image's u axis
    jpeg_quality: int = 0                 # 1..100: a JPEG round trip at this quality; 0: raw

    def __post_init__(self):
        for name, lo, hi in (("light", 0.05, 5.0), ("noise", 0.0, 100.0), ("blur", 0.0, 50.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ValueError(f"{name}: {value!r}: expected {lo:g}..{hi:g}")
        if len(self.cast) != 3 or not all(0.05 <= float(g) <= 5.0 for g in self.cast):
            raise ValueError(f"cast: {self.cast!r}: three gains in 0.05..5 expected")
        if not (isinstance(self.jpeg_quality, int) and 0 <= self.jpeg_quality <= 100):
            raise ValueError(f"jpeg_quality: {self.jpeg_quality!r}: expected 0 (raw) or 1..100")

    @property
    def identity(self):
        return self == Degradation()


def blur_kernel(length, angle_deg):
    """A normalised line kernel ``length`` px long at ``angle_deg`` (odd size, anti-aliased ends)."""
    size = 2 * int(math.ceil(length / 2.0)) + 1
    kernel = np.zeros((size, size), np.float32)
    c, a = size // 2, math.radians(angle_deg)
    steps = max(2, int(4 * length))
    for s in np.linspace(-length / 2.0, length / 2.0, steps):
        u, v = c + s * math.cos(a), c - s * math.sin(a)
        u0, v0 = int(math.floor(u)), int(math.floor(v))
        fu, fv = u - u0, v - v0
        for du, dv, w in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)), (0, 1, (1 - fu) * fv), (1, 1, fu * fv)):
            if 0 <= u0 + du < size and 0 <= v0 + dv < size:
                kernel[v0 + dv, u0 + du] += w
    return kernel / kernel.sum()


def undistort_normalised(xd, yd, D, iterations=30):
    """Plumb-bob ``D = [k1, k2, p1, p2, k3]``: the ideal normalised points whose distortion is ``(xd, yd)``."""
    k1, k2, p1, p2, k3 = (list(D) + [0.0] * 5)[:5]
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):                   # fixed point: converges for the distortions a lens has
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        x = (xd - (2 * p1 * x * y + p2 * (r2 + 2 * x * x))) / radial
        y = (yd - (p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)) / radial
    return x, y


def distortion_maps(K, D, width, height):
    """``remap`` maps: for each pixel of the distorted image, where it lies in the ideal (pinhole) one."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    x, y = undistort_normalised((u - cx) / fx, (v - cy) / fy, D)
    return cv2.convertMaps((x * fx + cx).astype(np.float32), (y * fy + cy).astype(np.float32), cv2.CV_16SC2)


class Webcam:
    """``webcam(rgb)``: the ideal ``(h, w, 3)`` uint8 frame as the degraded camera gives it."""

    def __init__(self, camera, degradation=Degradation(), seed=0):
        self.camera, self.degradation = camera, degradation
        cv2.setRNGSeed(int(seed))                        # cv2.randn's noise: OpenCV's own generator
        D = camera.D
        self.maps = distortion_maps(camera.K, D, camera.width, camera.height) if np.any(D) else None
        self.kernel = blur_kernel(degradation.blur, degradation.blur_angle) if degradation.blur >= 1.0 else None
        self.gains = np.float32(degradation.light) * np.array(degradation.cast, np.float32)[None, None, :]
        self._noise = np.empty((camera.height, camera.width, 3), np.float32)

    def __call__(self, rgb):
        d = self.degradation
        out = rgb
        if self.maps is not None:
            out = cv2.remap(out, *self.maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if self.kernel is not None:
            out = cv2.filter2D(out, -1, self.kernel, borderType=cv2.BORDER_REPLICATE)
        if d.light != 1.0 or tuple(d.cast) != (1.0, 1.0, 1.0) or d.noise > 0:
            f = out.astype(np.float32) * self.gains
            if d.noise > 0:
                cv2.randn(self._noise, 0.0, float(d.noise))
                f += self._noise
            out = np.clip(f, 0, 255).astype(np.uint8)     # clip first: astype wraps
        if d.jpeg_quality:
            ok, data = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                                    [cv2.IMWRITE_JPEG_QUALITY, d.jpeg_quality])
            out = cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return np.ascontiguousarray(out)


SKIN = (224, 172, 120)       # rgb of a hand over the arena


def hand(rgb, centre_uv, radius_px, offset_px, angle):
    """A copy of ``rgb`` with a skin-coloured hand (an ellipse) ``offset_px`` from ``centre_uv`` towards ``angle``."""
    out = rgb.copy()
    u = int(round(centre_uv[0] + offset_px * math.cos(angle)))
    v = int(round(centre_uv[1] + offset_px * math.sin(angle)))
    cv2.ellipse(out, (u, v), (int(radius_px), int(0.6 * radius_px)), math.degrees(angle), 0, 360, SKIN, -1,
                cv2.LINE_AA)
    return out


# The degradation suite (issue 33's targets): what a webcam over a real arena gives, each alone and together.
# name -> (CameraModel fields, Degradation). The camera is 1.05 m from the arena centre so that a 15° tilt
# and a pincushion lens still show the whole frame, as a person would mount it.
SUITE = {
    "ideal": ({}, Degradation()),
    "tilt 15°": ({"tilt_deg": 15.0}, Degradation()),
    "tilt 15° sideways": ({"tilt_deg": 15.0, "tilt_azimuth_deg": 30.0}, Degradation()),
    "barrel k1 -0.25": ({"k1": -0.25}, Degradation()),
    "pincushion k1 +0.25": ({"k1": 0.25}, Degradation()),
    "light x0.5": ({}, Degradation(light=0.5)),
    "light x0.6": ({}, Degradation(light=0.6)),
    "light x1.4": ({}, Degradation(light=1.4)),
    "light x1.5": ({}, Degradation(light=1.5)),
    "warm cast": ({}, Degradation(cast=(1.2, 1.0, 0.8))),
    "cold cast": ({}, Degradation(cast=(0.8, 1.0, 1.2))),
    "noise 8": ({}, Degradation(noise=8.0)),
    "blur 7 px": ({}, Degradation(blur=7.0, blur_angle=30.0)),
    "jpeg 60": ({}, Degradation(jpeg_quality=60)),
    "webcam": ({"tilt_deg": 12.0, "tilt_azimuth_deg": -60.0, "k1": -0.2},
               Degradation(light=0.8, cast=(1.1, 1.0, 0.9), noise=8.0, blur=5.0, blur_angle=-20.0, jpeg_quality=60)),
    "webcam dim": ({"tilt_deg": 15.0, "k1": 0.25},
                   Degradation(light=0.6, noise=8.0, blur=7.0, blur_angle=90.0, jpeg_quality=60)),
    "webcam bright": ({"tilt_deg": 15.0, "tilt_azimuth_deg": 45.0, "k1": -0.25},
                      Degradation(light=1.4, cast=(0.9, 1.0, 1.1), noise=8.0, blur=7.0, jpeg_quality=60)),
}
SUITE_CAMERA_HEIGHT = 1.05   # m


def suite_camera(name, **fields):
    """The :class:`~epuck_sim.simulation.CameraModel` of suite condition ``name``."""
    from .simulation import CameraModel
    return CameraModel(**{"camera_height": SUITE_CAMERA_HEIGHT, **SUITE[name][0], **fields})



def condition(name, camera):
    """``(camera, degradation)`` of suite condition ``name`` on ``camera`` (its other fields kept); ValueError if
    ``name`` is not one."""
    if name not in SUITE:
        raise ValueError(f"webcam {name!r}: expected one of {', '.join(repr(n) for n in SUITE)}")
    from dataclasses import replace
    fields, degradation = SUITE[name]
    return replace(camera, camera_height=SUITE_CAMERA_HEIGHT, **fields), degradation
