"""teach_web under a flood (issue 29's target): a real message published within 100 ms (95th percentile)
while another connection sends 10 000 messages a second.

teach_web is the built executable on a private DDS domain; the flood is ``--processes`` processes of ``--width``
connections each, together sending to a schedule of ``--rate`` messages a second, each connecting again at
once whenever teach_web cuts it off for flooding (``web_helpers.start_flood``); it tries ``--rate`` (its schedule
catches up whenever it is connected); what it wrote to open connections over the time it ran is printed beside
that (teach_web cuts a flooder off and then accepts nothing for a while: the rest waits in the kernel's backlog). A second connection sends a mode
change every 0.2 s (a page open before the flood begins), and this process's node hears each on
``irldc/mode``. The same run without the flood is
the baseline, side by side.

    ./project run python benchmarks/bench_web_flood.py [--seconds 10] [--rate 10000] [--width 4] [--processes 4]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test" / "web"))
from bench_teach_web import Graph, free_port, ros_argv  # noqa: E402
from web_helpers import latencies, start_flood, timed_messages  # noqa: E402


def run(port, seconds, rate, heard, width=4, processes=4):
    # the person's page is open first (a page that connects during a flood waits for teach_web's accept pause);
    # several flood processes: one Python client masks and frames only some thousands of messages a second
    start = len(heard)
    clicks = ThreadPoolExecutor(1).submit(asyncio.run, timed_messages(port, seconds, after=1.0))
    time.sleep(0.5)
    floods = [start_flood(port, seconds + 1.0, rate / processes, width) for _ in range(processes)] if rate else []
    sent = clicks.result()
    time.sleep(1.0)
    outs = [f.communicate(timeout=120)[0].split() for f in floods] or [["0", "0", "1"]]
    flooded = [sum(int(o[0]) for o in outs), sum(int(o[1]) for o in outs), max(float(o[2]) for o in outs)]
    late = latencies(sent, list(heard[start:]))
    got = np.array([x for x in late if x is not None]) * 1e3
    return {"sent": len(late), "lost": late.count(None), "median_ms": float(np.median(got)),
            "p95_ms": float(np.percentile(got, 95)), "max_ms": float(got.max()),
            "flood_messages": int(flooded[0]), "flood_connections": int(flooded[1]),
            "flood_rate": int(flooded[0]) / float(flooded[2]), "flood_scheduled": rate}


def wait_for_port(port, timeout=60.0):
    import socket
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise SystemExit(f"bench_web_flood: teach_web did not serve on port {port} within {timeout:.0f} s")
            time.sleep(0.2)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=10_000.0)
    ap.add_argument("--width", type=int, default=4, help="flooding connections per process (default: 4)")
    ap.add_argument("--processes", type=int, default=4, help="flooding processes, each rate/processes (default: 4)")
    args = ap.parse_args()
    from irldc_ros.domain_ids import claim_domain_id
    domain_id, _lock = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String
    from irldc_ros_base import topics
    from irldc_ros_base.node_main import BackgroundSpin
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = Node("flood_probe")
    heard = []
    node.create_subscription(String, topics.MODE.name, lambda m: heard.append((m.data, time.time())), topics.MODE.qos)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin = BackgroundSpin(executor).start()
    with tempfile.TemporaryDirectory() as tmp:
        graph = Graph(tmp)
        port = free_port()
        try:
            graph.start("teach_web", ros_argv("teach_web", {"port": port}))
            wait_for_port(port)
            time.sleep(1.0)                      # its publishers matched to this node
            quiet = run(port, args.seconds, 0, heard)
            flooded = run(port, args.seconds, args.rate, heard, args.width, args.processes)
        finally:
            graph.stop()
            spin.stop(timeout=2.0)
            node.destroy_node()
            rclpy.try_shutdown()
    print(f"teach_web: a mode change every 0.2 s from one page, for {args.seconds:.0f} s")
    print(f"{'':28} {'no flood':>12} {'flood':>12}")
    for key, label in (("median_ms", "median ms"), ("p95_ms", "95th percentile ms"), ("max_ms", "max ms"),
                       ("lost", "lost"), ("flood_messages", "flood messages sent"),
                       ("flood_connections", "flood connections"), ("flood_scheduled", "flood rate tried /s"),
                       ("flood_rate", "flood rate written /s")):
        print(f"{label:28} {quiet[key]:>12.1f} {flooded[key]:>12.1f}")
    print(f"target: 95th percentile ≤ 100 ms while another connection offers 10 000 messages/s "
          f"({args.processes} processes × {args.width} flooding connections at once)")


if __name__ == "__main__":
    sys.exit(main())
