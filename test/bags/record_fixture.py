"""Record a fixture bag from a real run of the project's graph (the grid, or an e-puck arena).

    python test/bags/record_fixture.py OUT [--teacher-epsilon E] [--point A5] [--budget N] [--seed S]
                                          [--storage mcap|sqlite3]
    python test/bags/record_fixture.py OUT --domain arena_a [--budget N] [--seed S]

``--dry-run`` prints the command line of every process it would start (with the
parameters below) and starts nothing: ``test/test_documented_commands.py`` runs the
README's recording commands so.

Arena (``--domain`` names an arena): the ``recorder`` (on sim time) beside
``irldc-session --domain arena_a`` on the same free ROS_DOMAIN_ID — pybullet
sim, camera tracker, learner, reward estimator and simulated teacher as
separate processes, exactly the README's ``./project demo``. The recorder
stops after the session has ended (its last ``irldc/reward`` is the
estimator's answer to ``irldc/update_reward`` on the full buffer). ``odom`` and
``cmd_vel`` are not recorded in the arena either: at the sim's rates they would
be 3.2 MB and 67 kB of message data; ``epuck/pose`` (the camera localisation) is.

Starts, each as its own process (the built executables, as ``irldc-session
--processes`` does, with the same parameters): ``recorder``, ``learner``,
``reward_estimator`` and ``simulated_teacher`` on a free ROS_DOMAIN_ID. The
teacher's feedback error ``--teacher-epsilon`` is separate from the
estimator's assumed ε (0), so ``--teacher-epsilon 1`` records a teacher whose
every critique is flipped. When the teacher is satisfied (budget spent or
score reached) it calls ``irldc/update_reward`` until the estimator's record
count settles, lets the recorder take the final θ, then stops the nodes and, last, the recorder (SIGINT).

``irldc/policy`` and ``irldc/reward_map`` are not recorded (they are derived
from θ and would make the fixtures ten times larger).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import shutil
import subprocess
import tempfile
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def parser():
    p = argparse.ArgumentParser(prog="record_fixture.py", description=__doc__.split("\n\n")[0])
    p.add_argument("out", help="bag directory to create")
    p.add_argument("--teacher-epsilon", type=float, default=0.0)
    p.add_argument("--point", default="A5")
    p.add_argument("--budget", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--storage", default="mcap")
    p.add_argument("--timeout", type=float, default=300.0)
    p.add_argument("--domain", default="grid_10x10", help="grid_10x10 (default) or an arena domain")
    p.add_argument("--dry-run", action="store_true",
                   help="print the command line of every process it would start, start nothing")
    return p


def graph_commands(args, work):
    """``{name: argv}`` of the recorder and the nodes, with the parameters ``irldc-session --processes`` gives them."""
    from irldc_ros.packages import config_dir, executable
    from irldc_ros.session import parser as session_parser
    from irldc_ros.session_plan import NODES, Plan, node_parameters, pace
    from irldc_ros.supervisor import ros_argv
    from irldc_ros.worlds import load_world

    sargs = session_parser().parse_args(["--processes", "--domain", args.domain, "--point", args.point,
                                         "--budget", str(args.budget), "--seed", str(args.seed)])
    pace(sargs)                          # the defaults that depend on who teaches (here: the simulated teacher)
    plan = Plan(sargs, load_world(sargs.domain))
    params = node_parameters(sargs, plan, (work / "logs").resolve())
    params["simulated_teacher"]["epsilon"] = args.teacher_epsilon
    # Time for every publisher to match the recorder before the first (volatile) record goes out.
    params["simulated_teacher"]["start_delay"] = 3.0
    ros_args = ["--ros-args"] + [a for n in NODES + ("headless",)
                                 for a in ("--params-file", str(config_dir() / f"{n}.yaml"))]
    commands = {"recorder": [str(executable("recorder")), "-o", str(args.out), "-s", args.storage,
                             "--exclude", "irldc/policy", "irldc/reward_map"]}
    for name in NODES:                   # learner, reward_estimator, simulated_teacher: started in this order
        commands[name] = ros_argv(executable(name), ros_args, params[name])
    return commands


def dry_run(commands):
    """Print each command line (what a recording would start); 0."""
    for name, argv in commands.items():
        print(f"record_fixture: {name}: " + " ".join(argv))
    return 0


def main(argv=None):
    args = parser().parse_args(argv)
    if args.domain != "grid_10x10":
        return record_arena(args)
    out = Path(args.out)
    if args.dry_run:
        return dry_run(graph_commands(args, Path(tempfile.gettempdir()) / f"record-{out.name}"))

    import rclpy
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from irldc_ros_base import topics
    from irldc_ros.domain_ids import claim_domain_id

    domain, lock = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    work = Path(tempfile.mkdtemp(prefix=f"record-{out.name}-"))     # node logs and the estimator's log
    commands = graph_commands(args, work)
    procs = []

    def start(name):
        log = open(work / f"{name}.log", "w")
        procs.append((name, subprocess.Popen(commands[name], stdout=log, stderr=subprocess.STDOUT), log))

    rclpy.init()
    node = Node("fixture_monitor")
    state = {"mode": None, "last": time.monotonic(), "records": 0}

    def wait_for(what, condition, timeout=60.0):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise SystemExit(f"record_fixture: no {what} after {timeout:.0f} s; logs in {work}")
            rclpy.spin_once(node, timeout_sec=0.1)

    experience = "/" + topics.EXPERIENCE.name

    def on_mode(msg):
        state["mode"] = msg.data

    def on_experience(msg):
        state["records"] += 1
        state["last"] = time.monotonic()

    topics.subscription(node, topics.MODE, on_mode)
    topics.subscription(node, topics.EXPERIENCE, on_experience)
    client = node.create_client(Trigger, topics.UPDATE_REWARD)
    status = 1
    final = None
    try:
        # The volatile records go out once: every reader (this monitor, the recorder, the estimator)
        # is on the graph before the teacher starts (a busy machine starts a process in seconds).
        start("recorder")
        wait_for("recorder on irldc/experience", lambda: node.count_subscribers(experience) >= 2)
        start("learner")
        start("reward_estimator")
        wait_for("estimator and learner on irldc/experience",
                 lambda: node.count_subscribers(experience) >= 3 and node.count_publishers(experience) >= 1)
        start("simulated_teacher")
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.timeout:
            rclpy.spin_once(node, timeout_sec=0.1)
            dead = [(n, pr.returncode) for n, pr, _ in procs if pr.poll() is not None]
            if dead:
                print(f"record_fixture: {dead[0][0]} exited with {dead[0][1]}; logs in {work}", file=sys.stderr)
                break
            if state["mode"] == "satisfied" and time.monotonic() - state["last"] > 1.0:
                # The estimator may still be working through its queue: ask until its count settles.
                previous = None
                while True:
                    future = client.call_async(Trigger.Request())
                    rclpy.spin_until_future_complete(node, future, timeout_sec=30)
                    final = json.loads(future.result().message)
                    if final["records"] == previous:
                        break
                    previous = final["records"]
                    time.sleep(1.0)
                print(future.result().message)
                time.sleep(1.0)
                status = 0
                break
        else:
            print(f"record_fixture: no result after {args.timeout} s; logs in {work}", file=sys.stderr)
    finally:
        for name, pr, log in reversed(procs):       # the recorder stops last
            stop(pr, timeout=10)
            log.close()
        node.destroy_node()
        rclpy.try_shutdown()
        lock.close()
    if final is not None:
        recorded, modes = recorded_records(out)
        print(f"record_fixture: {out}: {recorded} experience records (and {modes} mode changes) recorded, the "
              f"estimator holds {final['records']}")
        if recorded != final["records"]:
            print("record_fixture: the recorder missed records", file=sys.stderr)
            status = 1
    if status == 0:
        shutil.rmtree(work)
    return status


def recorded_records(out):
    """(experience records, mode changes) on ``/irldc/experience`` in the bag at ``out`` (source 2: a mode change)."""
    from irldc_core.estimator import MODE_CHANGE
    from irldc_ros.bagio import deserialize, open_bag
    bag = open_bag(out)
    sources = [int(deserialize(bag.path, m).data[5]) for m in bag.messages if m.topic == "/irldc/experience"]
    return sum(s != MODE_CHANGE for s in sources), sum(s == MODE_CHANGE for s in sources)


def stop(proc, timeout):
    """SIGINT (the recorder then closes its bag), SIGKILL after ``timeout`` s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def arena_commands(args, domain, work):
    """``{name: argv}``: the recorder on sim time and ``irldc-session`` on ROS_DOMAIN_ID ``domain``."""
    from irldc_ros.packages import executable
    return {"recorder": [str(executable("recorder")), "-o", str(args.out), "-s", args.storage,
                         # odom (the sim's odometry) was 3.2 MB of 3.4 MB of message data, cmd_vel 67 kB
                         "--exclude", "irldc/policy", "irldc/reward_map", "odom", "cmd_vel",
                         "--ros-args", "-p", "use_sim_time:=true"],
            "irldc-session": [str(executable("irldc-session")), "--domain", args.domain, "--domain-id", str(domain),
                              "--seed", str(args.seed), "--out", str(work / "session"), "--timeout",
                              str(args.timeout), "--no-progress", "--start-delay", "5"]
            + (["--budget", str(args.budget)] if args.budget != 300 else [])}


