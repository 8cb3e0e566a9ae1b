"""The learner's body in the e-puck arena (``domain_mode: epuck``).

It follows the body interface of :mod:`irldc_ros.bodies` (``n_states``,
``n_actions``, ``reset``, ``state``, ``execute``, ``poll``, ``stop``,
``is_terminal``, ``describe``) and drives a real or simulated e-puck through
ROS: ``epuck/pose`` (the tracker) and ``odom`` in, ``cmd_vel`` out.

A timer on the node's clock (so ``use_sim_time`` holds) runs the state
machine at ``control_rate``:

- *idle*: nothing to do; ``state()`` is the discrete state of the fused pose
  (:class:`~irldc_ros.epuck.primitives.PoseFuser`), or None while localisation is
  lost.
- *running*: ``execute(action)`` started a
  :class:`~irldc_ros.epuck.primitives.MotionPrimitive`; every tick sends its
  Twist. When it is done the wheels are stopped, the state is read from the
  pose and ``poll()`` returns it once.
- *lost*: no ``epuck/pose`` for ``lost_timeout`` s (0.5 s): a zero Twist at
  once and on every tick, the primitive's clock paused; it resumes where it
  was when poses return. ``state()`` and ``poll()`` return None meanwhile, so
  the learner waits.
- *unseen*: a running action that has had no pose for ``pose_timeout`` s
  (10 s, :data:`POSE_TIMEOUT`; counted from the later of its start and the
  last pose) ends, with a warning: ``poll()`` returns where the robot was
  last known (the state of the last fix carried forward by odometry), else
  the state the action started in. Ten seconds outlast a hand over the arena
  or a camera that drops frames for a while (the learner just waits), and are
  the primitive's own timeout, counted while it is localised. An action that cannot start (the pose is on the margin around the
  arena, not in a cell) ends at once in the state it was asked in. Either
  way ``observed`` is False: the next state was not seen (the transition
  collector does not log it).

Inputs are range-checked where they enter (:mod:`irldc_ros.epuck.inputs`): an
``epuck/pose`` off the arena by more than ``pose_margin`` (0.10 m), with a
quaternion that is not a unit one, or not finite, is refused (no fix, so it
cannot keep the robot localised), as is an ``odom`` out of range; each
refusal is counted in ``counters`` (``rejected <topic> <reason>``) with one
warning per period (:class:`irldc_ros_base.diagnostics.Refusals`).

``reset()`` cannot teleport a robot by itself: without ``respawn_service`` an
episode starts where the robot stands (the state of the current pose, None if
it is not localised yet). With ``respawn_service`` (a std_srvs/Trigger; the
simulator's ``sim/respawn``, or on a real robot a node that asks a person to
put the robot back) ``reset()`` calls it and ``state()`` is None until a pose
taken after the robot was put down arrives; the reply's message may be JSON
with the simulated ``time`` of the placement, else the time of the reply is
used. A service that does not answer within ``respawn_timeout`` seconds is
given up on (a warning): the episode starts where the robot stands.
"""

from __future__ import annotations

import json
from typing import Optional

from geometry_msgs.msg import Twist
from std_srvs.srv import Trigger

from irldc_core.domains.arena import ArenaWorld
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import Refusals

from .inputs import POSE_MARGIN, ArenaBounds, InputError, check_arena_pose, check_odometry
from .primitives import LocalisationWatchdog, MotionPrimitive, PoseFuser, PrimitiveParams

REFUSAL_PERIOD = 5.0        # s between two warnings for one topic and reason (a pose stream at 30 Hz)
POSE_TIMEOUT = 10.0         # s without a pose before a running action is ended where the robot was last known


def body_rejection_keys(topic, reason):
    """The body's refusal counters. Not ``rejected total``: the learner copies ``counters`` into its own
    diagnostics, whose total is its own."""
    return f"rejected {topic}", f"rejected {topic} {reason}"


