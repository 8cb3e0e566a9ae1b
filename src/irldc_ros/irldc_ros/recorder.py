"""The recorder node: a teaching session (or any topics) to a rosbag2 (MCAP by default, sqlite3 on request).

    ros2 run irldc_ros recorder [-o BAG] [-s mcap|sqlite3] [--camera] [--exclude TOPIC ...]
                                [--topics TOPIC ...] [--all]

Records the session's topics of the contract (``irldc/*``, ``epuck/pose``, ``cmd_vel``, ``odom``;
``overhead_camera/*`` with ``--camera``), also ``--topics`` outside the contract and, with ``--all``,
every topic on the graph (as ``ros2 bag record -a``: not hidden ones, not service-event or action topics,
not a type that is not installed here: each skipped with one line). Messages are stored as the
serialised CDR the publishers sent, stamped with the node clock at reception (``use_sim_time`` gives
sim time). Topics are relative, so ``-r __ns:=/robot1`` records robot 1; the bag holds the fully
qualified names.

QoS as Jazzy's ``ros2 bag record`` adapts it (:func:`irldc_ros.bag_qos.adapt_request_to_offers`): the
subscription matches every publisher offering, whatever it offers — reliable only if all are,
transient local only if all are — and the bag stores each publisher's offered profile. Unlike Jazzy,
it re-adapts as publishers come and go (every ``discovery_period`` s): a new subscription with the new
request, the old one kept for :data:`OVERLAP` s, a message both deliver stored once (its publisher's
sequence number and source time). A contract topic is subscribed from the start with the contract's
QoS, so the session's first messages are not waited for.

It flushes as it goes (:class:`irldc_ros.bagio.SessionBagWriter`): to the operating system at once after
every ``irldc/experience`` or ``irldc/session`` message (a killed recorder loses none of them), and to
the disk (fsync) every ``flush_period`` seconds with everything else; a killed recorder leaves a bag
readable up to its last flush. SIGINT/SIGTERM take what DDS still holds, then close the bag properly;
a program that spins the node itself (``irldc-session`` in one process) closes it with
:meth:`Recorder.finish`. The files are those Jazzy's ``ros2 bag record`` writes (see
:mod:`irldc_ros.bag_write`): any ROS 2 tool reads them.
"""

from __future__ import annotations

import argparse
import collections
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

from . import bag_qos, bagio

FLUSH_AT_ONCE = ("irldc/experience", "irldc/session")   # an experience record carries its critique
READER_DEPTH = bag_qos.READER_DEPTH
OVERLAP = 1.0           # seconds an outdated subscription is kept beside its replacement
SEEN = 4096             # per topic, the messages remembered to store a message both subscriptions deliver once


