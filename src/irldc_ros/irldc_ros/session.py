"""``irldc-session``: a headless teaching session on the ROS 2 node graph.

On a grid domain it starts the learner (``domain_mode: grid``), the reward
estimator and the simulated teacher — in this process on a
``MultiThreadedExecutor`` (default) or as separate processes, each the built
executable (``--processes``). On an arena domain (``--domain arena_a``, the
main job) it runs the e-puck graph, every node its own process on simulated
time (``use_sim_time``; the ``sim`` publishes ``clock`` as fast as the machine
allows, ``real_time_factor: 0``): ``sim`` and ``tracker`` (pybullet e-puck,
overhead camera, OpenCV pose), optionally ``collect_transitions`` for
``--collect`` actions first (ALGORITHM.md §7; otherwise the model shipped in
``epuck_sim/models`` is used), then the learner (``domain_mode: epuck``), the
estimator and the simulated teacher on that model. A small monitor node
follows ``irldc/reward`` and ``irldc/experience``.
With ``--teacher web`` or ``--teacher keyboard`` a person teaches in place of the
simulated teacher (``teach_web``, its port checked free before anything starts, or
``teleop_key`` in this terminal); ``--reaction-time`` and ``--slip`` make the simulated
teacher answer as a person would (:mod:`irldc_core.person`).
Every session is recorded to a rosbag2 in ``--out`` (``bag``; ``--no-bag`` not): the
``recorder`` starts first, and ``irldc-replay OUT/bag`` re-estimates the live θ from it.
When the teacher is satisfied (score threshold or critique budget; a person's
"satisfied", or their teacher exiting with status 0: ``q`` in teleop_key) it asks the
estimator for a final update (``irldc/update_reward``), prints the score
table (normalised score against critiques, beside the teacher's and a random
policy's) and writes ``run.json`` (who taught, the demonstrations and critiques the
session holds); in an arena also ``reward.png`` (the learned
reward over the arena with the greedy policy's moves) and ``camera.png`` (an
``overhead_camera/image_raw`` frame with its tracked ``epuck/pose`` drawn).
Every child process is stopped on exit, Ctrl-C included; a node started as a process
reads its parameters from ``params/<node>.yaml`` in ``--out``.

Results are never overwritten: an ``--out`` that holds a finished session (its ``run.json`` or arena
figures, or with ``--collect`` a triplet log or model in ``transitions/``) is refused before anything
starts. An unfinished one (no ``run.json``: interrupted or failed) may be run into again; its session
logs stay (each session writes a new one in ``logs/``) and the node logs are appended to. A refused
session leaves no session log: the flags are checked against the nodes' ranges first, the estimator
is built last, and a header-only log made before a refusal is removed.

DDS: the session uses ``$ROS_DOMAIN_ID`` if set, otherwise claims a free
domain id (a file lock, as the tests do) so that two sessions on one machine
never hear each other; discovery is localhost-only unless ``--network``.

The program's parts, one job each: :mod:`.session_plan` (the plan of defaults and the
nodes' parameters), :mod:`.supervisor` (the node processes), :mod:`.session_monitor` (the
monitor node), :mod:`.session_figures` (the arena figures) and :mod:`.packages` (where the
installed configs, executables and models are); this module holds the command line and the
collection and teaching loops.

Exit status: 0 when the session has ended and written ``run.json``; 2 when it is refused (an
argument out of range, a bad domain or model file, an ``--out`` holding a finished session or that
cannot be made, a web port in use, a node refusing its configuration, a missing install); 1 when a node
(a person's teacher too) died with a non-zero status (its own one line is the message), the recorder failed,
a file of the session could not be written (a full disk, the session log's folder deleted: the line names the
file, and what was written before stays; a deleted session log is put back first) or the
time ran out (the message names its log); 130 on Ctrl-C or SIGTERM; anything else is
``irldc-session: problem`` and 1 (:mod:`irldc_core.failures`).
"""

from __future__ import annotations

import argparse
import errno
import fcntl
import json
import os
import shutil
import signal
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import rclpy
import yaml
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger
from tqdm import tqdm

from irldc_core import Scorer
from irldc_core.cli import score_table
from irldc_core.domains.arena import ModelFileError, planning_mdp
from irldc_core.estimator import DEMONSTRATION, LEARN, PAUSE, SATISFIED, add_flag
from irldc_core.failures import CONFIG_ERROR_STATUS, FAILED, ConfigError, argument_in_range, command, write_failed
from irldc_core.framework import EXPLORATION
from irldc_core.transitions import logged_lines
from irldc_ros_base import topics
from irldc_ros_base.node_main import BackgroundSpin, Stop, raise_stop

from .domain_ids import claim_domain_id
from .packages import config_dir, executable
from .session_monitor import Monitor
from .session_robot import (ROBOT_PACKAGES, add_robot_arguments, robot_nodes, robot_parameters, robot_problem,
                            robot_remaps, sim_time)
from .session_plan import (ARENA_DEFAULTS, GRID_DEFAULTS, NODES, TEACHERS, Plan, node_parameters, pace,
                           person_parameters)
