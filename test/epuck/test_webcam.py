"""The tracker through a webcam: tilted, distorted, dim or bright, cast, noisy, blurred, JPEG; a hand; a bump.

Frames rendered by pybullet through the suite's cameras (:data:`epuck_sim.webcam.SUITE`), degraded
from pixels by :class:`epuck_sim.webcam.Webcam`, calibrated and tracked from those pixels alone and
compared with the simulator's ground truth. A few frames per condition, rendered once per module;
the full suite with its figures is ``benchmarks/bench_tracker_webcam.py``.
"""

import math

import cv2
import numpy as np
import pytest

from irldc_core import ArenaWorld
from irldc_ros.epuck import tracking
from irldc_ros.epuck.layout import arena_layout
from irldc_ros.epuck.robot import MARKER_HEIGHT

CONDITIONS = ("webcam", "webcam dim", "webcam bright", "pincushion k1 +0.25", "tilt 15° sideways")
POSES = [(0.06, 0.07, 0.3), (0.36, 0.36, 2.0), (0.66, 0.10, -1.0), (0.12, 0.65, 3.0), (0.60, 0.62, -2.5)]


def render(name, poses=POSES, seed=0, **camera_fields):
    """``(camera, calibration frame, [(truth, frame)])`` through condition ``name``'s webcam."""
    from epuck_sim.simulation import ArenaSim
    from epuck_sim.webcam import SUITE, Webcam, suite_camera
    camera = suite_camera(name, **camera_fields)
    webcam = Webcam(camera, SUITE[name][1], seed)
    with ArenaSim(ArenaWorld("arena_a"), pose=(0.36, 0.2, 0.0), camera=camera, wheel_slip=0.0) as sim:
        first = webcam(sim.render())
        shots = []
        for pose in poses:
            sim.place(*pose)
            sim.step(0.01)
            shots.append((sim.ground_truth(), webcam(sim.render())))
    return camera, first, shots


@pytest.fixture(scope="module")
def suite():
    return {name: render(name) for name in CONDITIONS}


LAYOUT = arena_layout(ArenaWorld("arena_a").spec)


def calibrate(camera, rgb, D="given"):
    return tracking.calibrate(rgb, camera.K, (0.72, 0.72), camera.D if D == "given" else D, LAYOUT)


@pytest.mark.parametrize("name", CONDITIONS)
def test_every_pose_is_within_a_few_mm_through_the_webcam(suite, name):
    camera, first, shots = suite[name]
    cal = calibrate(camera, first)
    # The camera's distance along the vertical, from the homography alone: cos(tilt) of 1.05 m.
    assert cal.camera_height == pytest.approx(camera.camera_height * math.cos(math.radians(camera.tilt_deg)),
                                              abs=0.01)
    for truth, rgb in shots:
        assert cal.frame_holds(rgb)
        pose = tracking.estimate_pose(rgb, cal, MARKER_HEIGHT)
        assert pose is not None, f"{name}: robot not found at {truth}"
        # Measured: 0.3–3.1 mm on these frames (bench_tracker_webcam: median 0.8, p95 1.9 over the suite).
        assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 5.0
        assert abs(math.remainder(pose.yaw - truth.yaw, 2 * math.pi)) <= math.radians(5)


def test_a_distorted_lens_without_its_d_is_worse_and_with_it_as_good_as_none(suite):
    camera, first, shots = suite["pincushion k1 +0.25"]
    with_d, without = calibrate(camera, first), calibrate(camera, first, D=None)
    errors = {"with": [], "without": []}
    for truth, rgb in shots:
        for key, cal in (("with", with_d), ("without", without)):
            pose = tracking.estimate_pose(rgb, cal, MARKER_HEIGHT)
            if pose is not None:
                errors[key].append(1000 * math.hypot(pose.x - truth.x, pose.y - truth.y))
    assert max(errors["with"]) <= 3.0 and len(errors["with"]) == len(shots)
    assert max(errors["without"], default=99) > 2 * max(errors["with"])      # camera_info's D is what helps


def test_a_hand_over_the_robot_gives_a_close_pose_or_none_never_a_wrong_one(suite):
    from epuck_sim.webcam import hand
    camera, first, shots = suite["webcam"]
    cal = calibrate(camera, first)
    rng = np.random.default_rng(3)
    outcomes = {"lost": 0, "tracked": 0}
    for truth, rgb in shots:
        centre = cal.to_image([(truth.x, truth.y)], MARKER_HEIGHT)[0]
        for _ in range(8):
            covered = hand(rgb, centre, rng.uniform(15, 45), rng.uniform(0, 40), rng.uniform(-math.pi, math.pi))
            pose = tracking.estimate_pose(covered, cal, MARKER_HEIGHT)
            if pose is None:
                outcomes["lost"] += 1
            else:
                outcomes["tracked"] += 1
                assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 15.0
    assert outcomes["lost"] > 0 and outcomes["tracked"] > 0       # both happen: the test covers both


