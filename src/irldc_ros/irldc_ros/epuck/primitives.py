"""The arena's five actions as closed-loop motion primitives (paper §5.3; ALGORITHM.md §12).

Plain Python (no rclpy): the arena body (:mod:`irldc_ros.epuck.arena_body`) feeds
them poses and sends their commands; tests drive pybullet through them
directly.

- :class:`PoseFuser`: the pose between camera fixes. Each ``epuck/pose`` fix
  (stamped with its image's time) is carried forward by the odometry's motion
  since that time: ``pose = fix ⊕ (odom(t_fix)⁻¹ ⊕ odom(now))``. Odometry
  drifts slowly and the camera has latency and gaps, so each covers the
  other's weakness.
- :class:`LocalisationWatchdog`: localisation is lost when no fix arrived for
  ``timeout`` seconds (0.5 s by default); the robot must then stand still.
- :class:`MotionPrimitive`: one action from the pose at its start to the
  target of the nominal model — the centre of the next cell and the heading
  (:meth:`irldc_core.domains.arena.ArenaWorld.state_pose`). It drives to the
  target point (turning on the spot first if the bearing is off), then turns
  to the target heading. Targets are cell centres, so errors do not add up
  over many actions. A blocked move (a wall ahead) and ``stay`` re-centre in
  place. The state the action ended in is read from the pose when it is done,
  not assumed, so failures show in the logged triplets (§7).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple, Optional

from irldc_core.domains.arena import ArenaWorld


class Pose2D(NamedTuple):
    x: float
    y: float
    yaw: float


class Command(NamedTuple):
    v: float          # m/s forward
    w: float          # rad/s counter-clockwise
    done: bool


STOP = Command(0.0, 0.0, True)


def wrap(angle):
    """``angle`` in (−π, π]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def compose(a, b):
    """``a ⊕ b``: the pose ``b`` (given in ``a``'s frame) in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return Pose2D(a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def relative(a, b):
    """``a⁻¹ ⊕ b``: the pose ``b`` seen from ``a``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return Pose2D(c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2]))


class PoseFuser:
    """Camera fixes carried forward by odometry. Times in seconds (the node's clock)."""

    def __init__(self, history=3.0):
        self.history = float(history)
        self._odom = deque()              # (t, Pose2D) in frame odom, increasing t
        self._fix = None                  # (Pose2D in arena, Pose2D odom at the fix)
        self.fix_time = None

    def add_odometry(self, t, pose):
        if self._odom and t < self._odom[-1][0]:
            self._odom.clear()            # the clock jumped back (a restarted simulation)
        self._odom.append((float(t), Pose2D(*pose)))
        while self._odom and self._odom[0][0] < t - self.history:
            self._odom.popleft()

    def add_fix(self, t, pose):
        """A camera fix at time ``t`` (the image's stamp)."""
        self._fix = (Pose2D(*pose), self._odom_at(t))
        self.fix_time = float(t)

    def _odom_at(self, t):
        if not self._odom:
            return None
        if t <= self._odom[0][0]:
            return self._odom[0][1]
        prev = self._odom[0]
        for item in self._odom:
            if item[0] >= t:
                t0, p0 = prev
                t1, p1 = item
                u = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
                return Pose2D(p0.x + u * (p1.x - p0.x), p0.y + u * (p1.y - p0.y),
                              wrap(p0.yaw + u * wrap(p1.yaw - p0.yaw)))
            prev = item
        return self._odom[-1][1]

    def pose(self) -> Optional[Pose2D]:
        """The current pose in frame ``arena``; None before the first fix."""
        if self._fix is None:
            return None
        fix, odom_then = self._fix
        if odom_then is None or not self._odom:
            return fix
        return compose(fix, relative(odom_then, self._odom[-1][1]))

    def forget(self):
        """Drop the fix (localisation lost): no pose until the next one."""
        self._fix, self.fix_time = None, None


class LocalisationWatchdog:
    """Lost when no fix arrived within ``timeout`` seconds (or none ever)."""

    def __init__(self, timeout=0.5):
        if timeout <= 0:
            raise ValueError(f"timeout: must be positive, got {timeout}")
        self.timeout = float(timeout)
        self.last = None

    def feed(self, t):
        self.last = float(t)

    def lost(self, t):
        return self.last is None or t - self.last > self.timeout or t < self.last - 1.0


@dataclass(frozen=True)
class PrimitiveParams:
    """Gains and tolerances of the primitives (e-puck scale)."""
    max_speed: float = 0.10          # m/s (the e-puck tops out near 0.13)
    min_speed: float = 0.01          # m/s: slower than this a stepper stalls the approach
    max_turn: float = 2.5            # rad/s
    min_turn: float = 0.25           # rad/s
    k_speed: float = 2.0             # 1/s, speed per metre of remaining distance
    k_turn: float = 3.0              # 1/s, turn rate per radian of heading error
    position_tolerance: float = 0.004    # m, along the direction of travel
    heading_tolerance: float = math.radians(1.5)
    turn_first: float = math.radians(20)  # turn on the spot while the bearing is off by more
    approach: float = 0.02           # m: closer than this, stop steering and creep along the axis
    timeout: float = 10.0            # s: give up (the action ends where the robot is)


class MotionPrimitive:
    """One action from ``pose`` at time ``t``: call :meth:`update` with fresh poses until done."""

    def __init__(self, world: ArenaWorld, action, pose, t, params=PrimitiveParams()):
        self.world, self.action, self.params = world, int(action), params
        if not 0 <= self.action < world.n_actions:
            raise ValueError(f"action {action}: expected 0..{world.n_actions - 1}")
        self.start_state = world.pose_to_state(*pose)
        self.target_state = int(world.next_state[self.start_state, self.action])
        self.target = Pose2D(*world.state_pose(self.target_state))
        self.started = float(t)
        self.phase = "drive"
        self.timed_out = False

    def update(self, pose, t) -> Command:
        p = self.params
        if self.phase == "done":
            return STOP
        if t - self.started > p.timeout:
            self.phase, self.timed_out = "done", True
            return STOP
        if self.phase == "drive":
            command = self._drive(pose)
            if command is not None:
                return command
            self.phase = "turn"
        error = wrap(self.target.yaw - pose[2])
        if abs(error) <= p.heading_tolerance:
            self.phase = "done"
            return STOP
        return Command(0.0, math.copysign(_clip(p.k_turn * abs(error), p.min_turn, p.max_turn), error), False)

    def _drive(self, pose) -> Optional[Command]:
        p = self.params
        dx, dy = self.target.x - pose[0], self.target.y - pose[1]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        along = c * dx + s * dy
        distance = math.hypot(dx, dy)
        if distance <= p.approach:
            if abs(along) <= p.position_tolerance:
                return None
            return Command(math.copysign(_clip(p.k_speed * abs(along), p.min_speed, p.max_speed), along), 0.0, False)
        bearing = math.atan2(dy, dx)
        reverse = abs(wrap(bearing - pose[2])) > math.pi / 2
        error = wrap(bearing + (math.pi if reverse else 0.0) - pose[2])
        turn = math.copysign(_clip(p.k_turn * abs(error), 0.0, p.max_turn), error)
        if abs(error) > p.turn_first:
            return Command(0.0, math.copysign(max(abs(turn), p.min_turn), error), False)
        speed = _clip(p.k_speed * distance, p.min_speed, p.max_speed) * math.cos(error)
        return Command(-speed if reverse else speed, turn, False)

    @property
    def done(self):
        return self.phase == "done"


def _clip(value, lo, hi):
    return min(max(value, lo), hi)