from .supervisor import Children, SessionFailed, node_argv
from .web_server import page_url
from .worlds import load_world

# Seconds (wall clock) after the learner's "satisfied" before the final request is made without the
# estimator's irldc/estimator_status saying it has read that far (it comes with every record it takes).
ESTIMATOR_SILENT_S = 10.0
# Seconds (wall clock) of replies that hold the same records, fewer than the monitor counted, after which the
# session takes the estimator's word (longer than any one fit: restarts on a 100 × 100 map take tens of seconds).
STALLED_REPLY_S = 120.0

PROG = "irldc-session"
SESSION_KINDS = ("grid", "arena")           # the domain kinds the session's learner body and teacher run
# A finished session's results in --out: never overwritten (a second session there is refused).
RESULT_FILES = ("run.json", "reward.png", "camera.png")
# The session's bag: every contract topic but the ones derived from θ (policy, reward map) and the sim's odometry
# (megabytes; the tracked epuck/pose is recorded).
BAG_EXCLUDE = ("irldc/policy", "irldc/reward_map", "odom")
RECORDER_READY_S = 60.0      # wall seconds for the recorder to come onto the graph


class Refused(ConfigError):
    """The session cannot run with these arguments (one out of range, a missing config): the message says why."""


# Refused before or while the graph starts (exit status 2): a ConfigError (an argument, the domain or model
# file, a node's parameters) or a missing install (FileNotFoundError from packages.executable).
REFUSALS = (ConfigError, FileNotFoundError)


_bits = argument_in_range(float, 0.0, 16.0, "a number of bits")
_domain_id = argument_in_range(int, 0, 232, "a ROS 2 domain id")
_port = argument_in_range(int, 1, 65535, "a TCP port")     # not 0: the session prints the page's URL


def parser():
    p = argparse.ArgumentParser(prog=PROG, description=(
        "A headless IRLDC teaching session on the ROS 2 node graph (learner, reward_estimator, "
        "simulated_teacher; on an arena also sim and tracker, as separate processes on simulated time); "
        "ends with the score table."))
    p.add_argument("--processes", action="store_true", help="run every node as its own process (the built executables)")
    add_robot_arguments(p)
    p.add_argument("--teacher", choices=tuple(TEACHERS), default="simulated",
                   help="who teaches: the simulated teacher (default), a person at the web page teach_web serves "
                        "(its URL is printed), or a person at this terminal (teleop_key)")
    p.add_argument("--web-host", default="127.0.0.1",
                   help="--teacher web: address of the page; any but a loopback one needs the printed token "
                        "(default: %(default)s)")
    p.add_argument("--web-port", type=_port, default=8080, help="--teacher web: port of the page (default: %(default)s)")
    p.add_argument("--domain", default="grid_10x10",
                   help="domain YAML file or shipped name: grid_10x10, arena_a, arena_b (default: %(default)s)")
    p.add_argument("--point", default=None,
                   help="demonstrations: A1..A8, B1..B10 or C (default: A5 on a grid; on an arena "
                        f"{ARENA_DEFAULTS['demo_steps']} steps at {100 * ARENA_DEFAULTS['demo_optimality']:.0f}%% optimality)")
    p.add_argument("--demo-steps", type=int, default=None, help="demonstration steps (instead of --point)")
    p.add_argument("--demo-optimality", type=float, default=None,
                   help="optimality degree of the demonstrations (instead of --point)")
    p.add_argument("--budget", type=int, default=None,
                   help=f"critique budget of the teacher (default: {GRID_DEFAULTS['budget']} on a grid, "
                        f"{ARENA_DEFAULTS['budget']} on an arena)")
    p.add_argument("--satisfied-at", type=float, default=None,
                   help="normalised score at which the teacher is satisfied and stops early (default: none on a "
                        f"grid, critique until the budget is spent; {ARENA_DEFAULTS['satisfied_at']} on an arena)")
    p.add_argument("--transition-model", default=None,
                   help="arena: the §7 transition model (.npz from collect_transitions) to plan on, or 'nominal' "
                        "(default: the model shipped for the arena in epuck_sim/models, else nominal)")
    p.add_argument("--collect", type=int, default=0,
                   help="arena: first drive the robot for this many actions with collect_transitions and plan on "
                        "the model they give (default: 0, use --transition-model)")
    p.add_argument("--real-time-factor", type=float, default=None,
                   help="arena: simulated seconds per wall second, 0 = as fast as possible (default: 0 with the "
                        "simulated teacher, 1 with a person)")
    add_flag(p, "epsilon", "the simulated teacher's true feedback error ε (§4); the estimator estimates it (epsilon_mode)")
    p.add_argument("--reaction-time", type=float, default=None, metavar="S",
                   help="the simulated teacher answers as a person: S seconds after each decision (the median of "
                        "a log-normal delay), so some answers land after the critique window (default: 0, at once)")
    p.add_argument("--slip", type=float, default=None, metavar="P",
                   help="the simulated teacher presses the wrong key with probability P in [0, 1): the critique "
                        "flipped, beside ε; the estimator is not told P (default: 0)")
    p.add_argument("--exploration", choices=EXPLORATION, default="probabilistic", help="learner policy (default: %(default)s)")
    p.add_argument("--ask-threshold", type=_bits, default=0.0, metavar="BITS",
                   help="budget mode (with --exploration active): ask for a critique only where its expected "
                        "information is at least this many bits, act on elsewhere (default: 0, always ask)")
    add_flag(p, "batch", "learner steps per MLIRLDC update")
    p.add_argument("--critique-window", type=float, default=None,
                   help="seconds the learner waits for a critique (default: 0.3 with the simulated teacher, "
                        "5 with a person)")
    p.add_argument("--step-period", type=float, default=None,
                   help="minimum seconds between decisions (default: 0.02 with the simulated teacher, 1 with a person)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--start-delay", type=float, default=0.5,
                   help="seconds (graph clock) the simulated teacher waits after seeing the learner before its "
                        "first demonstration; more gives a recorder started alongside time to match "
                        "(default: %(default)s)")
    p.add_argument("--out", default="out/session",
                   help="folder for run.json, the session log and node logs; one that holds an earlier session's "
                        "run.json (or, with --collect, its transitions) is refused, never overwritten "
                        "(default: %(default)s)")
    p.add_argument("--no-bag", action="store_true",
                   help="do not record the session to a rosbag2 (default: recorded in OUT/bag; irldc-replay "
                        "re-estimates its θ from it)")
    p.add_argument("--timeout", type=float, default=None,
                   help="give up after this many seconds, 0 = never (default: 600 with the simulated teacher, "
                        "never with a person)")
    p.add_argument("--domain-id", type=_domain_id, default=None, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or a free one)")
    p.add_argument("--network", action="store_true", help="discover beyond localhost")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="show the nodes' INFO logs (one-process mode)")
    return p



