"""Benchmark of the tracker through a webcam (issue 33): the degradation suite against ground truth.

For each condition of :data:`epuck_sim.webcam.SUITE` (tilt up to 15°, |k1| up to 0.25 with
``camera_info``'s ``D`` given, light ×0.6–1.4, colour casts, noise σ = 8, blur up to 7 px, JPEG
quality 60, each alone and together) the e-puck is placed at ``--frames`` random poses of arena A
(uniform over the arena, any heading) in pybullet; each frame is rendered, degraded, calibrated
once per condition from its own pixels and tracked. Errors are against the simulator's ground
truth; a frame where the tracker gives no pose is counted lost. ``hand`` adds a skin-coloured
hand over part of the robot in every frame (the "webcam" condition under it). Then the speed of
the whole per-frame path on 640×480 (the frame check and the pose; and decoding a JPEG
CompressedImage first), on one core (OpenCV limited to one thread).

    ./project run python benchmarks/bench_tracker_webcam.py [--frames 150] [--out out/bench_tracker_webcam]

Targets: median error ≤ 5 mm, 95th percentile ≤ 15 mm, no frame with an error over 30 mm reported as
tracked, ≥ 30 frames/s.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from epuck_sim.simulation import ArenaSim
from epuck_sim.webcam import SUITE, Webcam, hand, suite_camera
from irldc_core import ArenaWorld
from irldc_ros.epuck import tracking
from irldc_ros.epuck.layout import arena_layout
from irldc_ros.epuck.robot import MARKER_HEIGHT


def run_condition(world, name, n, seed, with_hand=False):
    """``(errors_mm, lost, frames)`` of ``n`` random poses under condition ``name``."""
    camera = suite_camera(name)
    webcam = Webcam(camera, SUITE[name][1], seed)
    rng = np.random.default_rng(seed)
    with ArenaSim(world, pose=(0.36, 0.36, 0.0), camera=camera, wheel_slip=0.0, seed=seed) as sim:
        calibration = tracking.calibrate(webcam(sim.render()), camera.K, (world.width, world.height), camera.D,
                                         arena_layout(world.spec))
        errors, lost, frames = [], 0, []
        for _ in range(n):
            x, y = rng.uniform(0.035, world.width - 0.035, 2)
            sim.place(x, y, rng.uniform(-math.pi, math.pi))
            sim.step(0.01)
            truth = sim.ground_truth()
            rgb = webcam(sim.render())
            if with_hand:
                centre = calibration.to_image([(truth.x, truth.y)], MARKER_HEIGHT)[0]
                rgb = hand(rgb, centre, rng.uniform(20, 45), rng.uniform(0, 60), rng.uniform(-math.pi, math.pi))
            frames.append(rgb)
            pose = tracking.estimate_pose(rgb, calibration, MARKER_HEIGHT) if calibration.frame_holds(rgb) else None
            if pose is None:
                lost += 1
            else:
                errors.append(1000.0 * math.hypot(pose.x - truth.x, pose.y - truth.y))
    return np.array(errors), lost, frames, calibration


def speed(frames, calibration, repeats=3):
    """Frames a second of the per-frame path, raw and from a JPEG (quality 80), on one core."""
    jpegs = [cv2.imencode(".jpg", cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80])[1]
             for f in frames]
    out = {}
    for label, decode in (("raw", lambda i: frames[i]),
                          ("jpeg", lambda i: cv2.cvtColor(cv2.imdecode(jpegs[i], cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))):
        best = math.inf
        for _ in range(repeats):
            started = time.perf_counter()
            for i in range(len(frames)):
                rgb = decode(i)
                if calibration.frame_holds(rgb):
                    tracking.estimate_pose(rgb, calibration, MARKER_HEIGHT)
            best = min(best, time.perf_counter() - started)
        out[label] = len(frames) / best
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arena", default="arena_a")
    parser.add_argument("--frames", type=int, default=150, help="random poses per condition")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("out/bench_tracker_webcam"))
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    world = ArenaWorld(args.arena)
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"{'condition':<22} {'tracked':>8} {'lost':>5} {'median mm':>10} {'p95 mm':>7} {'max mm':>7} {'>30 mm':>7}")
    everything, worst, fast = [], 0.0, None
    for i, name in enumerate(list(SUITE) + ["webcam + hand"]):
        base = name.replace(" + hand", "")
        errors, lost, frames, calibration = run_condition(world, base, args.frames, args.seed + i, name != base)
        everything.append(errors)
        worst = max(worst, errors.max(initial=0.0))
        print(f"{name:<22} {len(errors):>8} {lost:>5} {np.median(errors):>10.2f} {np.percentile(errors, 95):>7.2f} "
              f"{errors.max():>7.2f} {int((errors > 30).sum()):>7}", flush=True)
        if name == "webcam":
            fast = speed(frames[:100], calibration)
            sample = tracking.draw_pose(frames[0], calibration, tracking.estimate_pose(frames[0], calibration,
                                                                                       MARKER_HEIGHT), MARKER_HEIGHT)
            cv2.imwrite(str(args.out / "webcam_frame.png"), cv2.cvtColor(sample, cv2.COLOR_RGB2BGR))
    errors = np.concatenate(everything)
    print(f"all conditions: {len(errors)} tracked, median {np.median(errors):.2f} mm, 95th percentile "
          f"{np.percentile(errors, 95):.2f} mm, worst {worst:.2f} mm, {int((errors > 30).sum())} over 30 mm")
    print(f"speed (webcam condition, 640x480, one core): {fast['raw']:.0f} frames/s raw, {fast['jpeg']:.0f} "
          f"frames/s decoding a JPEG first")
    met = (np.median(errors) <= 5 and np.percentile(errors, 95) <= 15 and (errors > 30).sum() == 0
           and min(fast.values()) >= 30)
    print("targets met" if met else "targets missed")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
