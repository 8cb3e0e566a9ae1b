"""Benchmark of the overhead tracker (issue 5): accuracy against ground truth, frames per second.

The e-puck drives a snake through every cell of arena A on its closed-loop
primitives (camera 30 Hz, control 20 Hz, wheel slip 5 %), in pybullet. Every
camera frame is tracked from pixels alone and compared with the simulator's
ground truth at the frame's time, moving or not. Then the tracker's speed on
those 640×480 frames, on one core (OpenCV limited to one thread).

    ./project run python benchmarks/bench_tracker.py [--arena arena_a] [--out out/bench_tracker]

Targets: position ≤ 5 mm RMS, heading ≤ 3° RMS, ≥ 30 frames/s.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from irldc_core import ArenaWorld
from irldc_core.domains.arena import FORWARD, ROTATE_CCW, ROTATE_CW
from irldc_ros.epuck import tracking
from epuck_sim.closed_loop import ClosedLoop
from epuck_sim.simulation import ArenaSim
from irldc_ros.epuck.robot import MARKER_HEIGHT


def snake(world):
    """Actions from (0, 0) facing +x that visit every cell, row by row."""
    plan = []
    for row in range(world.rows):
        plan += [FORWARD] * (world.cols - 1)
        if row < world.rows - 1:
            turn = ROTATE_CCW if row % 2 == 0 else ROTATE_CW
            plan += [turn, FORWARD, turn]
    return plan


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arena", default="arena_a")
    parser.add_argument("--wheel-slip", type=float, default=0.05)
    parser.add_argument("--keep-frames", type=int, default=300, help="frames kept for the speed test")
    parser.add_argument("--out", type=Path, default=Path("out/bench_tracker"),
                        help="folder for a frame with the tracked pose drawn on it")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    world = ArenaWorld(args.arena)
    records, frames = [], []
    with ArenaSim(world, pose=world.state_pose(world.state(0, 0, 0)), wheel_slip=args.wheel_slip, seed=1) as sim:

        def on_frame(rgb, pose):
            records.append((sim.ground_truth(), pose))
            if len(frames) < args.keep_frames:
                frames.append(rgb)

        loop = ClosedLoop(sim, on_frame=on_frame)
        visited = {world.cell_heading(world.pose_to_state(*sim.ground_truth()))[:2]}
        wall = time.perf_counter()
        plan = snake(world)
        for action in tqdm(plan, desc="driving the snake", unit="action"):
            loop.execute(action)
            visited.add(world.cell_heading(world.pose_to_state(*sim.ground_truth()))[:2])
        wall = time.perf_counter() - wall
        sim_time = sim.time
        calibration = loop.calibration
        last_rgb = sim.render()
        last_pose = tracking.estimate_pose(last_rgb, calibration, MARKER_HEIGHT)

    found = [(t, p) for t, p in records if p is not None]
    pos = np.array([math.hypot(p.x - t.x, p.y - t.y) for t, p in found]) * 1000
    head = np.degrees([abs(math.remainder(p.yaw - t.yaw, 2 * math.pi)) for t, p in found])

    started = time.perf_counter()
    for rgb in frames:
        tracking.estimate_pose(rgb, calibration, MARKER_HEIGHT)
    per_frame = (time.perf_counter() - started) / len(frames)
    started = time.perf_counter()
    for rgb in frames[:50]:
        tracking.calibrate(rgb, calibration.K, (world.width, world.height))
    per_calibration = (time.perf_counter() - started) / min(50, len(frames))

    h, w = frames[0].shape[:2]
    print(f"\narena {world.name}: {len(plan)} actions, {len(visited)}/{world.rows * world.cols} cells visited, "
          f"{sim_time:.1f} s simulated in {wall:.1f} s wall (real-time factor {sim_time / wall:.2f}, "
          "rendering and tracking included)")
    print(f"frames: {len(records)} ({w}x{h}), robot found in {len(found)}, missed {len(records) - len(found)}")
    print("| measure | value | target |")
    print("|---|---|---|")
    print(f"| position error RMS | {np.sqrt(np.mean(pos ** 2)):.2f} mm | ≤ 5 mm |")
    print(f"| position error max | {pos.max():.2f} mm | |")
    print(f"| heading error RMS | {np.sqrt(np.mean(head ** 2)):.2f}° | ≤ 3° |")
    print(f"| heading error max | {head.max():.2f}° | |")
    print(f"| tracking speed, one core | {1 / per_frame:.0f} frames/s ({1000 * per_frame:.2f} ms) | ≥ 30 frames/s |")
    print(f"| calibration from the arena frame | {1000 * per_calibration:.1f} ms (once, then every 300 frames) | |")
    print(f"| camera height recovered from pixels | {calibration.camera_height:.4f} m "
          f"(true {sim.camera.camera_height} m) | |")

    args.out.mkdir(parents=True, exist_ok=True)
    picture = args.out / "tracked_frame.png"
    cv2.imwrite(str(picture), tracking.draw_pose(last_rgb, calibration, last_pose, MARKER_HEIGHT)[:, :, ::-1])
    print(f"wrote {picture}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