@command(PROG, own_verbose=True)
def main(argv=None):
    """Run one session (the module docstring); its exit status."""
    args = parser().parse_args(argv)
    pace(args)
    try:
        world, plan, mdp = prepare(args)
        with ros_domain(args):
            return run(args, world, plan, mdp)
    except REFUSALS as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return CONFIG_ERROR_STATUS
    except SessionFailed as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return FAILED


def prepare(args):
    """``(world, plan, planning MDP)`` from the arguments, before anything starts; :class:`Refused` saying why not."""
    try:
        world = load_world(args.domain)
        plan = Plan(args, world)
    except ValueError as exc:             # a DomainError, or a --point parse_point does not know
        raise Refused(exc) from None
    if world.spec.kind not in SESSION_KINDS:
        raise Refused(f"--domain {args.domain}: a {world.spec.kind} domain ({world.spec.source}); {PROG} runs grid "
                      "and arena domains" + (" (the highway: irldc-highway)" if world.spec.kind == "highway" else ""))
    if world.true_theta is None:
        raise Refused(f"{world.spec.source}: true_theta: missing (the simulated teacher needs it)")
    bad = plan.check(args) or robot_problem(args, plan)
    if bad is not None:
        raise Refused(bad)
    if args.teacher == "web":
        check_port(args.web_host, args.web_port)
    if (args.transition_model not in (None, "nominal") or args.collect) and not plan.arena:
        raise Refused("--transition-model and --collect need an arena domain")
    if args.ask_threshold > 0 and args.exploration != "active":
        raise Refused("--ask-threshold needs --exploration active (budget mode asks where the posterior is uncertain)")
    try:
        mdp = planning_mdp(world, plan.model or "")
    except ModelFileError as exc:
        if args.transition_model:
            raise
        # The shipped model was made for the shipped arena file: an edited file plans on the nominal model.
        print(f"{PROG}: note: {exc}; planning on the nominal model", file=sys.stderr)
        plan.model, plan.model_note, mdp = None, "nominal transition model", world.mdp
    make_out(args, plan)
    return world, plan, mdp


def earlier_results(out, plan):
    """What in ``out`` an earlier session left that this one would overwrite ("" if nothing).

    A finished session's ``run.json`` (and the arena figures written with it); with ``--collect``, the
    robot's triplet log or model in ``transitions/``. An unfinished folder (no ``run.json``: a session
    interrupted or failed) may be run into again: its session logs stay (each session writes a new one in
    ``logs/``) and each node's log is appended to, never truncated (:class:`~.supervisor.Children`)."""
    found = [name for name in RESULT_FILES if (out / name).exists()]
    if plan.collect:
        try:
            triplets = logged_lines(out / "transitions" / "triplets.csv")
        except (OSError, ValueError) as exc:          # a FIFO or folder there: not a log to collect into
            raise Refused(f"--out {out}: transitions/triplets.csv: {getattr(exc, 'strerror', None) or exc}") from None
        if triplets:
            found.append(f"transitions/triplets.csv, {triplets} triplets")
        if (out / "transitions" / "model.npz").exists():
            found.append("transitions/model.npz")
    return "; ".join(found)