class ArenaBody:
    def __init__(self, node, world: ArenaWorld, rng=None, *, control_rate=20.0, lost_timeout=0.5,
                 params=PrimitiveParams(), respawn_service="", respawn_timeout=10.0, pose_timeout=POSE_TIMEOUT,
                 pose_margin=POSE_MARGIN):
        if not pose_timeout > 0:
            raise ValueError(f"pose_timeout: must be positive, got {pose_timeout}")
        self.node, self.world, self.params = node, world, params
        self.n_states, self.n_actions = world.n_states, world.n_actions
        self.bounds = ArenaBounds.of(world, pose_margin)
        self.fuser = PoseFuser()
        self.watchdog = LocalisationWatchdog(lost_timeout)
        self.pose_timeout = float(pose_timeout)
        self.primitive: Optional[MotionPrimitive] = None
        self.pending_action: Optional[int] = None
        self.result: Optional[int] = None
        self.observed = True              # whether the last result was read from a pose at the action's end
        self.last_state: Optional[int] = None     # the last state the pose gave
        self.action_from: Optional[int] = None    # the state the running action was asked in
        self.action_since = 0.0                   # when it was asked
        self.was_lost = True
        self.lost_latched = False
        self.counters = {"poses": 0, f"rejected {topics.POSE.name}": 0, f"rejected {topics.ODOM.name}": 0,
                         "localisation lost": 0, "actions": 0, "actions timed out": 0,
                         "actions ended without a pose": 0, "actions not started": 0, "respawns": 0}
        self.refuse = Refusals(node.get_logger(), self.count, keys=body_rejection_keys, period=REFUSAL_PERIOD)
        self.respawn_client = node.create_client(Trigger, respawn_service) if respawn_service else None
        self.respawn_timeout = float(respawn_timeout)
        self.respawn_since = None        # time reset() asked for a respawn; None when not respawning
        self.respawn_future = None
        self.respawned_at = None         # poses stamped after this show the robot where it was put
        self.pub_cmd = topics.publisher(node, topics.CMD_VEL)
        topics.subscription(node, topics.POSE, self.on_pose)
        topics.subscription(node, topics.ODOM, self.on_odom)
        self.timer = node.create_timer(1.0 / control_rate, self.on_control)
        # Re-armed by every pose: fires exactly lost_timeout after the last one, not on the next
        # control tick, so the robot stops within lost_timeout (plus one clock tick) of losing sight.
        self.lost_timer = node.create_timer(lost_timeout, self.on_lost)

    def now(self):
        return self.node.get_clock().now().nanoseconds * 1e-9

    def count(self, key):
        self.counters[key] = self.counters.get(key, 0) + 1

    # ---- inputs
    def on_pose(self, msg):
        try:
            fix = check_arena_pose(msg, self.bounds, topics.POSE.name)
        except InputError as exc:
            self.refuse(topics.POSE.name, exc)
            return
        if self.respawn_since is not None:
            if self.respawned_at is None or fix.t <= self.respawned_at:
                return                    # taken before the robot was put down: not where it is now
            self.respawn_since = self.respawned_at = None
        self.fuser.add_fix(fix.t, fix[1:])
        self.watchdog.feed(self.now())
        self.lost_timer.reset()
        self.lost_latched = False
        self.counters["poses"] += 1

    def on_odom(self, msg):
        try:
            odom = check_odometry(msg, topics.ODOM.name)
        except InputError as exc:
            self.refuse(topics.ODOM.name, exc)
            return
        self.fuser.add_odometry(odom.t, odom[1:])

    # ---- the body interface (irldc_ros.bodies)
    def localised(self):
        return self.respawn_since is None and not self.lost_latched and not self.watchdog.lost(self.now()) and self.fuser.pose() is not None

    def state(self) -> Optional[int]:
        if not self.localised():
            return None
        try:
            self.last_state = self.world.pose_to_state(*self.fuser.pose())
        except ValueError:
            return None
        return self.last_state

    def reset(self) -> Optional[int]:
        self.stop()
        if self.respawn_client is not None:
            self.respawn_since, self.respawn_future, self.respawned_at = self.now(), None, None
        return self.state()

    def execute(self, action):
        if self.primitive is not None or self.pending_action is not None:
            raise RuntimeError("ArenaBody.execute while an action is still running")
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action {action}: expected 0..{self.n_actions - 1}")
        here = self.state()
        if here is None and self.last_state is None:
            raise RuntimeError("ArenaBody.execute before the robot was ever localised")
        self.pending_action, self.result = int(action), None
        self.action_from = self.last_state if here is None else here
        self.action_since = self.now()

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
    def respawn_step(self, t):
        if self.respawn_future is None:
            if self.respawn_client.service_is_ready():
                self.respawn_future = self.respawn_client.call_async(Trigger.Request())
            elif t - self.respawn_since > self.respawn_timeout:
                self.give_up_respawn(f"no {self.respawn_client.srv_name} service")
            return
        if not self.respawn_future.done():
            if t - self.respawn_since > self.respawn_timeout:
                self.give_up_respawn(f"{self.respawn_client.srv_name} did not answer")
            return
        if self.respawned_at is None:
            reply = self.respawn_future.result()
            if reply is None or not reply.success:
                self.give_up_respawn(f"{self.respawn_client.srv_name} failed: "
                                     f"{getattr(reply, 'message', 'no reply')}")
                return
            try:
                self.respawned_at = float(json.loads(reply.message)["time"])
            except (ValueError, KeyError, TypeError):
                self.respawned_at = t
            if not abs(self.respawned_at - t) <= self.respawn_timeout:   # NaN, or a time it cannot be
                self.respawned_at = t
            self.counters["respawns"] += 1
            self.fuser.forget()
        elif t - self.respawned_at > self.respawn_timeout:
            self.give_up_respawn("no pose since the robot was put down")

    def give_up_respawn(self, why):
        self.node.get_logger().warning(f"respawn given up ({why}): the episode starts where the robot stands")
        self.respawn_since = self.respawn_future = self.respawned_at = None

    def on_lost(self):
        self.lost_latched = True
        if self.busy:
            self.pub_cmd.publish(Twist())

    def on_control(self):
        t = self.now()
        if self.respawn_since is not None:
            self.respawn_step(t)
            return
        lost = not self.localised()
        if lost != self.was_lost:
            self.was_lost = lost
            if lost:
                self.counters["localisation lost"] += 1
                self.node.get_logger().warning(f"localisation lost (no {topics.POSE.name} for "
                                               f"{self.watchdog.timeout:g} s): robot stopped, waiting")
            else:
                self.node.get_logger().info("localisation back")
        if lost:
            if self.busy:
                self.pub_cmd.publish(Twist())
                if self.primitive is not None:
                    self.primitive.started += self.timer.timer_period_ns * 1e-9   # pause its timeout
                waited = self.unseen_for(t)
                if waited > self.pose_timeout:
                    self.end_unseen(waited)
            return
        pose = self.fuser.pose()
        if self.pending_action is not None:
            try:
                self.primitive = MotionPrimitive(self.world, self.pending_action, pose, t, self.params)
            except ValueError as exc:        # on the margin around the arena, in no cell: it cannot start
                self.counters["actions not started"] += 1
                self.node.get_logger().warning(f"cannot start action {self.pending_action}: {exc}; it ends "
                                               f"where it was asked, {self.world.describe(self.action_from)}")
                self.pending_action = None
                self.result, self.observed = self.action_from, False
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
            here = self.state()
            self.result, self.observed = (self.last_known(), False) if here is None else (here, True)
            self.primitive = None

    def unseen_for(self, t):
        """Seconds the running action has gone without a pose: since the later of its start and the last pose."""
        if t < self.action_since:         # the clock jumped back (a restarted simulation): count from now
            self.action_since = t
        last = self.watchdog.last
        return t - (self.action_since if last is None or last > t else max(last, self.action_since))

    def last_known(self) -> int:
        """Where the robot was last known: the state of the last fix carried forward by odometry, else the
        state the running action started in (or was asked in)."""
        pose = self.fuser.pose()
        if pose is not None:
            try:
                return self.world.pose_to_state(*pose)
            except ValueError:
                pass
        return self.primitive.start_state if self.primitive is not None else self.action_from

    def end_unseen(self, waited):
        """End the running action without a pose (``pose_timeout``): it ends where the robot was last known."""
        action = self.primitive.action if self.primitive is not None else self.pending_action
        self.result, self.observed = self.last_known(), False
        self.primitive = self.pending_action = None
        self.pub_cmd.publish(Twist())
        self.counters["actions ended without a pose"] += 1
        self.node.get_logger().warning(
            f"action {action} ended without a pose: no {topics.POSE.name} for {waited:.1f} s (pose_timeout "
            f"{self.pose_timeout:g} s); it ends where the robot was last known, {self.world.describe(self.result)}")