def record_arena(args):
    out = Path(args.out)
    if args.dry_run:
        return dry_run(arena_commands(args, "$ROS_DOMAIN_ID", Path(tempfile.gettempdir()) / f"record-{out.name}"))
    from irldc_ros.domain_ids import claim_domain_id

    domain, lock = claim_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    work = Path(tempfile.mkdtemp(prefix=f"record-{out.name}-"))
    commands = arena_commands(args, domain, work)
    rec_log = open(work / "recorder.log", "w")
    recorder = subprocess.Popen(commands["recorder"], env=env, stdout=rec_log, stderr=subprocess.STDOUT)
    status = 1
    try:
        time.sleep(2.0)             # the recorder is on the graph before the session's first message
        cmd = commands["irldc-session"]
        print("record_fixture: " + " ".join(cmd[1:]), flush=True)
        status = subprocess.run(cmd, env=env).returncode
        time.sleep(1.0)
    finally:
        stop(recorder, timeout=20)
        rec_log.close()
        lock.close()
    if status == 0:
        run = json.loads((work / "session" / "run.json").read_text())
        recorded, modes = recorded_records(out)
        print(f"record_fixture: {out}: {recorded} experience records (and {modes} mode changes) recorded, the "
              f"session's estimator holds {run['final']['records']}; live normalised score "
              f"{run['final']['normalised_score']:.3f}")
        if recorded != run["final"]["records"]:
            print("record_fixture: the recorder missed records", file=sys.stderr)
            status = 1
    if status == 0:
        shutil.rmtree(work)
    else:
        print(f"record_fixture: logs in {work}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