def make_out(args, plan):
    """Create ``--out`` and its ``logs``; :class:`Refused` if it holds an earlier session's results or cannot
    be made."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise Refused(f"--out {out}: not a folder")
    found = earlier_results(out, plan) if out.is_dir() else ""
    if found:
        raise Refused(f"--out {out}: holds an earlier session's results ({found}); choose another --out or "
                      "remove it")
    try:
        (out / "logs").mkdir(parents=True, exist_ok=True)
        lock = open(out / ".irldc-session.lock", "a")
    except OSError as exc:
        files = [p for p in (out / "logs", out, *out.parents) if p.exists() and not p.is_dir()]
        if files:
            raise Refused(f"--out {out}: cannot create the folder: {files[-1]} is a file") from None
        where = Path(exc.filename or out)
        why = exc.strerror or str(exc)
        if isinstance(exc, FileNotFoundError) and where.parent.is_dir():
            why = f"{where.parent} does not take new folders"     # /proc, /sys: "no such file", yet the parent is there
        raise Refused(f"--out {out}: cannot create the folder {where}: {why}") from None
    try:                 # held while this session runs: two sessions started together never share a folder
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        raise Refused(f"--out {out}: in use by another irldc-session; choose another --out") from None
    args.out_lock = lock


@contextmanager
def ros_domain(args):
    """Set ``ROS_DOMAIN_ID`` (``--domain-id``, ``$ROS_DOMAIN_ID`` or a free one, held while the session runs)
    and the discovery range (localhost unless ``--network``)."""
    lock = None
    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    elif "ROS_DOMAIN_ID" not in os.environ:
        domain_id, lock = claim_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    if not args.network:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
    try:
        yield
    finally:
        if lock is not None:
            lock.close()


def ros_arguments(args):
    """``--ros-args --params-file ...`` for the nodes: irldc_ros's configs; :class:`Refused` if one is missing."""
    configs = [config_dir() / f"{name}.yaml" for name in NODES]
    if args.teacher == "simulated":
        configs += [config_dir() / "headless.yaml"]
    for path in configs:
        if not path.is_file():
            raise Refused(f"{path}: missing (run ./project setup)")
    return ["--ros-args"] + [a for c in configs for a in ("--params-file", str(c))]


def check_port(host, port):
    """:class:`Refused` unless the page can be served on ``host:port`` (bound as teach_web binds it, then closed):
    a port in use would have the session print a URL another program answers."""
    import tornado.netutil
    try:
        sockets = tornado.netutil.bind_sockets(port, address=host)
    except OSError as exc:
        why = exc.strerror or str(exc)
        if exc.errno == errno.EADDRINUSE:
            why = "in use (another program serves there)"
        raise Refused(f"--web-port {port}: cannot serve the page on {host}:{port}: {why}; choose another "
                      "--web-port") from None
    for sock in sockets:
        sock.close()


def bag_path(out):
    """Where this session's bag goes: ``out/bag``, or ``out/bag-2``, … beside an interrupted session's (kept)."""
    path, n = out / "bag", 1
    while path.exists() or path.is_symlink():
        n += 1
        path = out / f"bag-{n}"
    return path


