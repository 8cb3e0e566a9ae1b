"""``irldc-session``: a headless teaching session on the ROS 2 node graph (docs/GUIDE.md, "Sessions").

A grid domain runs the learner (``domain_mode: grid``), the reward estimator and the teacher in this
process (a ``MultiThreadedExecutor``) or as separate processes (``--processes``); an arena domain (the
main job) runs the e-puck graph, every node its own process on simulated time: ``sim`` and ``tracker``,
optionally ``collect_transitions`` first (``--collect``, ALGORITHM.md §7), then the learner (``domain_mode:
epuck``), the estimator and the teacher. ``--teacher web|keyboard`` puts a person in the simulated
teacher's place (``teach_web``, ``teleop_key``); ``--reaction-time`` and ``--slip`` make the simulated
teacher answer as a person would (:mod:`irldc_core.person`). Every session is recorded to ``--out``'s
``bag`` (``--no-bag`` not). When the teacher is satisfied the estimator's final update is asked for, the
score table printed and ``run.json`` written (and in an arena ``reward.png`` and ``camera.png``).
Results are never overwritten; DDS: ``$ROS_DOMAIN_ID`` or a free domain id claimed, localhost-only
discovery unless ``--network``.

Its parts: :mod:`.session_plan` (defaults, refusals, the nodes' parameters), :mod:`.session_teach` (the
graph started and the teaching followed), :mod:`.session_bag` (the recorder), :mod:`.session_out`
(``--out`` and the results), :mod:`.session_monitor`, :mod:`.session_figures`, :mod:`.supervisor` (the
node processes); this module holds the command line and the run.

Exit status: 0 when the session has ended and written ``run.json``; 2 when it is refused (an argument out
of range, a bad domain or model file, an ``--out`` holding a finished session or that cannot be made, a web
port in use, a node refusing its configuration, a missing install); 1 when a node died with a non-zero
status (its own line is the message), the recorder failed, a file of the session could not be written (the
line names the file; what was written stays) or the time ran out; 130 on Ctrl-C or SIGTERM; anything else is
``irldc-session: problem`` and 1 (:mod:`irldc_core.failures`).
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from irldc_core import Scorer
from irldc_core.domains import registry
from irldc_core.domains.arena import ModelFileError, planning_mdp
from irldc_core.estimator import add_flag
from irldc_core.failures import CONFIG_ERROR_STATUS, FAILED, argument_in_range, command
from irldc_core.framework import EXPLORATION
from irldc_ros_base.node_main import BackgroundSpin, Stop, raise_stop

from .domain_ids import claim_domain_id
from .packages import config_dir
from .session_bag import remove_empty_bag, start_recorder, stop_recorder, wait_for_recorder
from .session_monitor import Monitor
from .session_out import make_out, remove_empty_session_logs, write_results
from .session_robot import add_robot_arguments, robot_parameters, robot_problem, robot_remaps, sim_time
from .session_plan import (ARENA_DEFAULTS, GRID_DEFAULTS, NODES, PROG, REFUSALS, TEACHERS, Plan, Refused,  # noqa: F401
                           node_parameters, pace)
from .session_teach import announce, start_nodes, start_robot, teach, wait_for_page
from .supervisor import Children, SessionFailed
from .web_server import page_url
from .worlds import load_world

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
    runner = registry.kind(world.spec).session
    if runner != PROG:
        raise Refused(f"--domain {args.domain}: a {world.spec.kind} domain ({world.spec.source}); {PROG} runs "
                      + " and ".join(k.name for k in registry.KINDS.values() if k.session == PROG)
                      + f" domains (the {world.spec.kind}: {runner})")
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
        monitor = Monitor(world, scorer, sim_time=sim_time(args, plan), remaps=robot_remaps(args))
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


if __name__ == "__main__":
    sys.exit(main())
