"""The learner's body in the e-puck arena (``domain_mode: epuck``).

It follows the body interface of :mod:`irldc_ros.bodies` (``n_states``,
``n_actions``, ``reset``, ``state``, ``execute``, ``poll``, ``stop``,
``is_terminal``, ``describe``) and drives a real or simulated e-puck through
ROS: ``epuck/pose`` (the tracker) and ``odom`` in, ``cmd_vel`` out.

A timer on the node's clock (so ``use_sim_time`` holds) runs the state
machine at ``control_rate``:

- *idle*: nothing to do; ``state()`` is the discrete state of the fused pose
  (:class:`~epuck_sim.primitives.PoseFuser`), or None while localisation is
  lost.
- *running*: ``execute(action)`` started a
  :class:`~epuck_sim.primitives.MotionPrimitive`; every tick sends its
  Twist. When it is done the wheels are stopped, the state is read from the
  pose and ``poll()`` returns it once.
- *lost*: no ``epuck/pose`` for ``lost_timeout`` s (0.5 s): a zero Twist at
  once and on every tick, the primitive's clock paused; it resumes where it
  was when poses return. ``state()`` and ``poll()`` return None meanwhile, so
  the learner waits.

``reset()`` cannot teleport a robot: an episode starts where the robot stands
(the state of the current pose, None if it is not localised yet).
"""

from __future__ import annotations

import math
from typing import Optional

from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry

from irldc_core.domains.arena import ArenaWorld

from . import ros_common as rc
from .primitives import LocalisationWatchdog, MotionPrimitive, PoseFuser, PrimitiveParams


def _seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class ArenaBody:
    def __init__(self, node, world: ArenaWorld, rng=None, *, control_rate=20.0, lost_timeout=0.5,
                 params=PrimitiveParams()):
        self.node, self.world, self.params = node, world, params
        self.n_states, self.n_actions = world.n_states, world.n_actions
        self.fuser = PoseFuser()
        self.watchdog = LocalisationWatchdog(lost_timeout)
        self.primitive: Optional[MotionPrimitive] = None
        self.pending_action: Optional[int] = None
        self.result: Optional[int] = None
        self.was_lost = True
        self.lost_latched = False
        self.counters = {"poses": 0, "poses rejected": 0, "localisation lost": 0, "actions": 0,
                         "actions timed out": 0}
        self.pub_cmd = node.create_publisher(Twist, rc.CMD_VEL, rc.RELIABLE_10)
        node.create_subscription(PoseStamped, rc.POSE, self.on_pose, rc.SENSOR)
        node.create_subscription(Odometry, rc.ODOM, self.on_odom, rc.SENSOR)
        self.timer = node.create_timer(1.0 / control_rate, self.on_control)
        # Re-armed by every pose: fires exactly lost_timeout after the last one, not on the next
        # control tick, so the robot stops within lost_timeout (plus one clock tick) of losing sight.
        self.lost_timer = node.create_timer(lost_timeout, self.on_lost)

    def now(self):
        return self.node.get_clock().now().nanoseconds * 1e-9

    # ---- inputs
    def on_pose(self, msg):
        p, q = msg.pose.position, msg.pose.orientation
        values = (p.x, p.y, q.x, q.y, q.z, q.w)
        if msg.header.frame_id != rc.ARENA_FRAME or not all(math.isfinite(v) for v in values):
            self.counters["poses rejected"] += 1
            self.node.get_logger().warning(f"rejected {rc.POSE}: frame {msg.header.frame_id!r}, "
                                           f"values {values} (frame 'arena', finite values expected)")
            return
        self.fuser.add_fix(_seconds(msg.header.stamp), (p.x, p.y, rc.quaternion_yaw(q)))
        self.watchdog.feed(self.now())
        self.lost_timer.reset()
        self.lost_latched = False
        self.counters["poses"] += 1

    def on_odom(self, msg):
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if all(math.isfinite(v) for v in (p.x, p.y, q.z, q.w)):
            self.fuser.add_odometry(_seconds(msg.header.stamp), (p.x, p.y, rc.quaternion_yaw(q)))

    # ---- the body interface (irldc_ros.bodies)
    def localised(self):
        return not self.lost_latched and not self.watchdog.lost(self.now()) and self.fuser.pose() is not None

    def state(self) -> Optional[int]:
        if not self.localised():
            return None
        try:
            return self.world.pose_to_state(*self.fuser.pose())
        except ValueError:
            return None

    def reset(self) -> Optional[int]:
        self.stop()
        return self.state()

    def execute(self, action):
        if self.primitive is not None or self.pending_action is not None:
            raise RuntimeError("ArenaBody.execute while an action is still running")
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action {action}: expected 0..{self.n_actions - 1}")
        self.pending_action, self.result = int(action), None

    def poll(self) -> Optional[int]:
        result, self.result = self.result, None
        return result

    def stop(self):
        self.primitive, self.pending_action, self.result = None, None, None
        self.pub_cmd.publish(Twist())

    def is_terminal(self, state):
        return self.world.is_terminal(state)

    def describe(self, state, action=None):
        return self.world.describe(state, action)

    @property
    def busy(self):
        return self.primitive is not None or self.pending_action is not None

    # ---- the state machine
    def on_lost(self):
        self.lost_latched = True
        if self.busy:
            self.pub_cmd.publish(Twist())

    def on_control(self):
        t = self.now()
        lost = not self.localised()
        if lost != self.was_lost:
            self.was_lost = lost
            if lost:
                self.counters["localisation lost"] += 1
                self.node.get_logger().warning(f"localisation lost (no {rc.POSE} for "
                                               f"{self.watchdog.timeout:g} s): robot stopped, waiting")
            else:
                self.node.get_logger().info("localisation back")
        if lost:
            if self.busy:
                self.pub_cmd.publish(Twist())
                if self.primitive is not None:
                    self.primitive.started += self.timer.timer_period_ns * 1e-9   # pause its timeout
            return
        pose = self.fuser.pose()
        if self.pending_action is not None:
            try:
                self.primitive = MotionPrimitive(self.world, self.pending_action, pose, t, self.params)
            except ValueError as exc:        # off the arena: the action cannot start
                self.node.get_logger().error(f"cannot start action {self.pending_action}: {exc}")
                self.pending_action = None
                return
            self.pending_action = None
            self.counters["actions"] += 1
        if self.primitive is None:
            return
        command = self.primitive.update(pose, t)
        twist = Twist()
        twist.linear.x, twist.angular.z = float(command.v), float(command.w)
        self.pub_cmd.publish(twist)
        if command.done:
            if self.primitive.timed_out:
                self.counters["actions timed out"] += 1
                self.node.get_logger().warning(f"action {self.primitive.action} timed out at "
                                               f"{self.world.describe(self.primitive.start_state)}")
            self.primitive = None
            self.result = self.state()
