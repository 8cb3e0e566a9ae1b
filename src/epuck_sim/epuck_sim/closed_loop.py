"""The whole perception–control loop in one process, without ROS.

Camera frames rendered by :class:`~epuck_sim.simulation.ArenaSim`, poses from
:mod:`irldc_ros.epuck.tracking`, fused with odometry and turned into wheel commands
by :mod:`irldc_ros.epuck.primitives` — the same chain the ``sim`` and ``tracker``
nodes and the arena body run over DDS, at the same rates, in lockstep. For
tests, benchmarks and offline collection of ``(state, action, next_state)``
triplets (ALGORITHM.md §7).
"""

from __future__ import annotations

from typing import NamedTuple, Optional

from irldc_ros.epuck import tracking
from irldc_ros.epuck.primitives import LocalisationWatchdog, MotionPrimitive, PoseFuser, PrimitiveParams
from irldc_ros.epuck.robot import MARKER_HEIGHT


class Outcome(NamedTuple):
    state: int
    action: int
    next_state: Optional[int]      # None if the robot was lost at the end
    duration: float                # s of simulated time
    timed_out: bool


class ClosedLoop:
    """Drive ``sim`` through primitives with the camera at ``camera_rate`` and control at ``control_rate``."""

    def __init__(self, sim, *, camera_rate=30.0, control_rate=20.0, params=PrimitiveParams(),
                 marker_height=MARKER_HEIGHT, on_frame=None):
        self.sim, self.world, self.params = sim, sim.world, params
        self.control_period = 1.0 / control_rate
        self.camera_period = 1.0 / camera_rate
        self.marker_height = marker_height
        self.on_frame = on_frame          # on_frame(rgb, pose or None) after each camera frame
        self.fuser = PoseFuser()
        self.watchdog = LocalisationWatchdog()
        self.calibration = tracking.calibrate(sim.render(), sim.camera.K, (self.world.width, self.world.height))
        self._next_frame = sim.time
        self.frames = self.misses = 0

    def _sense(self):
        t = self.sim.time
        self.fuser.add_odometry(t, self.sim.odometry()[:3])
        if t + 1e-9 >= self._next_frame:
            self._next_frame += self.camera_period
            self.frames += 1
            rgb = self.sim.render()
            pose = tracking.estimate_pose(rgb, self.calibration, self.marker_height)
            if self.on_frame is not None:
                self.on_frame(rgb, pose)
            if pose is None:
                self.misses += 1
            else:
                self.fuser.add_fix(t, pose)
                self.watchdog.feed(t)

    def pose(self):
        self._sense()
        return self.fuser.pose()

    def execute(self, action) -> Outcome:
        """Run one primitive to its end; the next state is read from the tracked pose."""
        pose = self.pose()
        if pose is None:
            raise tracking.TrackingError("the robot is not seen: cannot start an action")
        t0 = self.sim.time
        primitive = MotionPrimitive(self.world, action, pose, t0, self.params)
        while True:
            pose = self.pose()
            if self.watchdog.lost(self.sim.time) or pose is None:
                self.sim.command(0.0, 0.0)
            else:
                command = primitive.update(pose, self.sim.time)
                self.sim.command(command.v, command.w)
                if command.done:
                    break
            if self.sim.time - t0 > 2 * self.params.timeout:
                break
            self.sim.step(self.control_period)
        self.sim.command(0.0, 0.0)
        self.sim.step(self.control_period)        # let the wheels stop before the state is read
        pose = self.pose()
        try:
            next_state = None if pose is None else self.world.pose_to_state(*pose)
        except ValueError:
            next_state = None
        return Outcome(primitive.start_state, int(action), next_state, self.sim.time - t0, primitive.timed_out)