def start_recorder(args, plan, children, out, nodes):
    """Start the ``recorder`` on the session's bag (a new folder in ``out``): a process beside the node processes,
    else a node appended to ``nodes``; the bag's path, None with ``--no-bag``."""
    if args.no_bag:
        return None
    bag = bag_path(out)
    params = {"output": str(bag.resolve()), "exclude": list(BAG_EXCLUDE)}
    if sim_time(args, plan):
        params["use_sim_time"] = True
    if plan.processes:
        children.start("recorder", node_argv(executable("recorder"), [], params, out / "params" / "recorder.yaml"),
                       out / "recorder.log")
    else:
        from .recorder import Recorder
        nodes.append(Recorder(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
    return bag


def wait_for_recorder(children, monitor):
    """Return once the recorder reads the experience stream (before any teacher acts, so that it hears every
    record); :class:`SessionFailed` or the recorder's refusal if it exits first."""
    if "recorder" not in children.procs:
        return                    # a node of this process: its reader is matched as the others are made
    proc = children.procs["recorder"][0]
    topic = monitor.resolve_topic_name(topics.EXPERIENCE.name)
    deadline = time.monotonic() + RECORDER_READY_S
    while not any(i.node_name == "recorder" for i in monitor.get_subscriptions_info_by_topic(topic)):
        if proc.poll() is not None:
            if proc.returncode == CONFIG_ERROR_STATUS:
                raise children.refused("recorder")
            raise SessionFailed(f"the recorder exited with status {proc.returncode}; {children.where('recorder')}\n"
                                f"{children.tail('recorder')}")
        if time.monotonic() > deadline:
            raise SessionFailed(f"the recorder is not on the graph after {RECORDER_READY_S:.0f} s; "
                                f"{children.where('recorder')}")
        time.sleep(0.05)          # the graph is kept up to date by DDS itself: no spinning needed


def stop_recorder(children, bag, nodes):
    """Close the session's bag (the recorder takes what DDS still holds, then closes it); the number of messages
    on ``irldc/experience`` it holds (records and mode changes). :class:`SessionFailed` if the recorder failed."""
    if "recorder" not in children.procs:
        next(node for node in nodes if node.get_name() == "recorder").finish()
        return bag_experience_count(bag)
    children.stop(names=["recorder"], grace=20.0)
    code = children.procs["recorder"][0].returncode
    if code != 0:
        raise SessionFailed(f"the recorder exited with status {code}; {children.where('recorder')}\n"
                            f"{children.tail('recorder')}")
    return bag_experience_count(bag)


def bag_experience_count(bag):
    """Messages on ``irldc/experience`` that the closed bag's ``metadata.yaml`` lists (0 if it cannot be read)."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return sum(int(t["message_count"]) for t in info["topics_with_message_count"]
                   if t["topic_metadata"]["name"] == "/" + topics.EXPERIENCE.name)
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return 0


def run(args, world, plan, mdp):
    """Start the graph, teach until the teacher is satisfied, write the results; 0. Every child stops on exit."""
    out = Path(args.out)
    log_dir = out / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    ros_args = ros_arguments(args) + robot_remaps(args)
    nodes, bars = [], []
    executor = spinner = bag = None
    previous = signal.signal(signal.SIGTERM, raise_stop)
    # In one process the nodes log to this terminal: only warnings, unless --verbose.
    local_args = ros_args + ([] if args.verbose else ["--log-level", "warn"])
    if args.teacher != "simulated":
        # the terminal is the person's (teleop_key) or shows the page's URL: the nodes' lines go to a file
        os.environ.setdefault("ROS_LOG_DIR", str(out.resolve() / "ros-logs"))
        local_args += ["--disable-stdout-logs"]
    rclpy.init(args=None if plan.processes else local_args, signal_handler_options=SignalHandlerOptions.NO)
    t0 = time.monotonic()
    children = Children(timeout=args.timeout, logs=args.out)
    before = set(log_dir.glob("session-*.jsonl"))      # an unfinished session's logs in --out stay as they are
    refused = failed = False
    try:
        bag = start_recorder(args, plan, children, out, nodes)     # first: it comes up while the graph does
        if plan.arena:
            mdp = start_robot(args, plan, world, mdp, children, out, log_dir, bars)
        params = robot_parameters(args, plan, node_parameters(args, plan, log_dir.resolve()))
        scorer = Scorer(mdp, world.true_theta)
        monitor = Monitor(world, scorer, sim_time=sim_time(args, plan))
        executor = SingleThreadedExecutor() if plan.processes else MultiThreadedExecutor(num_threads=4)
        # the recorder hears every record: no teacher acts (and nothing here spins) before it reads them
        ready = (lambda: wait_for_recorder(children, monitor)) if bag is not None else (lambda: None)
        teacher = start_nodes(args, plan, params, ros_args, children, out, nodes, before_teacher=ready)
        ready()
        for node in nodes + [monitor]:
            executor.add_node(node)
        announce(args, world, plan, teacher)
        if args.teacher == "web":
            wait_for_page(args, children)
            print(f"{PROG}: teach at {page_url(args.web_host, args.web_port)}"
                  + (f"?token={args.web_token}" if args.web_token else "")
                  + " — demonstrate, then learn; 'satisfied' on the page ends the session", flush=True)
        spinner = BackgroundSpin(executor, keep_failure=True).start()
        final = teach(args, plan, monitor, children, bars, spin=spinner)
        seconds = time.monotonic() - t0
        recorded = None if bag is None else stop_recorder(children, bag, nodes)
        spinner.check()
        write_results(args, world, plan, mdp, scorer, monitor, final, seconds, bag=bag, recorded=recorded)
        return 0
    except Stop:                # SIGTERM ends the session as Ctrl-C does: "interrupted", exit status 130
        raise KeyboardInterrupt from None
    except REFUSALS:
        refused = True
        raise
    except BaseException:
        failed = True
        raise
    finally:
        for bar in bars:
            bar.close()
        if spinner is not None:
            spinner.stop(timeout=2.0)
        elif executor is not None:
            executor.shutdown(timeout_sec=2.0)
        children.stop()
        late = []               # a node failing to close (its disk full too) after the session's own failure
        for node in nodes:
            hook = getattr(node, "shutdown", None)
            try:
                if hook is not None and rclpy.ok():
                    hook()
            except Exception as exc:      # noqa: BLE001 — said below, or after the failure already in flight
                late.append(exc)
            node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGTERM, previous)
        if refused:             # a refused session is no session: no log of it is left (every node has stopped)
            remove_empty_session_logs(log_dir, before)
            if bag is not None:
                remove_empty_bag(bag)
        if late and not (refused or failed):
            raise late[0]


def remove_empty_session_logs(log_dir, before):
    """Remove the session logs in ``log_dir`` made since ``before`` (a set of paths) that hold only their header."""
    for path in set(log_dir.glob("session-*.jsonl")) - before:
        try:
            with open(path, "rb") as f:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)    # an estimator still writing it holds it: kept
                if len([line for line in f.read().splitlines() if line.strip()]) <= 1:
                    path.unlink()
        except OSError:                                     # BlockingIOError included
            pass


def remove_empty_bag(bag):
    """Remove the bag of a refused session (the recorder has stopped) if it holds no experience record."""
    if bag.is_dir() and (bag / "metadata.yaml").is_file() and bag_experience_count(bag) == 0:
        shutil.rmtree(bag, ignore_errors=True)


def start_robot(args, plan, world, mdp, children, out, log_dir, bars):
    """Arena: start ``sim`` and ``tracker``, and first collect the §7 model with ``--collect``; the planning MDP."""
    params = robot_parameters(args, plan, node_parameters(args, plan, log_dir.resolve()))
    for name in robot_nodes(args):
        children.start(name, node_argv(executable(name, ROBOT_PACKAGES[name]), [], params[name],
                                       out / "params" / f"{name}.yaml"), out / f"{name}.log")
    if not plan.collect:
        return mdp
    plan.model = collect_phase(args, plan, children, out, bars)
    plan.model_note = f"transition model {plan.model} (§7, {plan.collect} actions collected now)"
    return planning_mdp(world, plan.model)


def start_nodes(args, plan, params, ros_args, children, out, nodes, *, before_teacher=lambda: None):
    """Start the learner, the estimator and the teacher (processes, or nodes appended to ``nodes``); the teacher's
    name. ``before_teacher`` is called before a teacher process starts (once the others have)."""
    teacher = TEACHERS[args.teacher]
    if plan.processes:
        for name in NODES[:2]:
            children.start(name, node_argv(executable(name), ros_args, params[name], out / "params" / f"{name}.yaml"),
                           out / f"{name}.log")
    if args.teacher != "simulated" or plan.processes:
        before_teacher()
        # A person's teacher is its own process (teleop_key keeps this terminal), whatever runs the rest; its exit
        # with status 0 is the person ending the session (teleop_key's q).
        person = args.teacher != "simulated"
        if person:
            args.no_progress = True        # the bars count the simulated teacher's plan
        children.start(teacher, node_argv(executable(teacher), ros_args, params[teacher],
                                          out / "params" / f"{teacher}.yaml"),
                       out / f"{teacher}.log", terminal=args.teacher == "keyboard", may_end=person)
    if plan.processes:
        return teacher
    # One process: the nodes are built here (their modules are imported only for this).
    from .learner import Learner
    from .reward_estimator import RewardEstimator
    from .simulated_teacher import SimulatedTeacherNode
    # The estimator last: it opens its session log when built, so a node refusing its parameters comes first.
    # (Nothing runs until every node is built; what the estimator publishes on start is latched.)
    local = ((Learner, "learner"),) + (((SimulatedTeacherNode, "simulated_teacher"),) if args.teacher == "simulated"
                                       else ()) + ((RewardEstimator, "reward_estimator"),)
    for cls, name in local:
        nodes.append(cls(parameter_overrides=[Parameter(k, value=v) for k, v in params[name].items()]))
    return teacher


def announce(args, world, plan, teacher):
    """The session's first line: the domain, the plan, the graph and the ROS domain id."""
    graph = (f"{', '.join(robot_nodes(args))}, learner, reward_estimator, {teacher} as separate processes on "
             + ("sim time" if args.robot == "sim" else "the wall clock (a real e-puck)")
             if plan.arena else "separate processes" if plan.processes else "one process")
    person = person_parameters(args)
    plan_text = (f"demonstrations {plan.demos}, budget {plan.budget} critiques"
                 + (f" (satisfied at {plan.satisfied_at})" if plan.satisfied_at is not None else "")
                 + (f", answered as a person (reaction time {person['reaction_time']:g} s median, slip "
                    f"{person['slip']:g})" if any(person.values()) else "")
                 if args.teacher == "simulated" else f"taught by a person ({teacher})")
    print(f"{PROG}: {world.name}, {plan_text}"
          + f", ε = {args.epsilon}, {args.exploration} exploration"
          + (f" asking at ≥ {args.ask_threshold:g} bit" if args.ask_threshold > 0 else "") + f", {graph}, "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" + (f"; {plan.model_note}" if plan.arena else ""),
          flush=True)


def session_held(log_dir, final, monitor):
    """``(demonstrations, events)``: the demonstration records the estimator holds and its records and mode changes
    together, counted in its session log (the monitor's counts if the log is not this session's or cannot be read)."""
    from irldc_core import experience_log as xlog
    try:
        loaded = xlog.load(xlog.latest_session(log_dir))
    except (OSError, ValueError, TypeError):
        loaded = None
    if loaded is None or loaded.header.get("id") != final.get("session"):
        return monitor.demonstrations, monitor.records
    return (sum(1 for ev in loaded.events if ev[0] != "mode" and ev[1].source == DEMONSTRATION),
            len(loaded.events))


def write_results(args, world, plan, mdp, scorer, monitor, final, seconds, *, bag=None, recorded=None):
    """Print the score table and the final score; write ``run.json`` (and in an arena the figures)."""
    out = Path(args.out)
    theta = np.array(final["theta"])
    final_score = float(scorer.normalised(theta))
    curve = []
    for point in monitor.curve + [(final["critiques"], final_score)]:
        if not curve or point != curve[-1]:         # the estimator re-publishes unchanged θ on mode changes
            curve.append(point)
    crit = np.array([c for c, _ in curve])
    score = np.array([s for _, s in curve])
    print()
    print(score_table(crit, score, scorer.baselines, scorer))
    print(f"\nfinal normalised score {final_score:.3f} after {final['critiques']} critiques "
          f"({final['records']} experience records, {final['updates']} MLIRLDC updates) in {seconds:.1f} s")
    if monitor.estimator_missed:
        print(f"warning: the estimator never received {monitor.estimator_missed} of the learner's records "
              "(see reward_estimator.log); θ was fitted without them")
    if args.ask_threshold > 0:
        print(f"critiques requested at {monitor.requested} of {monitor.decisions} decisions "
              f"(asking at ≥ {args.ask_threshold:g} bit)")
    simulated = args.teacher == "simulated"
    # what the session holds; the simulated teacher's settings only where it taught (a person has none)
    demonstrations, events = session_held(out / "logs", final, monitor)
    if recorded is not None and recorded < events:
        print(f"warning: the bag {bag} holds {recorded} of the session's {events} experience messages (records and "
              "mode changes): the recorder missed some; irldc-replay fits without them", file=sys.stderr)
    summary = {"domain": world.name, "domain_file": world.spec.source, "domain_sha256": world.spec.sha256,
               "teacher": args.teacher, "demonstrations": demonstrations, "critiques": final["critiques"],
               "point": plan.point if simulated else None,
               "demo_steps": plan.demo_steps if simulated else None,
               "demo_optimality": plan.demo_optimality if simulated else None,
               **({name: value if simulated else None for name, value in person_parameters(args).items()}),
               "epsilon": args.epsilon, "exploration": args.exploration, "ask_threshold": args.ask_threshold,
               "decisions": monitor.decisions, "critiques_requested": monitor.requested,
               "records_missed_by_estimator": monitor.estimator_missed,
               "budget": plan.budget if simulated else None,
               "satisfied_at": plan.satisfied_at if simulated else None,
               "seed": args.seed, "processes": plan.processes,
               "bag": None if bag is None else str(bag), "bag_experience_messages": recorded,
               "transition_model": None if plan.model is None else str(plan.model),
               "teacher_score": scorer.baselines.teacher, "random_score": scorer.baselines.random,
               "curve": [{"critiques": int(c), "normalised_score": s} for c, s in curve],
               "final": dict(final, normalised_score=final_score), "seconds": seconds}
    if plan.arena:
        from .session_figures import arena_figures      # matplotlib and the tracker: an arena's only
        nominal = float(Scorer(world.mdp, world.true_theta).normalised(theta))
        print(f"on the nominal transition model the same θ scores {nominal:.3f}")
        summary["final"]["normalised_score_nominal_model"] = nominal
        summary["figures"] = arena_figures(world, mdp, theta, monitor, out)
    try:
        (out / "run.json").write_text(json.dumps(summary, indent=2))
    except OSError as exc:
        raise write_failed(out / "run.json", exc, "cannot write the session's results") from None
    print(f"wrote {out / 'run.json'}; session log in {out / 'logs'}"
          + ("" if bag is None else f"; the session's bag is {bag} (irldc-replay {bag} re-estimates θ)"), flush=True)


def wait_for_page(args, children):
    """Return once teach_web accepts connections (so the URL printed next answers)."""
    host = "127.0.0.1" if args.web_host in ("0.0.0.0", "") else "::1" if args.web_host == "::" else args.web_host
    while True:
        try:
            socket.create_connection((host, args.web_port), timeout=0.5).close()
            return
        except OSError:
            children.check("starting teach_web")
            time.sleep(0.1)


def collect_phase(args, plan, children, out, bars):
    """Drive the robot with ``collect_transitions`` for ``plan.collect`` actions; the §7 model's path."""
    folder = out / "transitions"
    folder.mkdir(parents=True, exist_ok=True)
    log, model = folder / "triplets.csv", folder / "model.npz"
    params = {"domain_file": args.domain, "actions": plan.collect, "log": str(log.resolve()),
              "model": str(model.resolve()), "seed": args.seed, "use_sim_time": True}
    proc = children.start("collect_transitions", node_argv(executable("collect_transitions", "epuck_sim"), [], params,
                                                           out / "params" / "collect_transitions.yaml"),
                          out / "collect_transitions.log")
    children.finished.add("collect_transitions")
    bar = tqdm(total=plan.collect, unit="action", desc="collecting (s, a, s')", disable=args.no_progress,
               dynamic_ncols=True)
    bars.append(bar)
    shown = 0
    while proc.poll() is None:
        time.sleep(0.2)
        children.check("collecting transitions")     # sim and tracker
        if log.is_file():
            done = sum(1 for line in log.read_text().splitlines() if line and not line.startswith("#"))
            bar.update(min(done, plan.collect) - shown)
            shown = min(done, plan.collect)
    bar.close()
    if proc.returncode == CONFIG_ERROR_STATUS:
        raise children.refused("collect_transitions")
    if proc.returncode != 0 or not model.is_file():
        path = out / "collect_transitions.log"
        raise SessionFailed(f"collect_transitions exited with status {proc.returncode}; its log is {path}\n"
                            f"{children.tail('collect_transitions')}")
    return model


def teach(args, plan, monitor, children, bars, spin=None):
    """Follow the session until the teacher is satisfied; the estimator's final update (JSON reply). ``spin``: the
    :class:`BackgroundSpin` of this process's nodes (a node's failure there ends the session with its line)."""
    demo_bar = tqdm(total=plan.demo_steps, unit="step", desc="demonstrating", dynamic_ncols=True,
                    disable=args.no_progress or plan.demo_steps == 0)
    bar = None
    bars.append(demo_bar)
    shown = shown_demos = 0
    shown_score = None
    future = None
    satisfied_at = None          # when the monitor read the learner's "satisfied"
    left_at = None               # when the person's teacher exited with status 0 (the person ended the session)
    last_reply, last_reply_at = None, None
    while True:
        time.sleep(0.05)
        if monitor.demonstrations > shown_demos:
            demo_bar.update(min(monitor.demonstrations, plan.demo_steps) - shown_demos)
            shown_demos = min(monitor.demonstrations, plan.demo_steps)
        if bar is None and monitor.mode in (LEARN, SATISFIED):
            demo_bar.close()
            bar = tqdm(total=plan.budget, unit="critique", desc="teaching", disable=args.no_progress,
                       dynamic_ncols=True)
            bars.append(bar)
        if bar is not None:
            if monitor.critiques > shown:
                bar.update(min(monitor.critiques, plan.budget) - shown)
                shown = min(monitor.critiques, plan.budget)
            if monitor.curve and monitor.curve[-1][1] != shown_score:
                shown_score = monitor.curve[-1][1]
                bar.set_postfix(score=f"{shown_score:.3f}")
        if spin is not None:
            spin.check()
        children.check(f"mode {monitor.mode}, {monitor.critiques} critiques; learner {monitor.learner_mode}, "
                       f"estimator {monitor.estimator_mode}, {monitor.records} records seen, last reply "
                       f"{'none' if last_reply is None else last_reply['records']} records")
        if future is not None and future.done():
            reply = json.loads(future.result().message)
            future = None
            if last_reply is None or reply["records"] != last_reply["records"]:
                last_reply, last_reply_at = reply, time.monotonic()
            # the estimator has everything the learner did (or has said the same for STALLED_REPLY_S: the
            # monitor's count can be off when its reader missed a record; the estimator's log is the record)
            if reply["records"] >= monitor.records or time.monotonic() - last_reply_at > STALLED_REPLY_S:
                if bar is not None:
                    bar.update(max(0, min(reply["critiques"], plan.budget) - shown))
                    bar.close()
                return reply
        # The learner's "satisfied" comes after its last record on the experience stream. Ask only once the
        # estimator has read it there (its irldc/estimator_status says so): a request while it still reads the records
        # would fit part of a batch early and shift every batch after it, a fit no replay of the bag makes.
        # The reply counts what the estimator holds; the request is repeated until that is everything (and
        # made anyway after ESTIMATOR_SILENT_S without word from the estimator's status).
        # The estimator's word counts too, and the teacher's: the monitor may have missed the few records of a
        # short session (under load its reader can be matched after the learner's first messages).
        if SATISFIED in (monitor.learner_mode, monitor.estimator_mode, monitor.mode) and satisfied_at is None:
            satisfied_at = time.monotonic()
        if children.ended and left_at is None and satisfied_at is None:
            # The person quit (teleop_key's q, the page's node ending): the teacher paused the robot as it went;
            # the session says so too, so no robot acts on untaught. The end is then as on "satisfied".
            left_at = time.monotonic()
            print(f"{PROG}: {children.ended[0]} has exited: the person ended the session", flush=True)
            monitor.pause_robot()
        # A person who left: the estimator has read the learner's last mode change (pause) once its word for
        # the learner's mode is the monitor's, so it holds every record.
        left_read = left_at is not None and monitor.learner_mode in (None, PAUSE, SATISFIED) and \
            monitor.estimator_mode == monitor.learner_mode
        ended_at = satisfied_at if satisfied_at is not None else left_at
        if (future is None and ended_at is not None and monitor.update_client.service_is_ready()
                and (monitor.estimator_mode == SATISFIED or left_read
                     or time.monotonic() - ended_at > ESTIMATOR_SILENT_S)):
            future = monitor.update_client.call_async(Trigger.Request())


if __name__ == "__main__":
    sys.exit(main())
