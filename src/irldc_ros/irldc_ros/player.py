"""The player: a recorded session back onto the graph.

    ros2 run irldc_ros player BAG [--rate R | --as-fast-as-possible] [--start-offset SECONDS]
                                  [--remap FROM:=TO ...] [--topics T ...] [--exclude T ...]
                                  [--wait-for TOPIC ...] [--delay SECONDS]

Publishes every message of the bag (MCAP or sqlite3, also one a killed
recorder left) as the serialised CDR it was recorded as, with the contract's
QoS for the contract's topics (``irldc_ros_base.topics``) and the recorded offered
QoS otherwise. Timing follows the node clock: the original gaps divided by
``--rate``, or none with ``--as-fast-as-possible`` (keep-all topics —
``irldc/experience``, ``irldc/critique`` — lose nothing; a subscriber with a
short keep-last history may miss some of a burst). ``--start-offset`` skips the
bag's first seconds.

Topics go out under their recorded names made relative (``/irldc/mode`` →
``irldc/mode``), so ``--ros-args -r __ns:=/robot2`` replays robot 1's session
to robot 2; ``--remap FROM:=TO`` renames one topic (FROM as recorded, with or
without the leading slash). ``--wait-for TOPIC`` holds the start until that
topic has a subscriber (a live estimator, say), for up to ``--wait-timeout`` s.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from irldc_core.failures import command
from irldc_ros_base.node_main import Stop, raise_stop

from . import bagio

ACK_TIMEOUT = 2.0          # seconds
# A match is seen first by the publisher; a volatile sample sent before the subscriber's side has
# matched too is lost (measured here: 37 of 40 records, as fast as possible). Give both sides time.
MATCH_SETTLE = 0.5


class PlayError(Exception):
    pass


def contract_spec(topic):
    """The contract's spec of a recorded topic, whatever namespace it was recorded in (or None)."""
    for name, spec in bagio.CONTRACT.items():
        if topic == "/" + name or topic.endswith("/" + name):
            return spec
    return None


def parse_remaps(items):
    remaps = {}
    for item in items or ():
        src, sep, dst = item.partition(":=")
        if not sep or not src or not dst:
            raise PlayError(f"--remap {item!r}: expected FROM:=TO")
        remaps[src.lstrip("/")] = dst
    return remaps


class Player(Node):
    """Publishers for the bag's topics; :meth:`play` sends the messages."""

    def __init__(self, bag: bagio.BagContents, *, remaps=None, only=None, exclude=None):
        super().__init__("player")
        self.bag = bag
        remaps = dict(remaps or {})
        self.pubs, self.reliable = {}, {}
        chosen = [t for t in bag.topics if (not only or t.lstrip("/") in only) and t.lstrip("/") not in (exclude or ())]
        unknown = set(remaps) - {t.lstrip("/") for t in bag.topics}
        if unknown:
            raise PlayError(f"--remap: the bag has no topic {', '.join(sorted(unknown))}")
        for topic in chosen:
            msgtype = bag.topics[topic]
            spec = contract_spec(topic)
            if spec is not None and spec.msgtype == msgtype:
                qos = spec.qos
            elif bag.qos.get(topic):
                qos = bagio.rclpy_qos(bag.qos[topic][0])
            else:
                qos = 10
            try:
                cls = bagio.message_class(msgtype)
            except (ImportError, AttributeError, ValueError) as exc:
                raise PlayError(f"{topic}: {exc}") from None
            name = remaps.get(topic.lstrip("/"), topic.lstrip("/"))
            self.pubs[topic] = self.create_publisher(cls, name, qos)
            self.reliable[topic] = getattr(qos, "reliability", ReliabilityPolicy.RELIABLE) == ReliabilityPolicy.RELIABLE

    def wait_for(self, names, timeout):
        """Until each publisher named (as played, relative to the namespace) has a subscriber; False on timeout."""
        by_name = {p.topic_name: p for p in self.pubs.values()}
        resolved = {n: self.resolve_topic_name(n) for n in names}
        missing = [n for n, r in resolved.items() if r not in by_name]
        if missing:
            raise PlayError(f"--wait-for: nothing is played on {', '.join(missing)}")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(by_name[r].get_subscription_count() > 0 for r in resolved.values()):
                time.sleep(MATCH_SETTLE)
                return True
            time.sleep(0.05)
        return False

    def play(self, *, rate=1.0, as_fast_as_possible=False, start_offset=0.0, progress=None):
        """Publish the messages in time order; returns the number published."""
        messages = [msg for msg in self.bag.messages if msg.topic in self.pubs]
        if not messages:
            return 0
        t_first = self.bag.messages[0].t_ns + int(start_offset * 1e9)
        messages = [msg for msg in messages if msg.t_ns >= t_first]
        clock = self.get_clock()
        start = clock.now()
        sent = 0
        for msg in messages:
            if not as_fast_as_possible:
                due = start + Duration(nanoseconds=int((msg.t_ns - t_first) / rate))
                if due > clock.now():
                    clock.sleep_until(due)
            self.pubs[msg.topic].publish(msg.raw)
            sent += 1
            if progress is not None:
                progress(1)
        # Reliable data reaches every subscriber before we leave (one shared deadline). Not after
        # every message: here (Fast DDS, Jazzy) that stalled a keep-all writer and lost records.
        deadline = time.monotonic() + ACK_TIMEOUT
        for topic, pub in self.pubs.items():
            left = deadline - time.monotonic()
            if self.reliable[topic] and left > 0:
                pub.wait_for_all_acked(Duration(seconds=left))
        return sent