class _Track:
    """One recorded topic: its subscriptions (the current one last), the request, the publishers' offers."""

    def __init__(self, topic, msgtype, at_once, history):
        self.topic, self.msgtype, self.at_once, self.history = topic, msgtype, at_once, history
        self.subs = []                       # [(subscription, retire at monotonic time or None)]
        self.request = None
        self.offers = {}                     # publisher gid -> Qos, in the order they were first seen
        self.seen = collections.OrderedDict()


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
        exclude = declare(self, "exclude", [""], "topic names not to record (relative or fully qualified)",
                          read_only=True)
        extra = declare(self, "topics", [""], "topics outside the contract to record too (relative or fully "
                        "qualified), each once a publisher is seen", read_only=True)
        self.record_all = declare(self, "all", False, "record every topic on the graph (as ros2 bag record -a)",
                                  read_only=True)
        self.flush_period = declare(self, "flush_period", 1.0, "seconds between flushes of the bag to disk",
                                    lo=0.01, hi=3600.0, read_only=True)
        self.discovery_period = declare(self, "discovery_period", 0.1, "seconds between looks at the graph for "
                                        "publishers (new topics, QoS offers)", lo=0.01, hi=60.0, read_only=True)
        specs = bagio.SESSION_TOPICS + (bagio.CAMERA_TOPICS if camera else ())
        self.excluded = {self.resolve_topic_name(e) for e in exclude if e}
        known = {self.resolve_topic_name(s.name) for s in specs}
        unknown = sorted(e for e in exclude if e and self.resolve_topic_name(e) not in known
                         and not (self.record_all or any(extra)))
        if unknown:
            raise ParameterError(f"parameter exclude: {', '.join(unknown)} is not a recorded topic")
        self.wanted = {self.resolve_topic_name(t) for t in extra if t} - self.excluded
        specs = [s for s in specs if self.resolve_topic_name(s.name) not in self.excluded]
        path = output or time.strftime("irldc_%Y_%m_%d-%H_%M_%S", time.gmtime())
        try:
            self.bag = bagio.SessionBagWriter(path, storage)
        except bagio.BagError as exc:
            raise ParameterError(str(exc)) from None

        self.lock = threading.Lock()    # the bag: written by the callbacks, closed by finish() from another thread
        self.diag = Diagnostics(self, hardware_id="rosbag2")
        self.diag.set("bag", str(self.bag.path))
        self.tracks = {}
        self.skipped = set()
        for spec in specs:
            self._track(self.resolve_topic_name(spec.name), spec.msgtype, spec.name in FLUSH_AT_ONCE,
                        QoSProfile(depth=spec.qos) if isinstance(spec.qos, int) else spec.qos)
        self.bag.flush()                # the topics on disk before any message
        self.last_flush = time.monotonic()
        self.timer = self.create_timer(min(self.flush_period, 1.0), self.on_timer)
        self.discovery = self.create_timer(self.discovery_period, self.discover)
        self.discover()
        more = " and every topic on the graph" if self.record_all else (
            f" and {len(self.wanted)} more once published" if self.wanted else "")
        self.get_logger().info(f"recording {len(specs)} topics{more} to {self.bag.path} ({storage})")

    @property
    def subs(self):
        return [subs[-1][0] for subs in (t.subs for t in self.tracks.values()) if subs]

    def _track(self, topic, msgtype, at_once=False, contract_qos=None):
        track = self.tracks[topic] = _Track(topic, msgtype, at_once, contract_qos)
        self.bag.add_topic(topic, msgtype, [])
        if contract_qos is not None:        # the contract's request until publishers are seen
            self._subscribe(track, bag_qos.adapt_request_to_offers([contract_qos], contract_qos))
        return track

    def _subscribe(self, track, request):
        now = time.monotonic()
        for i, (sub, retire) in enumerate(track.subs):
            if retire is None:
                track.subs[i] = (sub, now + OVERLAP)
        sub = self.create_subscription(bagio.message_class(bagio.normal_type(track.msgtype)), track.topic,
                                       self._callback(track), request, raw=True)
        track.subs.append((sub, None))
        track.request = request

    def discover(self):
        """New topics to record (``--topics``, ``--all``), new publishers' offers, re-adapted requests."""
        now = time.monotonic()
        if self.record_all or self.wanted - set(self.tracks):
            for topic, types in self.get_topic_names_and_types():
                if topic in self.tracks or topic in self.excluded or topic in self.skipped:
                    continue
                if not (self.record_all and not any(part.startswith("_") for part in topic.split("/"))
                        or topic in self.wanted):
                    continue
                why = bagio.skip_reason(topic, types[0]) if len(types) == 1 else f"it has {len(types)} types"
                if why is not None:
                    self.skipped.add(topic)
                    self.get_logger().warning(f"not recording {topic}: {why}")
                    continue
                with self.lock:
                    if not self.bag.closed:
                        self._track(topic, types[0])
        for track in list(self.tracks.values()):
            for sub, retire in [s for s in track.subs if s[1] is not None and s[1] <= now]:
                self.destroy_subscription(sub)
                track.subs.remove((sub, retire))
            infos = self._note_offers(track)
            if not infos:
                continue
            request = bag_qos.adapt_request_to_offers([i.qos_profile for i in infos], track.history)
            if track.request is None or _policies(request) != _policies(track.request):
                for warning in bag_qos.mixed_offers(track.topic, [i.qos_profile for i in infos]):
                    self.get_logger().warning(warning)
                if track.request is not None:
                    self.get_logger().info(f"{track.topic}: re-subscribing {_said(request)} for its "
                                           f"{len(infos)} publishers (was {_said(track.request)})")
                self._subscribe(track, request)

    def _note_offers(self, track):
        """The topic's publishers now; each one's offer added to what the bag stores."""
        infos = self.get_publishers_info_by_topic(track.topic)
        new = [i for i in infos if bytes(i.endpoint_gid) not in track.offers]
        for info in new:
            track.offers[bytes(info.endpoint_gid)] = bag_qos.bag_qos(info.qos_profile)
        if new:
            with self.lock:
                if not self.bag.closed:
                    self.bag.set_offers(track.topic, list(track.offers.values()))
        return infos

    def _callback(self, track):
        def on_message(raw, info):
            key = (info.get("source_timestamp", 0), info.get("publication_sequence_number", 0))
            t_ns = self.get_clock().now().nanoseconds
            if not track.offers:                # the first message before the graph was looked at: its offers
                self._note_offers(track)        # first (the MCAP channel is written with them)
            with self.lock:
                if self.bag.closed:
                    return
                if any(key):
                    if key in track.seen:
                        return                  # delivered by both the old and the new subscription
                    track.seen[key] = None
                    if len(track.seen) > SEEN:
                        track.seen.popitem(last=False)
                self.bag.write(track.topic, t_ns, raw, key[0] or None)
                if track.at_once:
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
        for topic in self.tracks:
            self.diag.set(topic, self.bag.message_count(topic))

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


def _policies(qos):
    return qos.reliability, qos.durability, qos.history


def _said(qos):
    return f"{qos.reliability.name.lower()}/{qos.durability.name.lower()}"


def parser():
    p = argparse.ArgumentParser(prog="recorder", description=(
        "Record an IRLDC teaching session (and any other topics) to a rosbag2 (the ros2 bag format; MCAP by "
        "default), with QoS adapted to what each topic's publishers offer. "
        "Also takes --ros-args (-p output:=..., -r __ns:=/robot1)."))
    p.add_argument("-o", "--output", help="bag directory to create (default: irldc_<UTC time>)")
    p.add_argument("-s", "--storage", choices=bagio.STORAGES, help="storage plugin (default: mcap)")
    p.add_argument("--camera", action="store_true", help="also record the overhead camera")
    p.add_argument("--exclude", nargs="+", metavar="TOPIC", help="topics not to record")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="also record these topics (outside the contract)")
    p.add_argument("-a", "--all", action="store_true", help="record every topic on the graph")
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
        ("topics", list(opts.topics) if opts.topics else None), ("all", True if opts.all else None),
        ("flush_period", None if opts.flush_period is None else float(opts.flush_period))) if value is not None]

    class FlaggedRecorder(Recorder):
        def __init__(self, **kwargs):
            super().__init__(parameter_overrides=overrides, **kwargs)

    return run_node(FlaggedRecorder if overrides else Recorder, list(argv))


if __name__ == "__main__":
    sys.exit(main())
