"""``irldc-session``: a headless teaching session on the ROS 2 node graph.

Starts the learner (``domain_mode: grid``), the reward estimator and the
simulated teacher — in this process on a ``MultiThreadedExecutor`` (default)
or as separate processes, each the built executable (``--processes``) — and a
small monitor node that follows ``irldc/reward`` and ``irldc/experience``.
When the teacher is satisfied (score threshold or critique budget) it asks the
estimator for a final update (``irldc/update_reward``), prints the score
table (normalised score against critiques, beside the teacher's and a random
policy's) and writes ``run.json``. Every child process is stopped on exit,
Ctrl-C included.

DDS: the session uses ``$ROS_DOMAIN_ID`` if set, otherwise claims a free
domain id (a file lock, as the tests do) so that two sessions on one machine
never hear each other; discovery is localhost-only unless ``--network``.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from irldc_core import DomainError, Scorer
from irldc_core.cli import score_table
from irldc_core.framework import EXPLORATION
from irldc_core.points import parse_point

NODES = ("learner", "reward_estimator", "simulated_teacher")
LOCK_DIR = Path(os.environ.get("IRLDC_DOMAIN_LOCK_DIR", "/tmp/irldc-ros-domains"))


def parser():
    p = argparse.ArgumentParser(prog="irldc-session", description=(
        "A headless IRLDC teaching session on the ROS 2 node graph (learner, reward_estimator, "
        "simulated_teacher) on a grid domain; ends with the score table."))
    p.add_argument("--processes", action="store_true", help="run every node as its own process (the built executables)")
    p.add_argument("--domain", default="grid_10x10", help="domain YAML file or shipped name (default: %(default)s)")
    p.add_argument("--point", default="A5", help="demonstrations: A1..A8, B1..B10 or C (default: %(default)s)")
    p.add_argument("--budget", type=int, default=150, help="critique budget of the teacher (default: %(default)s)")
    p.add_argument("--satisfied-at", type=float, default=None,
                   help="normalised score at which the teacher is satisfied and stops early "
                        "(default: none, critique until the budget is spent)")
    p.add_argument("--epsilon", type=float, default=0.0, help="the teacher's feedback error ε (default: %(default)s)")
    p.add_argument("--exploration", choices=EXPLORATION, default="probabilistic", help="learner policy (default: %(default)s)")
    p.add_argument("--batch", type=int, default=10, help="learner steps per MLIRLDC update (default: %(default)s)")
    p.add_argument("--critique-window", type=float, default=0.3,
                   help="seconds the learner waits for a critique (default: %(default)s)")
    p.add_argument("--step-period", type=float, default=0.02,
                   help="minimum seconds between decisions (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--out", default="out/session", help="folder for run.json, the session log and node logs (default: %(default)s)")
    p.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds (default: %(default)s)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or a free one)")
    p.add_argument("--network", action="store_true", help="discover beyond localhost")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="show the nodes' INFO logs (one-process mode)")
    return p


def claim_domain_id():
    """A free ROS_DOMAIN_ID (0–101) held by an exclusive file lock for this process's life."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7) % 102
    for i in range(102):
        domain = (start + i) % 102
        handle = open(LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError("no free ROS_DOMAIN_ID in 0..101")


def config_dir():
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            path = Path(get_package_share_directory("irldc_ros")) / "config"
            if path.is_dir():
                return path
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parents[1] / "config"


def executable(name):
    from ament_index_python.packages import get_package_prefix
    path = Path(get_package_prefix("irldc_ros")) / "lib" / "irldc_ros" / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable {path}: run ./project setup (colcon build)")
    return path


def node_parameters(args, log_dir):
    return {
        "learner": {"domain_file": args.domain, "domain_mode": "grid", "exploration": args.exploration,
                    "critique_window": args.critique_window, "step_period": args.step_period, "seed": args.seed},
        "reward_estimator": {"domain_file": args.domain, "epsilon": args.epsilon, "batch": args.batch,
                             "batch_mode": "steps", "log_dir": str(log_dir), "resume": False},
        "simulated_teacher": {"domain_file": args.domain, "point": args.point, "epsilon": args.epsilon,
                              "critique_budget": args.budget,
                              "satisfied_score": 2.0 if args.satisfied_at is None else args.satisfied_at,
                              "seed": args.seed + 1, "start_delay": 0.5},
    }


def _ros_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


class Children:
    """The node processes; stopped with SIGINT, then SIGKILL, whatever happens."""

    def __init__(self):
        self.procs = {}

    def start(self, name, argv, log_path):
        log = open(log_path, "w")
        self.procs[name] = (subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL),
                            log, log_path)

    def dead(self):
        return [(name, p.returncode, path) for name, (p, _, path) in self.procs.items() if p.poll() is not None]

    def stop(self, grace=5.0):
        """SIGINT (as Ctrl-C would), then SIGTERM, then SIGKILL, each after ``grace`` seconds."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p, _, _ in self.procs.values() if p.poll() is None]
            for p in running:
                p.send_signal(sig)
            deadline = time.monotonic() + grace
            for p in running:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for _, log, _ in self.procs.values():
            log.close()


def make_monitor(world, scorer):
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from . import messages as m
    from . import topics

    class Monitor(Node):
        """Follows the session: critiques used, θ after each update, the teacher's mode."""

        def __init__(self):
            super().__init__("session_monitor")
            self.critiques = 0
            self.records = 0
            self.last_experience = time.monotonic()
            self.mode = None
            self.curve = []            # (critiques, normalised score)
            self.update_client = self.create_client(Trigger, topics.UPDATE_REWARD)
            topics.subscription(self, topics.EXPERIENCE, self.on_experience)
            topics.subscription(self, topics.REWARD, self.on_reward)
            topics.subscription(self, topics.MODE, self.on_mode)

        def on_experience(self, msg):
            try:
                e = m.unpack_experience(msg, world.n_states, world.n_actions)
            except m.MessageError:
                return
            self.records += 1
            self.critiques += int(e.source == m.OWN and e.critique != m.NONE)
            self.last_experience = time.monotonic()

        def on_reward(self, msg):
            try:
                theta = m.unpack_reward(msg, world.feature_names)
            except m.MessageError:
                return
            if self.mode in ("learn", "satisfied"):
                self.curve.append((self.critiques, float(scorer.normalised(theta))))

        def on_mode(self, msg):
            try:
                self.mode = m.unpack_mode(msg)
            except m.MessageError:
                return

    return Monitor()


