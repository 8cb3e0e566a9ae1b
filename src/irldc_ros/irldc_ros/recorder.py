"""The recorder node: a teaching session to a rosbag2 (MCAP by default, sqlite3 on request).

    ros2 run irldc_ros recorder [-o BAG] [-s mcap|sqlite3] [--camera] [--exclude TOPIC ...]

Records the session's topics of the contract (``irldc/*``, ``epuck/pose``,
``cmd_vel``, ``odom``; ``overhead_camera/*`` with ``--camera``) as the
serialised CDR the publishers sent, each with the contract's QoS, stamped with
the node clock at reception (``use_sim_time`` gives sim time). Topics are
relative, so ``-r __ns:=/robot1`` records robot 1; the bag holds the fully
qualified names.

It flushes as it goes (:class:`irldc_ros.bagio.SessionBagWriter`): to the
operating system at once after every ``irldc/experience`` or ``irldc/session``
message (a killed recorder loses none of them), and to the
disk (fsync) every ``flush_period`` seconds with everything else; a killed
recorder leaves a bag readable up to its last flush. SIGINT/SIGTERM take what
DDS still holds, then close the bag properly; a program that spins the node
itself (``irldc-session`` in one process) closes it with :meth:`Recorder.finish`. The files are those Jazzy's
``ros2 bag record`` writes (see :mod:`irldc_ros.bagio`): any ROS 2 tool reads them.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.utilities import remove_ros_args

from irldc_core.failures import command
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import ParameterError, declare

from . import bagio

FLUSH_AT_ONCE = ("irldc/experience", "irldc/session")   # an experience record carries its critique
READER_DEPTH = 100      # deeper than the publishers' keep-last depth: a busy recorder drops nothing


class Recorder(Node):
    prog = "recorder"

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        output = declare(self, "output", "", "bag directory to create; empty: irldc_<UTC time> here",
                         read_only=True)
        storage = declare(self, "storage", "mcap", "rosbag2 storage plugin", choices=bagio.STORAGES,
                          read_only=True)
        camera = declare(self, "camera", False, "also record overhead_camera/image_raw and camera_info",
                         read_only=True)
        exclude = declare(self, "exclude", [""], "relative topic names not to record", read_only=True)
        self.flush_period = declare(self, "flush_period", 1.0, "seconds between flushes of the bag to disk",
                                    lo=0.01, hi=3600.0, read_only=True)
        specs = bagio.SESSION_TOPICS + (bagio.CAMERA_TOPICS if camera else ())
        unknown = sorted(set(e for e in exclude if e) - {s.name for s in specs})
        if unknown:
            raise ParameterError(f"parameter exclude: {', '.join(unknown)} is not a recorded topic")
        specs = [s for s in specs if s.name not in exclude]
        path = output or time.strftime("irldc_%Y_%m_%d-%H_%M_%S", time.gmtime())
        try:
            self.bag = bagio.SessionBagWriter(path, storage)
        except bagio.BagError as exc:
            raise ParameterError(str(exc)) from None

        self.lock = threading.Lock()    # the bag: written by the callbacks, closed by finish() from another thread
        self.diag = Diagnostics(self, hardware_id="rosbag2")
        self.diag.set("bag", str(self.bag.path))
        self.subs = []
        for spec in specs:
            topic = self.resolve_topic_name(spec.name)
            self.bag.add_topic(topic, spec.msgtype, bagio.bag_qos(spec.qos))
            sub = self.create_subscription(bagio.message_class(spec.msgtype), spec.name,
                                           self._callback(topic, spec.name in FLUSH_AT_ONCE),
                                           _reader_qos(spec.qos), raw=True)
            self.subs.append(sub)
        self.bag.flush()                # the topics on disk before any message (outside chunks: no empty chunk)
        self.last_flush = time.monotonic()
        self.timer = self.create_timer(min(self.flush_period, 1.0), self.on_timer)
        self.get_logger().info(f"recording {len(specs)} topics to {self.bag.path} ({storage})")

    def _callback(self, topic, at_once):
        def on_message(raw):
            with self.lock:
                if self.bag.closed:
                    return
                self.bag.write(topic, self.get_clock().now().nanoseconds, raw)
                if at_once:
                    self.bag.flush(sync=False)

        return on_message

    def on_timer(self):
        if time.monotonic() - self.last_flush >= self.flush_period:
            self.flush()

    def flush(self):
        with self.lock:
            if self.bag.closed:
                return
            self.bag.flush(sync=True)
        self.last_flush = time.monotonic()
        self.diag.set("messages", self.bag.message_count())
        for sub in self.subs:
            self.diag.set(sub.topic_name, self.bag.message_count(sub.topic_name))

    def shutdown(self):
        if self.bag.closed:
            return
        self.drain()
        self.close_bag()

    def finish(self, idle=0.3, limit=5.0):
        """Close the bag once nothing has come for ``idle`` seconds (at most ``limit``), while another thread spins
        this node (the caller's executor takes what DDS still holds)."""
        t0 = last = time.monotonic()
        count = self.bag.message_count()
        while time.monotonic() - last < idle and time.monotonic() - t0 < limit:
            time.sleep(0.05)
            if self.bag.message_count() != count:
                count, last = self.bag.message_count(), time.monotonic()
        self.close_bag()

    def close_bag(self):
        with self.lock:
            self.bag.close()
        counts = ", ".join(f"{self.bag.message_count(t)} {t}" for t in self.bag.topics if self.bag.message_count(t))
        self.get_logger().info(f"closed {self.bag.path}: {self.bag.message_count()} messages ({counts or 'none'})")


    def drain(self, idle=0.3, limit=5.0):
        """Take what DDS still holds for us (a stopped session's last messages) before closing."""
        executor = self.executor
        if executor is None:
            return
        t0 = last = time.monotonic()
        count = self.bag.message_count()
        while time.monotonic() - last < idle and time.monotonic() - t0 < limit:
            executor.spin_once(timeout_sec=0.05)
            if self.bag.message_count() != count:
                count, last = self.bag.message_count(), time.monotonic()


def _reader_qos(profile):
    if isinstance(profile, int):
        return QoSProfile(depth=max(profile, READER_DEPTH))
    return QoSProfile(history=profile.history, depth=max(profile.depth, READER_DEPTH),
                      reliability=profile.reliability, durability=profile.durability)


def parser():
    p = argparse.ArgumentParser(prog="recorder", description=(
        "Record an IRLDC teaching session to a rosbag2 (the ros2 bag format; MCAP by default). "
        "Also takes --ros-args (-p output:=..., -r __ns:=/robot1)."))
    p.add_argument("-o", "--output", help="bag directory to create (default: irldc_<UTC time>)")
    p.add_argument("-s", "--storage", choices=bagio.STORAGES, help="storage plugin (default: mcap)")
    p.add_argument("--camera", action="store_true", help="also record the overhead camera")
    p.add_argument("--exclude", nargs="+", metavar="TOPIC", help="relative topic names not to record")
    p.add_argument("--flush-period", type=float, metavar="SECONDS", help="seconds between flushes (default: 1)")
    return p


@command("recorder")
def main(args=None):
    argv = sys.argv if args is None else args
    opts = parser().parse_args(remove_ros_args(argv)[1:])
    # The flags as parameter overrides (they win over --ros-args), not as "-p name:=value": that is parsed as
    # YAML, and a bag named "run #3" would become "run".
    overrides = [Parameter(name, value=value) for name, value in (
        ("output", opts.output), ("storage", opts.storage), ("camera", True if opts.camera else None),
        ("exclude", list(opts.exclude) if opts.exclude else None),
        ("flush_period", None if opts.flush_period is None else float(opts.flush_period))) if value is not None]

    class FlaggedRecorder(Recorder):
        def __init__(self, **kwargs):
            super().__init__(parameter_overrides=overrides, **kwargs)

    return run_node(FlaggedRecorder if overrides else Recorder, list(argv))


if __name__ == "__main__":
    sys.exit(main())
