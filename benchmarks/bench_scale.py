"""Linear in the number of records: ``irldc-replay`` on a long bag, the estimator reloading a long log.

    ./project run python benchmarks/bench_scale.py                  # 10⁵ records, 10⁶ log lines
    ./project run python benchmarks/bench_scale.py --records 20000 --log-lines 100000

1. A bag of ``--records`` experience records of the 10×10 grid (demonstrations, then a ``learn``
   mode change and ``--critiqued`` critiqued learner steps), written with the recorder's writer:
   ``irldc-replay`` on it (the live estimator's schedule), timed end to end.
2. A session log of ``--log-lines`` records: the ``reward_estimator`` node constructed on it
   (``resume``), timed; then ``--feed`` more records handed to its experience callback one by one
   (validation, fsync-ed log append, the Estimator, diagnostics), timed as records per second.

Prints one line per figure (issue 12's targets: replay ≤ 10 s on 10⁵ records; reload of 10⁶
lines ≤ 10 s, then ≥ 500 records per second).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def write_bag(path, records, critiqued, seed=0):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from irldc_core import GridWorld
    from irldc_core.estimator import DEFAULTS
    from irldc_ros import bagio
    from irldc_ros_base import topics
    from irldc_ros import messages as m
    world = GridWorld()
    rng = np.random.default_rng(seed)
    header = {"id": "bench", "domain": world.name, "domain_file": world.spec.source,
              "domain_sha256": world.spec.sha256, "parameters": dict(DEFAULTS)}
    w = bagio.SessionBagWriter(path)
    for t in (topics.SESSION, topics.EXPERIENCE):
        w.add_topic("/" + t.name, bagio.CONTRACT[t.name].msgtype, bagio.bag_qos(t.qos))
    w.write("/" + topics.SESSION.name, 1, serialize_message(String(data=json.dumps(header))))
    n_demo = records - critiqued
    states = rng.integers(world.n_states, size=records)
    actions = rng.integers(world.n_actions, size=records)
    step = 0
    for i in range(records):
        if i == n_demo:
            w.write("/" + topics.EXPERIENCE.name, 10 + step,
                    serialize_message(m.pack_mode_change(m.ModeChange(step, "learn"))))
            step += 1
        own = i >= n_demo
        e = m.Experience(step, int(states[i]), int(actions[i]), int(states[i]),
                         int(rng.choice([-1, 1])) if own else 0, m.OWN if own else m.DEMONSTRATION)
        w.write("/" + topics.EXPERIENCE.name, 10 + step, serialize_message(m.pack_experience(e)))
        step += 1
    w.close()


def bench_replay(records, critiqued):
    from irldc_ros import replay
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "long"
        t0 = time.perf_counter()
        write_bag(bag, records, critiqued)
        written = time.perf_counter() - t0
        args = replay.parser().parse_args([str(bag), "--json", "-", "--no-progress"])
        t0 = time.perf_counter()
        result = replay.run(args)
        seconds = time.perf_counter() - t0
    print(f"irldc-replay: {records} records ({critiqued} critiqued) → {result['updates']} updates in "
          f"{seconds:.2f} s (bag written in {written:.1f} s)")
    return seconds


def bench_reload(lines, feed):
    import rclpy
    from rclpy.parameter import Parameter

    from irldc_core import GridWorld
    from irldc_core import experience_log as xlog
    from irldc_ros import messages as m
    from irldc_ros.reward_estimator import RewardEstimator
    world = GridWorld()
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        header = {"id": None, "domain": world.name, "domain_file": world.spec.source,
                  "domain_sha256": world.spec.sha256, "parameters": {}}
        log = xlog.ExperienceLog.create(tmp, header)
        path = log.path
        log.close()
        s, a = rng.integers(world.n_states, size=lines), rng.integers(world.n_actions, size=lines)
        with open(path, "a") as f:          # written in one go (the node fsyncs each line; not the point here)
            for i in range(lines):
                f.write(json.dumps({"kind": "experience", "step": i, "state": int(s[i]), "action": int(a[i]),
                                    "next_state": int(s[i]), "critique": 0, "source": 0}) + "\n")
        rclpy.init()
        try:
            t0 = time.perf_counter()
            node = RewardEstimator(parameter_overrides=[Parameter("log_dir", value=tmp),
                                                        Parameter("batch", value=100000)])
            reload_s = time.perf_counter() - t0
            records = len(node.est.experience)
            t0 = time.perf_counter()
            for i in range(feed):
                node.on_experience(m.pack_experience(m.Experience(lines + i, int(s[i]), int(a[i]), int(s[i]), 0,
                                                                  m.DEMONSTRATION)))
            rate = feed / (time.perf_counter() - t0)
            accepted = len(node.est.experience) - records
            node.shutdown()
            node.destroy_node()
        finally:
            rclpy.shutdown()
    print(f"reward_estimator: reloaded {records} records in {reload_s:.2f} s; then {accepted} of {feed} new records "
          f"at {rate:.0f} records/s (each validated, fsync-ed to the log, counted)")
    return reload_s, rate


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--records", type=int, default=100_000, help="experience records in the bag (default: %(default)s)")
    p.add_argument("--critiqued", type=int, default=200,
                   help="of which critiqued learner steps, after the demonstrations (default: %(default)s)")
    p.add_argument("--log-lines", type=int, default=1_000_000, help="records in the session log (default: %(default)s)")
    p.add_argument("--feed", type=int, default=2000, help="new records after the reload (default: %(default)s)")
    args = p.parse_args(argv)
    bench_replay(args.records, args.critiqued)
    bench_reload(args.log_lines, args.feed)


if __name__ == "__main__":
    main()
