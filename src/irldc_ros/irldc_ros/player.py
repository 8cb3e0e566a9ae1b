"""The player: a recorded session (or any rosbag2 bag) back onto the graph, as ``ros2 bag play`` does.

    ros2 run irldc_ros player BAG [--rate R | --as-fast-as-possible] [--start-offset SECONDS]
                                  [--playback-duration SECONDS] [--remap FROM:=TO ...]
                                  [--topics T ...] [--exclude T ...] [--wait-for TOPIC ...] [--delay SECONDS]

BAG is a rosbag2 directory (MCAP or sqlite3, one storage file or several: a split bag; also one a
killed recorder left) or a bare ``.mcap`` file. Every topic whose type is installed is published as
the serialised CDR it was recorded as; a topic whose type is not installed, a service-event or action
topic, is skipped with one line naming it (Jazzy's player ignores them too). The QoS is Jazzy's
choice from the recorded offers (:func:`irldc_ros.bag_qos.adapt_offer_to_recorded_offers`), with the
contract's history for the contract's topics (``irldc_ros_base.topics``) where the offers do not say
it. Timing follows the node clock: the original gaps divided by ``--rate``, or none with
``--as-fast-as-possible`` (keep-all topics — ``irldc/experience``, ``irldc/critique`` — lose nothing;
a subscriber with a short keep-last history may miss some of a burst). ``--start-offset`` skips the
bag's first seconds, ``--playback-duration`` stops after so many; a choice that leaves no message is
an error saying so.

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

from . import bag_qos, bagio

ACK_TIMEOUT = 2.0          # seconds
# A match is seen first by the publisher; a volatile sample sent before the subscriber's side has
# matched too is lost (measured here: 37 of 40 records, as fast as possible). Give both sides time.
MATCH_SETTLE = 0.5


class PlayError(Exception):
    pass


def parse_remaps(items):
    remaps = {}
    for item in items or ():
        src, sep, dst = item.partition(":=")
        if not sep or not src or not dst:
            raise PlayError(f"--remap {item!r}: expected FROM:=TO")
        remaps[src.lstrip("/")] = dst
    return remaps


def publisher_qos(bag, topic, msgtype):
    """``(QoS to republish with, warning or None)``: Jazzy's rule on the recorded offers
    (:func:`irldc_ros.bag_qos.adapt_offer_to_recorded_offers`), the contract's history where they do not say it."""
    spec = bagio.contract_spec(topic)
    history = spec.qos if spec is not None and spec.msgtype == msgtype and not isinstance(spec.qos, int) else None
    if spec is not None and spec.msgtype == msgtype and not bag.qos.get(topic):
        return spec.qos, None                   # a bag without offers: the contract's QoS
    return bag_qos.adapt_offer_to_recorded_offers(bag.qos.get(topic) or [], history)