def test_a_bumped_camera_fails_the_frame_check_and_recalibrates_to_its_new_pose(suite):
    # A knock turns the camera by about a degree: the image moves by ~10 px (f = 565 px), what the old
    # calibration would read as a robot 10-20 mm off.
    camera, first, shots = suite["webcam"]
    cal = calibrate(camera, first)
    truth, rgb = shots[1]
    old_pose = tracking.estimate_pose(rgb, cal, MARKER_HEIGHT)
    shift = np.float32([[1, 0, 7], [0, 1, -5]])
    bumped = cv2.warpAffine(rgb, shift, (640, 480), borderMode=cv2.BORDER_REPLICATE)
    stale = tracking.estimate_pose(bumped, cal, MARKER_HEIGHT)
    assert 1000 * math.hypot(stale.x - old_pose.x, stale.y - old_pose.y) > 8.0     # what the check prevents
    assert cal.frame_holds(rgb) and not cal.frame_holds(bumped)
    new = tracking.calibrate(bumped, camera.K, (0.72, 0.72))                       # its D no longer fits: none
    assert np.abs(new.corners - cal.corners).max() > 5.0
    pose = tracking.estimate_pose(bumped, new, MARKER_HEIGHT)
    assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 6.0


def test_what_cannot_be_calibrated_says_why():
    from epuck_sim.webcam import suite_camera
    camera = suite_camera("ideal")
    cases = {"no contrast": np.zeros((480, 640, 3), np.uint8),
             "no closed dark frame": np.full((480, 640, 3), 200, np.uint8)}
    half = np.full((480, 640, 3), 200, np.uint8)
    cv2.rectangle(half, (100, 60), (700, 420), (5, 5, 5), 20)         # a frame running off the image
    cases["no closed dark frame"] = half
    for words, rgb in cases.items():
        with pytest.raises(tracking.TrackingError, match=words):
            calibrate(camera, rgb)


def test_markers_of_the_wrong_size_are_not_taken_for_the_robot(suite):
    camera, first, shots = suite["webcam"]
    cal = calibrate(camera, first)
    truth, rgb = shots[1]
    centre, front = tracking.find_markers(rgb, cal, MARKER_HEIGHT)
    big = rgb.copy()
    u, v = np.round(centre).astype(int)
    cv2.circle(big, (u, v), 22, (255, 217, 0), -1)                   # a yellow blob twice the disc's size
    cv2.circle(big, tuple(np.round(front).astype(int)), 5, (217, 0, 217), -1)
    assert tracking.estimate_pose(big, cal, MARKER_HEIGHT) is None
    far = rgb.copy()
    fu, fv = np.round(front).astype(int)
    far[fv - 9:fv + 10, fu - 9:fu + 10] = rgb[fv - 9 + 40:fv + 10 + 40, fu - 9:fu + 10]   # the front disc moved away
    cv2.circle(far, (fu + 30, fv + 30), 5, (217, 0, 217), -1)
    pose = tracking.estimate_pose(far, cal, MARKER_HEIGHT)
    assert pose is None or 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 5.0


@pytest.mark.parametrize("turns", [1, 2, 3])
def test_a_camera_turned_by_quarter_turns_is_read_the_right_way_round_from_the_cells(suite, turns):
    # The frame alone cannot tell a square arena's (0, 0): turned by 90° the image looks like an arena.
    # Without the layout the pose comes out turned with it (metres off); with it, right.
    camera, first, shots = suite["webcam bright"]
    truth, rgb = shots[0]                   # near a corner: a turned reading is far off
    turned = np.ascontiguousarray(np.rot90(rgb, turns))
    fx, fy, cx, cy, w, h = camera.K[0, 0], camera.K[1, 1], camera.K[0, 2], camera.K[1, 2], 640, 480
    for _ in range(turns):                  # the same camera, its image turned a quarter anticlockwise
        fx, fy, cx, cy, w, h = fy, fx, cy, w - 1 - cx, h, w
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    blind = tracking.estimate_pose(turned, tracking.calibrate(turned, K, (0.72, 0.72)), MARKER_HEIGHT)
    assert 1000 * math.hypot(blind.x - truth.x, blind.y - truth.y) > 100
    pose = tracking.estimate_pose(turned, tracking.calibrate(turned, K, (0.72, 0.72), None, LAYOUT), MARKER_HEIGHT)
    assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 7.0          # without its D: a few mm
    assert abs(math.remainder(pose.yaw - truth.yaw, 2 * math.pi)) <= math.radians(5)


def test_another_arenas_floor_is_refused_with_its_reason(suite):
    camera, first, shots = suite["webcam"]
    with pytest.raises(tracking.TrackingError, match="do not show this domain's layout"):
        tracking.calibrate(first, camera.K, (0.72, 0.72), camera.D, arena_layout(ArenaWorld("arena_b").spec))
