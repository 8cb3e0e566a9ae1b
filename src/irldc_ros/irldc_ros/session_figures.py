"""The figures of an arena session: ``reward.png`` and ``camera.png``.

``reward.png`` is the learned reward over the arena with the greedy policy's moves (on the
planning MDP); ``camera.png`` an ``overhead_camera/image_raw`` frame with its tracked
``epuck/pose`` drawn, the frame the session's monitor node captures at the end.
"""

from __future__ import annotations

import sys
import time

from .epuck.figures import camera_figure, reward_figure
from .epuck.tracking import TrackingError

CAPTURE_TIMEOUT = 30.0          # seconds to wait for a frame with a tracked pose


def arena_figures(world, mdp, theta, monitor, out, timeout=CAPTURE_TIMEOUT):
    """``reward.png`` and ``camera.png`` in ``out``; their paths (camera None if no frame came)."""
    figures = {"reward": str(reward_figure(out / "reward.png", world, theta, mdp=mdp))}
    monitor.start_capture()
    deadline = time.monotonic() + timeout
    while monitor.capture is None and time.monotonic() < deadline:
        time.sleep(0.05)
    figures["camera"] = None
    if monitor.capture is None:
        print(f"irldc-session: no camera frame with a tracked pose within {timeout:.0f} s: no camera.png",
              file=sys.stderr)
    else:
        rgb, pose = monitor.capture
        try:
            figures["camera"] = str(camera_figure(out / "camera.png", rgb, monitor.K, world, pose))
        except (TrackingError, OSError, ValueError) as exc:    # not worth losing the run for: say why
            print(f"irldc-session: camera.png not written: {exc}", file=sys.stderr)
    print(f"wrote {figures['reward']}" + (f" and {figures['camera']}" if figures["camera"] else ""))
    return figures