class Player(Node):
    """Publishers for the bag's topics; :meth:`play` sends the messages."""

    def __init__(self, bag: bagio.BagContents, *, remaps=None, only=None, exclude=None):
        super().__init__("player")
        self.bag = bag
        remaps = dict(remaps or {})
        self.pubs, self.reliable, self.skipped = {}, {}, {}
        chosen = [t for t in bag.topics if (not only or t.lstrip("/") in only) and t.lstrip("/") not in (exclude or ())]
        unknown = set(remaps) - {t.lstrip("/") for t in bag.topics}
        if unknown:
            raise PlayError(f"--remap: the bag has no topic {', '.join(sorted(unknown))}")
        for topic in chosen:
            msgtype = bag.topics[topic]
            why = bagio.skip_reason(topic, msgtype)
            if why is not None:
                self.skipped[topic] = why
                continue
            qos, warning = publisher_qos(bag, topic, msgtype)
            if warning:
                self.get_logger().warning(f"{topic}: {warning}")
            name = remaps.get(topic.lstrip("/"), topic.lstrip("/"))
            self.pubs[topic] = self.create_publisher(bagio.message_class(bagio.normal_type(msgtype)), name, qos)
            self.reliable[topic] = getattr(qos, "reliability", ReliabilityPolicy.RELIABLE) == ReliabilityPolicy.RELIABLE

    def selected(self, start_offset=0.0, duration=None):
        """The messages :meth:`play` sends, in time order: on a played topic, from ``start_offset`` s after the
        bag's first message for ``duration`` s."""
        if not self.bag.messages:
            return []
        t_first = self.bag.messages[0].t_ns + int(start_offset * 1e9)
        t_end = None if duration is None else t_first + int(duration * 1e9)
        return [msg for msg in self.bag.messages if msg.topic in self.pubs and msg.t_ns >= t_first
                and (t_end is None or msg.t_ns <= t_end)]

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

    def play(self, *, rate=1.0, as_fast_as_possible=False, start_offset=0.0, duration=None, progress=None):
        """Publish the messages in time order; returns the number published."""
        messages = self.selected(start_offset, duration)
        if not messages:
            return 0
        t_first = self.bag.messages[0].t_ns + int(start_offset * 1e9)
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
    p.add_argument("--playback-duration", type=float, metavar="SECONDS",
                   help="play only SECONDS of the bag (from the start offset)")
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


def nothing_selected(bag, node, opts):
    """PlayError when the topics, offset and duration chosen leave no message to play."""
    if node.selected(opts.start_offset, opts.playback_duration):
        return
    if not node.pubs and node.skipped:
        return                           # Jazzy's player too: every topic ignored, nothing played, no error
    if not node.pubs:
        raise PlayError("no topic to play")
    played = [m for m in bag.messages if m.topic in node.pubs]
    if not played:
        raise PlayError(f"no message on the {len(node.pubs)} topics to play")
    length = (bag.messages[-1].t_ns - bag.messages[0].t_ns) / 1e9
    last = (played[-1].t_ns - bag.messages[0].t_ns) / 1e9
    window = f"--start-offset {opts.start_offset:g} s" + (
        f" with --playback-duration {opts.playback_duration:g} s" if opts.playback_duration is not None else "")
    raise PlayError(f"{window} selects no message: the bag is {length:.3f} s long, its last message to play "
                    f"at {last:.3f} s")


@command("player")
def main(args=None):
    argv = sys.argv if args is None else args
    own, ros_argv = split_ros_args(argv)
    opts = parser().parse_args(own)
    if opts.rate <= 0 or opts.start_offset < 0 or opts.delay < 0 or (opts.playback_duration or 0) < 0:
        print("player: --rate must be positive, --start-offset, --playback-duration and --delay not negative",
              file=sys.stderr)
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
        for topic, why in node.skipped.items():
            print(f"player: skipping {topic}: {why}", file=sys.stderr)
        nothing_selected(bag, node, opts)
        if not bag.finished:
            node.get_logger().warning(f"{bag.path}: the recording was not closed; playing it up to its last flush")
        if opts.wait_for and not node.wait_for(opts.wait_for, opts.wait_timeout):
            raise PlayError(f"no subscriber on {', '.join(opts.wait_for)} after {opts.wait_timeout:g} s")
        if opts.delay:
            time.sleep(opts.delay)
        from tqdm import tqdm
        total = len(node.selected(opts.start_offset, opts.playback_duration))
        t0 = time.monotonic()
        with tqdm(total=total, unit="msg", desc="playing", leave=False,
                  disable=opts.no_progress or not sys.stderr.isatty()) as bar:
            sent = node.play(rate=opts.rate, as_fast_as_possible=opts.as_fast_as_possible,
                             start_offset=opts.start_offset, duration=opts.playback_duration,
                             progress=bar.update)
        skipped = f", {len(node.skipped)} skipped" if node.skipped else ""
        node.get_logger().info(f"played {sent} messages on {len(node.pubs)} topics{skipped} from {bag.path} "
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
