"""Benchmark: critique arriving → new policy published, on the 10×10 grid, over real DDS.

Runs the built learner, reward_estimator (an MLIRLDC update after every
critique: ``batch_mode: critiques``, ``batch: 1``) and simulated_teacher
(point A5, then critiques) as separate processes, and a probe node that
timestamps every ``irldc/critique`` and the ``irldc/policy`` messages after it: the
first (the warm start's optimum, published before the restarts run) and the last
before the next critique (a restart's better optimum, where one won).
The learner waits ``--step-period`` seconds between decisions so that each
update finishes before the next critique (one latency per critique, no
queueing). Prints the median and 95th percentile of the end-to-end latency
and of the estimator's own fit time (from its session log).

    ./project run python benchmarks/bench_critique_latency.py [--critiques 50] [--epsilon-mode known]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--critiques", type=int, default=50)
    p.add_argument("--step-period", type=float, default=0.8)
    p.add_argument("--restarts", type=int, default=None,
                   help="the estimator's restarted fits (default: its own; 0: the plain warm-started fit)")
    p.add_argument("--epsilon-mode", choices=("estimate", "known"), default=None,
                   help="the estimator's epsilon_mode (default: its own, 'estimate'; 'known' with epsilon 0: "
                        "the estimator before issue 28)")
    args = p.parse_args(argv)

    from irldc_core import experience_log as xlog
    from irldc_ros.domain_ids import claim_domain_id
    from irldc_ros.packages import executable

    domain_id, lock = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    tmp = Path(tempfile.mkdtemp(prefix="irldc-bench-"))
    params = {
        "learner": {"critique_window": 5.0, "step_period": args.step_period, "seed": 0},
        "reward_estimator": {"batch_mode": "critiques", "batch": 1, "log_dir": str(tmp / "logs"), "resume": "false",
                             **({} if args.restarts is None else {"restarts": args.restarts}),
                             **({} if args.epsilon_mode is None else {"epsilon_mode": args.epsilon_mode})},
        "simulated_teacher": {"point": "A5", "critique_budget": args.critiques, "satisfied_score": 2.0, "seed": 1,
                              "start_delay": 0.5},
    }
    procs = []
    import rclpy
    from rclpy.node import Node

    from irldc_ros_base import topics

    rclpy.init()
    node = Node("latency_probe")
    lock_ = threading.Lock()
    critiques, policies = [], []
    mode = {"value": None}
    node.create_subscription(topics.CRITIQUE.type, topics.CRITIQUE.name,
                             lambda msg: _stamp(lock_, critiques), topics.CRITIQUE.qos)
    node.create_subscription(topics.POLICY.type, topics.POLICY.name,
                             lambda msg: _stamp(lock_, policies), topics.POLICY.qos)
    node.create_subscription(topics.MODE.type, topics.MODE.name,
                             lambda msg: mode.__setitem__("value", msg.data), topics.MODE.qos)
    try:
        for name, values in params.items():
            argv = [str(executable(name)), "--ros-args"] + [a for k, v in values.items() for a in ("-p", f"{k}:={v}")]
            procs.append(subprocess.Popen(argv, stdout=open(tmp / f"{name}.log", "w"), stderr=subprocess.STDOUT))
        deadline = time.monotonic() + 600
        while mode["value"] != "satisfied" and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()
        lock.close()

    pol = np.array(policies)
    lat, final = [], []
    ends = list(critiques[1:]) + [np.inf]
    for t, t_next in zip(critiques, ends):
        after = pol[(pol > t) & (pol < t_next)]
        if after.size:
            lat.append(after[0] - t)           # the warm fit's policy (the robot reacts)
            final.append(after[-1] - t)        # the last one before the next critique (after the restarts)
    lat, final = np.array(lat) * 1e3, np.array(final) * 1e3
    fits = np.array([u.seconds for u in xlog.load(xlog.latest_session(tmp / "logs")).updates]) * 1e3
    print(f"10×10 grid, point A5, MLIRLDC after every critique; {len(lat)} critiques over real DDS")
    print(f"  critique → new policy (end to end): median {np.median(lat):.0f} ms, "
          f"95th percentile {np.percentile(lat, 95):.0f} ms, max {lat.max():.0f} ms")
    print(f"  critique → final policy (a restart's better optimum, where one won): median {np.median(final):.0f} ms, "
          f"95th percentile {np.percentile(final, 95):.0f} ms; {int(np.sum(final > lat))} of {len(lat)} replaced")
    print(f"  of which the MLIRLDC fit (estimator): median {np.median(fits):.0f} ms, "
          f"95th percentile {np.percentile(fits, 95):.0f} ms")
    print(f"  logs in {tmp}")
    return 0


def _stamp(lock, store):
    with lock:
        store.append(time.monotonic())


if __name__ == "__main__":
    sys.exit(main())
