"""The overhead tracker on rendered frames: accuracy targets, calibration from pixels, misses."""

import math

import numpy as np
import pytest

from irldc_ros.epuck import tracking
from irldc_ros.epuck.robot import MARKER_HEIGHT


def test_calibration_finds_the_camera_from_the_image_alone(arena_sim, calibration):
    # The decomposition of the floor homography must recover where the camera is.
    assert calibration.camera_height == pytest.approx(arena_sim.camera.camera_height, abs=0.005)
    centre = calibration.to_arena([[arena_sim.camera.K[0, 2], arena_sim.camera.K[1, 2]]])[0]
    assert centre == pytest.approx([0.36, 0.36], abs=0.002)


def test_tracker_error_is_within_the_targets_in_every_cell(arena_sim, calibration):
    rng = np.random.default_rng(7)
    w = arena_sim.world
    pos, head = [], []
    for cell in range(w.rows * w.cols):
        row, col = divmod(cell, w.cols)
        x = (col + rng.uniform(0.2, 0.8)) * w.cell_size
        y = (row + rng.uniform(0.2, 0.8)) * w.cell_size
        arena_sim.place(x, y, rng.uniform(-math.pi, math.pi))
        arena_sim.step(0.02)
        truth = arena_sim.ground_truth()
        pose = tracking.estimate_pose(arena_sim.render(), calibration, MARKER_HEIGHT)
        assert pose is not None, f"robot not found in cell ({row}, {col})"
        pos.append(math.hypot(pose.x - truth.x, pose.y - truth.y))
        head.append(math.remainder(pose.yaw - truth.yaw, 2 * math.pi))
    # Measured (seeds 1, 2, 3, 7): 0.50 mm RMS, 0.77 mm at worst, 0.33° RMS heading; a marker
    # height 10 % off in the parallax correction gives 1.4–1.6 mm RMS (targets: 5 mm, 3°).
    assert 1000 * np.sqrt(np.mean(np.square(pos))) <= 1.0
    assert 1000 * max(pos) <= 1.5
    assert math.degrees(np.sqrt(np.mean(np.square(head)))) <= 1.0


def test_parallax_correction_matters_away_from_the_centre(arena_sim, calibration):
    arena_sim.place(0.65, 0.65, 0.0)
    arena_sim.step(0.02)
    truth = arena_sim.ground_truth()
    rgb = arena_sim.render()
    corrected = tracking.estimate_pose(rgb, calibration, MARKER_HEIGHT)
    naive = tracking.estimate_pose(rgb, calibration, 0.0)
    assert math.hypot(corrected.x - truth.x, corrected.y - truth.y) < 0.0015
    assert math.hypot(naive.x - truth.x, naive.y - truth.y) > 0.010


@pytest.mark.parametrize("x, y", [(0.03, 0.03), (0.69, 0.03), (0.03, 0.69), (0.69, 0.69)])
def test_the_parallax_correction_holds_in_every_corner(arena_sim, calibration, x, y):
    # Farthest from the camera's axis: measured 0.32–0.74 mm; a marker height 10 % off, 1.9–2.8 mm.
    arena_sim.place(x, y, 0.3)
    arena_sim.step(0.02)
    truth = arena_sim.ground_truth()
    pose = tracking.estimate_pose(arena_sim.render(), calibration, MARKER_HEIGHT)
    assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 1.5


def test_a_covered_camera_gives_no_pose_and_no_calibration(calibration):
    black = np.zeros((480, 640, 3), dtype=np.uint8)
    assert tracking.estimate_pose(black, calibration, MARKER_HEIGHT) is None
    with pytest.raises(tracking.TrackingError):
        tracking.calibrate(black, calibration.K, (0.72, 0.72))


def test_a_robot_without_its_front_marker_is_not_found(arena_sim, calibration):
    arena_sim.place(0.3, 0.3, 0.0)
    arena_sim.step(0.02)
    rgb = arena_sim.render()
    centre, front = tracking.find_markers(rgb)
    u, v = np.round(front).astype(int)
    rgb[v - 8:v + 9, u - 8:u + 9] = (200, 200, 200)      # paint the magenta disc over
    assert tracking.estimate_pose(rgb, calibration, MARKER_HEIGHT) is None


def test_the_windowed_render_gives_the_full_frames_pixels(arena_sim):
    # The sim re-renders only a window around the robot over a cached floor; a full render must
    # agree but for the odd pixel on a seam between two floor tiles.
    arena_sim.place(0.47, 0.21, 2.0)
    arena_sim.step(0.02)
    fast, full = arena_sim.render(), arena_sim.render(full=True)
    assert fast.shape == full.shape == (480, 640, 3)
    assert (fast != full).any(axis=2).sum() <= 10
