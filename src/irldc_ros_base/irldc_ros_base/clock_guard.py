"""A node's clock under a hostile ``/clock``: never negative, never backwards for the node's own waits.

Two parts, one job (issue 29, "Time"):

- :func:`guard_sim_time` wraps the node's ``/clock`` subscription (rclpy's TimeSource) so that a clock
  message rclpy cannot take — a negative time, nanoseconds past a second — is refused and counted
  (``rejected clock <reason>``) instead of raising out of the executor and ending the node; a clock that
  jumps back is let through (that is what the publisher says the time is) and warned about, with its
  count, once a second at most (two simulators on one domain make it run back and forth).
- :class:`SteadyTime` turns a node's clock into a timeline that never runs back: the node's windows
  and timeouts are measured on it, so a jump back of 1000 s neither holds a critique window open for
  1000 s nor closes every one at once; the jump is absorbed (the timeline goes on from where it was).
  A clock that stands still while wall time passes is said once (a paused simulator), then again once
  it moves.
"""

from __future__ import annotations

import time

from .diagnostics import Refusals

JUMP = 0.5            # s: a clock that goes back by more than this has jumped (not jitter)
STALL = 5.0           # s of wall time with the clock standing still before it is said


class SteadyTime:
    """``steady(raw_seconds)`` → seconds that never decrease; ``warn(text)`` says jumps and stalls."""

    def __init__(self, warn, *, jump=JUMP, stall=STALL, wall=time.monotonic):
        self.warn, self.jump, self.stall, self.wall = warn, jump, stall, wall
        self.offset = 0.0
        self.last_raw = None
        self.last = None
        self.jumps = 0
        self.still_since = None       # wall time the raw clock was last seen to move
        self.said_still = False

    def __call__(self, raw: float) -> float:
        wall = self.wall()
        if self.last_raw is not None and raw < self.last_raw - self.jump:
            self.jumps += 1
            self.offset += self.last - (raw + self.offset)        # go on from where the timeline was
            self.warn(f"the clock jumped back by {self.last_raw - raw:.3g} s (from {self.last_raw:.3f} to "
                      f"{raw:.3f}; {self.jumps} jump(s) so far): windows and timeouts go on from where they were")
        if self.last_raw is None or raw != self.last_raw:
            if self.said_still:
                self.warn("the clock moves again")
            self.still_since, self.said_still = wall, False
        elif not self.said_still and wall - self.still_since >= self.stall:
            self.said_still = True
            self.warn(f"the clock has stood still at {raw:.3f} s for {wall - self.still_since:.0f} s of wall time "
                      "(a paused simulator?): nothing that waits on it moves")
        self.last_raw = raw
        self.last = max(raw + self.offset, self.last if self.last is not None else raw + self.offset)
        return self.last


def clock_problem(msg):
    """Why rclpy cannot take this ``rosgraph_msgs/Clock`` (a reason for :class:`Refusals`), or None."""
    t = msg.clock
    if t.sec < 0:
        return "negative_time"
    if not 0 <= t.nanosec < 1_000_000_000:
        return "bad_nanoseconds"
    return None


class _Problem(ValueError):
    def __init__(self, reason, text):
        super().__init__(text)
        self.reason = reason


def guard_sim_time(node, count, logger=None, publish=None):
    """Wrap ``node``'s ``/clock`` subscription (when it uses sim time): refuse what rclpy cannot take
    (:func:`clock_problem`), counted with ``count(key)`` (and ``publish()`` at a warning: a node's timers on
    that clock may stand still); warn of a clock running back, throttled, and of a second publisher of it
(once each). Returns True when a subscription
    was guarded."""
    source = getattr(node, "_time_source", None)          # rclpy's TimeSource (rclpy 7, Jazzy)
    sub = getattr(source, "_clock_sub", None)
    if sub is None:
        return False
    logger = logger or node.get_logger()
    refuse = Refusals(logger, count, publish=publish)
    ran_back = Refusals(logger, count, keys=lambda topic, reason: ("clock ran back",),   # let through, said
                        publish=publish)
    original = sub.callback
    last = [None]
    said_publishers = [1]               # the most /clock publishers said so far (one is the simulator)

    def publishers_said():
        """Two simulators (or a bag player beside one) on a domain: their clocks interleave; said once each."""
        infos = node.get_publishers_info_by_topic(node.resolve_topic_name("/clock"))
        if len(infos) > said_publishers[0]:
            said_publishers[0] = len(infos)
            names = ", ".join(sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos))
            logger.warning(f"/clock has {len(infos)} publishers ({names}): their times interleave and this "
                           "node's clock jumps between them; run one simulator (or player) per ROS_DOMAIN_ID")
            count("clock publishers")

    def guarded(msg):
        reason = clock_problem(msg)
        if reason is not None:
            refuse("clock", _Problem(reason, f"clock: {msg.clock.sec} s {msg.clock.nanosec} ns is not a time "
                                             "rclpy can take"))
            return
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        if last[0] is None:
            publishers_said()
        if last[0] is not None and t < last[0] - JUMP:
            publishers_said()
            ran_back("clock", _Problem("ran_back", f"clock: {t:.3f} s after {last[0]:.3f} s (a second clock "
                                                   "publisher on this domain, or a restarted simulator?)"))
        last[0] = t
        original(msg)

    sub.callback = guarded
    return True