def parser():
    p = argparse.ArgumentParser(prog="player", description=(
        "Replay a recorded IRLDC session (rosbag2: MCAP or sqlite3) onto the ROS 2 graph. "
        "Also takes --ros-args (-r __ns:=/robot2)."))
    p.add_argument("bag", help="rosbag2 directory")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument("--rate", type=float, default=1.0, help="speed factor on the original timing (default: 1)")
    timing.add_argument("--as-fast-as-possible", action="store_true", help="no waiting between messages")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="SECONDS",
                   help="skip the bag's first SECONDS (default: 0)")
    p.add_argument("--remap", action="append", metavar="FROM:=TO", help="publish topic FROM as TO (repeatable)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument("--exclude", nargs="+", metavar="TOPIC", help="do not play these topics")
    p.add_argument("--wait-for", action="append", metavar="TOPIC",
                   help="start once TOPIC (as played) has a subscriber (repeatable)")
    p.add_argument("--wait-timeout", type=float, default=30.0, metavar="SECONDS",
                   help="give up waiting for subscribers after SECONDS (default: 30)")
    p.add_argument("--delay", type=float, default=0.0, metavar="SECONDS",
                   help="sleep SECONDS after creating the publishers, before playing (default: 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def split_ros_args(argv):
    """``(own arguments, ROS arguments)``: ``FROM:=TO`` outside ``--ros-args`` is ours (a --remap),
    not rcl's deprecated remapping syntax."""
    own, ros, inside = [], [], False
    for arg in argv[1:]:
        if arg == "--ros-args":
            inside = True
            ros.append(arg)
        elif inside and arg == "--":
            inside = False
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, [argv[0]] + ros


@command("player")
def main(args=None):
    argv = sys.argv if args is None else args
    own, ros_argv = split_ros_args(argv)
    opts = parser().parse_args(own)
    if opts.rate <= 0 or opts.start_offset < 0 or opts.delay < 0:
        print("player: --rate must be positive, --start-offset and --delay not negative", file=sys.stderr)
        return 2
    try:
        bag = bagio.open_bag(opts.bag)
        remaps = parse_remaps(opts.remap)
    except (bagio.BagError, PlayError) as exc:
        print(f"player: {exc}", file=sys.stderr)
        return 1
    strip = (lambda names: {n.lstrip("/") for n in names} if names else None)
    rclpy.init(args=ros_argv, signal_handler_options=SignalHandlerOptions.NO)
    previous = signal.signal(signal.SIGTERM, raise_stop)
    node = None
    status = 0
    try:
        node = Player(bag, remaps=remaps, only=strip(opts.topics), exclude=strip(opts.exclude))
        if not bag.finished:
            node.get_logger().warning(f"{bag.path}: the recording was not closed; playing it up to its last flush")
        if opts.wait_for and not node.wait_for(opts.wait_for, opts.wait_timeout):
            raise PlayError(f"no subscriber on {', '.join(opts.wait_for)} after {opts.wait_timeout:g} s")
        if opts.delay:
            time.sleep(opts.delay)
        from tqdm import tqdm
        total = sum(msg.topic in node.pubs for msg in bag.messages)
        t0 = time.monotonic()
        with tqdm(total=total, unit="msg", desc="playing", leave=False,
                  disable=opts.no_progress or not sys.stderr.isatty()) as bar:
            sent = node.play(rate=opts.rate, as_fast_as_possible=opts.as_fast_as_possible,
                             start_offset=opts.start_offset, progress=bar.update)
        node.get_logger().info(f"played {sent} messages on {len(node.pubs)} topics from {bag.path} "
                               f"in {time.monotonic() - t0:.2f} s")
    except PlayError as exc:
        print(f"player: {bag.path}: {exc}", file=sys.stderr)
        status = 1
    except (KeyboardInterrupt, Stop):
        status = 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