def main(argv=None):
    args = parser().parse_args(argv)
    try:
        parse_point(args.point)
        from .bodies import load_world
        world = load_world(args.domain)
    except (DomainError, ValueError) as exc:
        print(f"irldc-session: {exc}", file=sys.stderr)
        return 2
    if world.true_theta is None:
        print(f"irldc-session: {world.spec.source}: true_theta: missing (the simulated teacher needs it)",
              file=sys.stderr)
        return 2
    for name, ok in (("budget", args.budget >= 1), ("batch", args.batch >= 1),
                     ("epsilon", 0.0 <= args.epsilon < 1.0), ("critique-window", args.critique_window >= 0)):
        if not ok:
            print(f"irldc-session: --{name} is out of range", file=sys.stderr)
            return 2

    lock = None
    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    elif "ROS_DOMAIN_ID" not in os.environ:
        domain_id, lock = claim_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    if not args.network:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        os.environ.pop("ROS_LOCALHOST_ONLY", None)

    out = Path(args.out)
    log_dir = out / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    params = node_parameters(args, log_dir.resolve())
    configs = [config_dir() / f"{name}.yaml" for name in NODES]
    configs += [config_dir() / "headless.yaml"]
    for path in configs:
        if not path.is_file():
            print(f"irldc-session: {path}: missing (run ./project setup)", file=sys.stderr)
            return 2
    ros_args = ["--ros-args"] + [a for c in configs for a in ("--params-file", str(c))]

    import rclpy
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger
    from tqdm import tqdm

    from .runner import CONFIG_ERRORS, Stop, _raise_stop

    scorer = Scorer(world.mdp, world.true_theta)
    children = Children()
    nodes = []
    previous = signal.signal(signal.SIGTERM, _raise_stop)
    # In one process the nodes log to this terminal: only warnings, unless --verbose.
    local_args = ros_args + ([] if args.verbose else ["--log-level", "warn"])
    rclpy.init(args=None if args.processes else local_args, signal_handler_options=SignalHandlerOptions.NO)
    status = 1
    bar = None
    executor = None
    spinner = None
    try:
        monitor = make_monitor(world, scorer)
        if args.processes:
            executor = SingleThreadedExecutor()
            for name in NODES:
                argv = [str(executable(name))] + ros_args + [
                    a for k, v in params[name].items() for a in ("-p", f"{k}:={_ros_value(v)}")]
                children.start(name, argv, out / f"{name}.log")
        else:
            from .learner import Learner
            from .reward_estimator import RewardEstimator
            from .simulated_teacher import SimulatedTeacherNode
            executor = MultiThreadedExecutor(num_threads=4)
            for cls, name in ((RewardEstimator, "reward_estimator"), (Learner, "learner"),
                              (SimulatedTeacherNode, "simulated_teacher")):
                overrides = [Parameter(k, value=v) for k, v in params[name].items()]
                try:
                    nodes.append(cls(parameter_overrides=overrides))
                except CONFIG_ERRORS as exc:
                    print(f"irldc-session: {exc}", file=sys.stderr)
                    return 2
        for node in nodes + [monitor]:
            executor.add_node(node)

        print(f"irldc-session: {world.name}, point {args.point}, budget {args.budget} critiques, ε = {args.epsilon}, "
              f"{args.exploration} exploration, {'separate processes' if args.processes else 'one process'}, "
              f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}", flush=True)
        bar = tqdm(total=args.budget, unit="critique", desc="teaching", disable=args.no_progress, dynamic_ncols=True)
        t0 = time.monotonic()
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        shown, shown_score = 0, None
        final = None
        future = None
        quiet = max(0.5, 2 * args.critique_window)
        while True:
            time.sleep(0.05)
            if monitor.critiques > shown:
                bar.update(min(monitor.critiques, args.budget) - shown)
                shown = min(monitor.critiques, args.budget)
            if monitor.curve and monitor.curve[-1][1] != shown_score:
                shown_score = monitor.curve[-1][1]
                bar.set_postfix(score=f"{shown_score:.3f}")
            dead = children.dead()
            if dead:
                name, code, path = dead[0]
                bar.close()
                print(f"irldc-session: {name} exited with status {code}; its log is {path}", file=sys.stderr)
                print(_tail(path), file=sys.stderr)
                return 1
            if time.monotonic() - t0 > args.timeout:
                bar.close()
                print(f"irldc-session: no result after {args.timeout:.0f} s (mode {monitor.mode}, "
                      f"{monitor.critiques} critiques); node logs in {out}", file=sys.stderr)
                return 1
            if future is not None and future.done():
                reply = json.loads(future.result().message)
                future = None
                if reply["records"] >= monitor.records:     # the estimator has everything the learner did
                    final = reply
                    break
            if (future is None and monitor.mode == "satisfied"
                    and time.monotonic() - monitor.last_experience >= quiet and monitor.update_client.service_is_ready()):
                future = monitor.update_client.call_async(Trigger.Request())
        bar.update(max(0, min(final["critiques"], args.budget) - shown))
        bar.close()
        seconds = time.monotonic() - t0
        theta = np.array(final["theta"])
        final_score = float(scorer.normalised(theta))
        curve = monitor.curve + [(final["critiques"], final_score)]
        crit = np.array([c for c, _ in curve])
        score = np.array([s for _, s in curve])
        print()
        print(score_table(crit, score, scorer.baselines, scorer))
        print(f"\nfinal normalised score {final_score:.3f} after {final['critiques']} critiques "
              f"({final['records']} experience records, {final['updates']} MLIRLDC updates) in {seconds:.1f} s")
        summary = {"domain": world.name, "domain_file": world.spec.source, "domain_sha256": world.spec.sha256,
                   "point": args.point, "epsilon": args.epsilon, "exploration": args.exploration,
                   "budget": args.budget, "seed": args.seed, "processes": args.processes,
                   "teacher_score": scorer.baselines.teacher, "random_score": scorer.baselines.random,
                   "curve": [{"critiques": int(c), "normalised_score": s} for c, s in curve],
                   "final": dict(final, normalised_score=final_score), "seconds": seconds}
        (out / "run.json").write_text(json.dumps(summary, indent=2))
        print(f"wrote {out / 'run.json'}; session log in {log_dir}")
        status = 0
    except (KeyboardInterrupt, Stop):
        if bar is not None:
            bar.close()
        print("\nirldc-session: interrupted", file=sys.stderr)
        status = 130
    except FileNotFoundError as exc:
        print(f"irldc-session: {exc}", file=sys.stderr)
        status = 2
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=2.0)
        if spinner is not None:
            spinner.join(timeout=2.0)
        children.stop()
        for node in nodes:
            hook = getattr(node, "shutdown", None)
            if hook is not None and rclpy.ok():
                hook()
            node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGTERM, previous)
        if lock is not None:
            lock.close()
    return status


def _tail(path, lines=20):
    try:
        return "".join(Path(path).read_text(errors="replace").splitlines(True)[-lines:])
    except OSError:
        return ""


if __name__ == "__main__":
    sys.exit(main())
