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
When the teacher is satisfied (score threshold or critique budget) it asks the
estimator for a final update (``irldc/update_reward``), prints the score
table (normalised score against critiques, beside the teacher's and a random
policy's) and writes ``run.json``; in an arena also ``reward.png`` (the learned
reward over the arena with the greedy policy's moves) and ``camera.png`` (an
``overhead_camera/image_raw`` frame with its tracked ``epuck/pose`` drawn).
Every child process is stopped on exit, Ctrl-C included.

DDS: the session uses ``$ROS_DOMAIN_ID`` if set, otherwise claims a free
domain id (a file lock, as the tests do) so that two sessions on one machine
never hear each other; discovery is localhost-only unless ``--network``.
"""

from __future__ import annotations

import argparse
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
from irldc_core.failures import command
from irldc_core.framework import EXPLORATION
from irldc_core.points import parse_point

from .domain_ids import claim_domain_id

NODES = ("learner", "reward_estimator", "simulated_teacher")
ROBOT_NODES = ("sim", "tracker")            # epuck_sim, arena domains only
ARENA_DEFAULTS = {"demo_steps": 20, "demo_optimality": 0.8, "budget": 100, "satisfied_at": 0.98,
                  "episode_length": 10}
GRID_DEFAULTS = {"point": "A5", "budget": 150, "satisfied_at": None}
# --teacher: the simulated teacher (headless, as fast as possible) or a person at the web page or the keyboard,
# who needs the robot at real time and time to answer each decision (the learner moves on once answered).
TEACHERS = {"simulated": "simulated_teacher", "web": "teach_web", "keyboard": "teleop_key"}
PACE = {"simulated": {"real_time_factor": 0.0, "critique_window": 0.3, "step_period": 0.02, "timeout": 600.0},
        "person": {"real_time_factor": 1.0, "critique_window": 5.0, "step_period": 1.0, "timeout": 0.0}}


def parser():
    p = argparse.ArgumentParser(prog="irldc-session", description=(
        "A headless IRLDC teaching session on the ROS 2 node graph (learner, reward_estimator, "
        "simulated_teacher; on an arena also sim and tracker, as separate processes on simulated time); "
        "ends with the score table."))
    p.add_argument("--processes", action="store_true", help="run every node as its own process (the built executables)")
    p.add_argument("--teacher", choices=tuple(TEACHERS), default="simulated",
                   help="who teaches: the simulated teacher (default), a person at the web page teach_web serves "
                        "(its URL is printed), or a person at this terminal (teleop_key)")
    p.add_argument("--web-host", default="127.0.0.1",
                   help="--teacher web: address of the page; any but a loopback one needs the printed token "
                        "(default: %(default)s)")
    p.add_argument("--web-port", type=int, default=8080, help="--teacher web: port of the page (default: %(default)s)")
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
    p.add_argument("--epsilon", type=float, default=0.0, help="the teacher's feedback error ε (default: %(default)s)")
    p.add_argument("--exploration", choices=EXPLORATION, default="probabilistic", help="learner policy (default: %(default)s)")
    p.add_argument("--batch", type=int, default=10, help="learner steps per MLIRLDC update (default: %(default)s)")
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
    p.add_argument("--out", default="out/session", help="folder for run.json, the session log and node logs (default: %(default)s)")
    p.add_argument("--timeout", type=float, default=None,
                   help="give up after this many seconds, 0 = never (default: 600 with the simulated teacher, "
                        "never with a person)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or a free one)")
    p.add_argument("--network", action="store_true", help="discover beyond localhost")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="show the nodes' INFO logs (one-process mode)")
    return p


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


def executable(name, package="irldc_ros"):
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f"package {package} is not installed: run ./project setup (colcon build)") from None
    path = Path(prefix) / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable {path}: run ./project setup (colcon build)")
    return path


def shipped_model(world):
    """The §7 model shipped in ``epuck_sim/models`` for this arena (``<name>_transitions.npz``), or None."""
    candidates = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            candidates.append(Path(get_package_share_directory("epuck_sim")) / "models")
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    candidates.append(Path(__file__).resolve().parents[2] / "epuck_sim" / "models")
    for folder in candidates:
        path = folder / f"{world.name}_transitions.npz"
        if path.is_file():
            return path
    return None


class Plan:
    """What the session will do, from the arguments and the domain's kind."""

    def __init__(self, args, world):
        self.arena = world.spec.kind == "arena"
        d = ARENA_DEFAULTS if self.arena else GRID_DEFAULTS
        self.budget = d["budget"] if args.budget is None else args.budget
        self.satisfied_at = d["satisfied_at"] if args.satisfied_at is None else args.satisfied_at
        if args.point is not None:
            pt = parse_point(args.point)
            self.demo_steps, self.demo_optimality, self.point = pt.steps, pt.optimality, args.point
        elif self.arena:
            self.demo_steps, self.demo_optimality, self.point = d["demo_steps"], d["demo_optimality"], None
        else:
            pt = parse_point(d["point"])
            self.demo_steps, self.demo_optimality, self.point = pt.steps, pt.optimality, d["point"]
        if args.demo_steps is not None or args.demo_optimality is not None:
            self.point = None
            self.demo_steps = self.demo_steps if args.demo_steps is None else args.demo_steps
            self.demo_optimality = self.demo_optimality if args.demo_optimality is None else args.demo_optimality
        self.processes = args.processes or self.arena     # the e-puck graph always runs as separate processes
        self.collect = args.collect if self.arena else 0
        self.model = None                                 # the §7 model file, None = nominal
        self.model_note = "nominal transition model"
        if self.arena and not self.collect and args.transition_model != "nominal":
            self.model = Path(args.transition_model) if args.transition_model else shipped_model(world)
            if self.model is not None:
                self.model_note = f"transition model {self.model} (§7)"

    @property
    def demos(self):
        return self.point or f"{self.demo_steps} steps at {self.demo_optimality:.0%}"

    def check(self, args):
        """The first argument out of range, or None."""
        for name, ok in (("budget", self.budget >= 1), ("batch", args.batch >= 1),
                         ("epsilon", 0.0 <= args.epsilon < 1.0), ("critique-window", args.critique_window >= 0),
                         ("demo-steps", self.demo_steps >= 0), ("demo-optimality", 0.0 <= self.demo_optimality <= 1.0),
                         ("collect", args.collect >= 0),
                         ("start-delay", 0.0 <= args.start_delay <= 600.0), ("real-time-factor", 0.0 <= args.real_time_factor <= 100.0)):
            if not ok:
                return name
        return None


def node_parameters(args, plan, log_dir):
    model = {} if plan.model is None else {"transition_model": str(Path(plan.model).resolve())}
    clock = {"use_sim_time": True} if plan.arena else {}
    params = {
        "learner": {"domain_file": args.domain, "domain_mode": "epuck" if plan.arena else "grid",
                    "exploration": args.exploration, "critique_window": args.critique_window,
                    "step_period": args.step_period, "seed": args.seed, **clock},
        "reward_estimator": {"domain_file": args.domain, "epsilon": args.epsilon, "batch": args.batch,
                             "batch_mode": "steps", "log_dir": str(log_dir), "resume": False, **model, **clock},
        "simulated_teacher": {"domain_file": args.domain, "demo_steps": plan.demo_steps,
                              "demo_optimality": float(plan.demo_optimality), "epsilon": args.epsilon,
                              "critique_budget": plan.budget,
                              "satisfied_score": 2.0 if plan.satisfied_at is None else plan.satisfied_at,
                              "seed": args.seed + 1, "start_delay": float(args.start_delay), **model, **clock},
    }
    if plan.arena:
        # Entering learn mode the estimator refits on the demonstrations; sim time runs faster than the
        # wall clock here, so give it more simulated seconds before the learner acts on the old policy.
        params["learner"]["policy_timeout"] = 30.0
        # Each episode starts on a start state of the domain (the sim puts the robot there, as a person
        # would): short episodes spread the demonstrations and the critiques over the arena.
        params["learner"]["respawn_service"] = "sim/respawn"
        params["learner"]["episode_length"] = ARENA_DEFAULTS["episode_length"]
        params["sim"] = {"domain_file": args.domain, "real_time_factor": float(args.real_time_factor),
                         "seed": args.seed, **clock}
        params["tracker"] = {"domain_file": args.domain, **clock}
    token = {"token": args.web_token} if args.web_token else {}
    params["teach_web"] = {"domain_file": args.domain, "host": args.web_host, "port": args.web_port,
                           **token, **model, **clock}
    params["teleop_key"] = {"domain_file": args.domain, **clock}
    return params


def pace(args):
    """Fill in the options whose default depends on who teaches (PACE)."""
    for key, value in PACE["simulated" if args.teacher == "simulated" else "person"].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.timeout <= 0:
        args.timeout = float("inf")
    args.web_token = ""
    if args.teacher == "web":
        from .web_server import is_loopback
        if not is_loopback(args.web_host):
            import secrets
            args.web_token = secrets.token_urlsafe(16)


def ros_argv(exe_path, ros_args, params):
    return [str(exe_path)] + ros_args + [a for k, v in params.items() for a in ("-p", f"{k}:={_ros_value(v)}")]


def _ros_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


class Children:
    """The node processes; stopped with SIGINT, then SIGKILL, whatever happens."""

    def __init__(self):
        self.procs = {}
        self.finished = set()          # names that were meant to exit (collect_transitions)

    def start(self, name, argv, log_path, *, terminal=False):
        """``terminal``: the child keeps this terminal (the keyboard teacher); otherwise it logs to ``log_path``."""
        log = open(os.devnull if terminal else log_path, "w")
        out = {} if terminal else {"stdout": log, "stderr": subprocess.STDOUT, "stdin": subprocess.DEVNULL}
        self.procs[name] = (subprocess.Popen(argv, **out), log, log_path)
        return self.procs[name][0]

    def dead(self):
        return [(name, p.returncode, path) for name, (p, _, path) in self.procs.items()
                if name not in self.finished and p.poll() is not None]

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


class SessionFailed(RuntimeError):
    """A child died, or the session ran out of time: the message says which and where its log is."""


def make_monitor(world, scorer, sim_time=False):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from . import messages as m
    from irldc_ros_base import topics

    class Monitor(Node):
        """Follows the session: critiques used, θ after each update, the teacher's mode; grabs a camera frame."""

        def __init__(self):
            super().__init__("session_monitor", parameter_overrides=[Parameter("use_sim_time", value=sim_time)])
            self.critiques = 0
            self.demonstrations = 0
            self.records = 0
            self.mode = None
            self.learner_mode = None
            self.curve = []            # (critiques, normalised score)
            self.frames, self.poses = {}, {}
            self.K = None
            self.capture = None        # (rgb (h, w, 3), (x, y, yaw)) of one frame and its tracked pose
            self.update_client = self.create_client(Trigger, topics.UPDATE_REWARD)
            topics.subscription(self, topics.EXPERIENCE, self.on_experience)
            topics.subscription(self, topics.REWARD, self.on_reward)
            topics.subscription(self, topics.MODE, self.on_mode)

        def on_experience(self, msg):
            try:
                e = m.unpack_experience(msg, world.n_states, world.n_actions, mode_changes=True)
            except m.MessageError:
                return
            if isinstance(e, m.ModeChange):
                self.learner_mode = e.mode        # in order: every record of the learner is before it
                return
            self.records += 1
            self.demonstrations += int(e.source == m.DEMONSTRATION)
            self.critiques += int(e.source == m.OWN and e.critique != m.NONE)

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

        # ---- one camera frame with the pose the tracker found in it (arena only, at the end)
        def start_capture(self):
            topics.subscription(self, topics.IMAGE, self.on_image)
            topics.subscription(self, topics.CAMERA_INFO, self.on_camera_info)
            topics.subscription(self, topics.POSE, self.on_pose)

        def on_camera_info(self, msg):
            self.K = np.array(msg.k, dtype=float).reshape(3, 3)

        def on_image(self, msg):
            if msg.encoding != "rgb8" or len(msg.data) != msg.step * msg.height:
                return
            rows = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)
            self.frames[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = rows[:, :3 * msg.width].reshape(
                msg.height, msg.width, 3)
            self._match()

        def on_pose(self, msg):
            from irldc_ros_base.conversions import quaternion_yaw
            p = msg.pose
            self.poses[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = (
                p.position.x, p.position.y, quaternion_yaw(p.orientation))
            self._match()

        def _match(self):
            # The tracker stamps a pose with its image's stamp: a shared stamp is a frame and its pose.
            both = sorted(set(self.frames) & set(self.poses))
            if both and self.K is not None and self.capture is None:
                self.capture = (self.frames[both[-1]], self.poses[both[-1]])
            for store in (self.frames, self.poses):
                for key in sorted(store)[:-30]:
                    del store[key]

    return Monitor()


@command("irldc-session", own_verbose=True)
def main(argv=None):
    args = parser().parse_args(argv)
    pace(args)
    from .bodies import ModelFileError, load_world, planning_mdp
    try:
        world = load_world(args.domain)
        plan = Plan(args, world)
    except (DomainError, ValueError) as exc:
        print(f"irldc-session: {exc}", file=sys.stderr)
        return 2
    if world.true_theta is None:
        print(f"irldc-session: {world.spec.source}: true_theta: missing (the simulated teacher needs it)",
              file=sys.stderr)
        return 2
    bad = plan.check(args)
    if bad is not None:
        print(f"irldc-session: --{bad} is out of range", file=sys.stderr)
        return 2
    if (args.transition_model not in (None, "nominal") or args.collect) and not plan.arena:
        print("irldc-session: --transition-model and --collect need an arena domain", file=sys.stderr)
        return 2
    try:
        mdp = planning_mdp(world, plan.model or "")
    except ModelFileError as exc:
        if args.transition_model:
            print(f"irldc-session: {exc}", file=sys.stderr)
            return 2
        # The shipped model was made for the shipped arena file: an edited file plans on the nominal model.
        print(f"irldc-session: note: {exc}; planning on the nominal model", file=sys.stderr)
        plan.model, plan.model_note, mdp = None, "nominal transition model", world.mdp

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
    configs = [config_dir() / f"{name}.yaml" for name in NODES]
    if args.teacher == "simulated":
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
    from tqdm import tqdm

    from irldc_core.failures import ConfigError
    from irldc_ros_base.node_main import Stop, raise_stop

    children = Children()
    nodes = []
    previous = signal.signal(signal.SIGTERM, raise_stop)
    # In one process the nodes log to this terminal: only warnings, unless --verbose.
    local_args = ros_args + ([] if args.verbose else ["--log-level", "warn"])
    rclpy.init(args=None if plan.processes else local_args, signal_handler_options=SignalHandlerOptions.NO)
    status = 1
    bars = []
    executor = None
    spinner = None
    t0 = time.monotonic()
    try:
        if plan.arena:
            params = node_parameters(args, plan, log_dir.resolve())
            for name in ROBOT_NODES:
                children.start(name, ros_argv(executable(name, "epuck_sim"), ["--ros-args"], params[name]),
                               out / f"{name}.log")
            if plan.collect:
                plan.model = collect_phase(args, plan, children, out, tqdm, bars, t0)
                plan.model_note = f"transition model {plan.model} (§7, {plan.collect} actions collected now)"
                mdp = planning_mdp(world, plan.model)
        params = node_parameters(args, plan, log_dir.resolve())
        scorer = Scorer(mdp, world.true_theta)
        monitor = make_monitor(world, scorer, sim_time=plan.arena)
        teacher = TEACHERS[args.teacher]
        if args.teacher != "simulated":
            # A person's teacher is its own process (teleop_key keeps this terminal), whatever runs the rest.
            args.no_progress = True        # the bars count the simulated teacher's plan
            children.start(teacher, ros_argv(executable(teacher), ros_args, params[teacher]), out / f"{teacher}.log",
                           terminal=args.teacher == "keyboard")
        if plan.processes:
            executor = SingleThreadedExecutor()
            for name in NODES[:2] + ((teacher,) if args.teacher == "simulated" else ()):
                children.start(name, ros_argv(executable(name), ros_args, params[name]), out / f"{name}.log")
        else:
            from .learner import Learner
            from .reward_estimator import RewardEstimator
            from .simulated_teacher import SimulatedTeacherNode
            executor = MultiThreadedExecutor(num_threads=4)
            local = ((RewardEstimator, "reward_estimator"), (Learner, "learner"),
                     (SimulatedTeacherNode, "simulated_teacher"))
            for cls, name in local[:3 if args.teacher == "simulated" else 2]:
                overrides = [Parameter(k, value=v) for k, v in params[name].items()]
                try:
                    nodes.append(cls(parameter_overrides=overrides))
                except ConfigError as exc:
                    print(f"irldc-session: {exc}", file=sys.stderr)
                    return 2
        for node in nodes + [monitor]:
            executor.add_node(node)

        graph = (f"sim, tracker, learner, reward_estimator, {teacher} as separate processes on sim time"
                 if plan.arena else "separate processes" if plan.processes else "one process")
        plan_text = (f"demonstrations {plan.demos}, budget {plan.budget} critiques"
                     + (f" (satisfied at {plan.satisfied_at})" if plan.satisfied_at is not None else "")
                     if args.teacher == "simulated" else f"taught by a person ({teacher})")
        print(f"irldc-session: {world.name}, {plan_text}"
              + f", ε = {args.epsilon}, {args.exploration} exploration, {graph}, "
              f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" + (f"; {plan.model_note}" if plan.arena else ""),
              flush=True)
        if args.teacher == "web":
            wait_for_page(args, children, t0)
            from .web_server import page_url
            print(f"irldc-session: teach at {page_url(args.web_host, args.web_port)}"
                  + (f"?token={args.web_token}" if args.web_token else "")
                  + " — demonstrate, then learn; 'satisfied' on the page ends the session", flush=True)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        final = teach(args, plan, monitor, children, out, tqdm, bars, t0)
        seconds = time.monotonic() - t0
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
        summary = {"domain": world.name, "domain_file": world.spec.source, "domain_sha256": world.spec.sha256,
                   "point": plan.point, "demo_steps": plan.demo_steps, "demo_optimality": plan.demo_optimality,
                   "epsilon": args.epsilon, "exploration": args.exploration,
                   "budget": plan.budget, "seed": args.seed, "processes": plan.processes,
                   "transition_model": None if plan.model is None else str(plan.model),
                   "teacher_score": scorer.baselines.teacher, "random_score": scorer.baselines.random,
                   "curve": [{"critiques": int(c), "normalised_score": s} for c, s in curve],
                   "final": dict(final, normalised_score=final_score), "seconds": seconds}
        if plan.arena:
            nominal = float(Scorer(world.mdp, world.true_theta).normalised(theta))
            print(f"on the nominal transition model the same θ scores {nominal:.3f}")
            summary["final"]["normalised_score_nominal_model"] = nominal
            summary["figures"] = arena_figures(world, mdp, theta, monitor, out)
        (out / "run.json").write_text(json.dumps(summary, indent=2))
        print(f"wrote {out / 'run.json'}; session log in {log_dir}")
        status = 0
    except (KeyboardInterrupt, Stop):
        print("\nirldc-session: interrupted", file=sys.stderr)
        status = 130
    except SessionFailed as exc:
        print(f"irldc-session: {exc}", file=sys.stderr)
        status = 1
    except (FileNotFoundError, ModelFileError) as exc:
        print(f"irldc-session: {exc}", file=sys.stderr)
        status = 2
    finally:
        for bar in bars:
            bar.close()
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


def _check_alive(children, args, t0, what):
    dead = children.dead()
    if dead:
        name, code, path = dead[0]
        raise SessionFailed(f"{name} exited with status {code}; its log is {path}\n{_tail(path)}")
    if time.monotonic() - t0 > args.timeout:
        raise SessionFailed(f"no result after {args.timeout:.0f} s ({what}); node logs in {args.out}")


def wait_for_page(args, children, t0):
    """Return once teach_web accepts connections (so the URL printed next answers)."""
    import socket
    host = "127.0.0.1" if args.web_host in ("0.0.0.0", "") else "::1" if args.web_host == "::" else args.web_host
    while True:
        try:
            socket.create_connection((host, args.web_port), timeout=0.5).close()
            return
        except OSError:
            _check_alive(children, args, t0, "starting teach_web")
            time.sleep(0.1)


def collect_phase(args, plan, children, out, tqdm, bars, t0):
    """Drive the robot with ``collect_transitions`` for ``plan.collect`` actions; the §7 model's path."""
    folder = out / "transitions"
    folder.mkdir(parents=True, exist_ok=True)
    log, model = folder / "triplets.csv", folder / "model.npz"
    params = {"domain_file": args.domain, "actions": plan.collect, "log": str(log.resolve()),
              "model": str(model.resolve()), "seed": args.seed, "use_sim_time": True}
    proc = children.start("collect_transitions", ros_argv(executable("collect_transitions", "epuck_sim"),
                                                          ["--ros-args"], params), out / "collect_transitions.log")
    children.finished.add("collect_transitions")
    bar = tqdm(total=plan.collect, unit="action", desc="collecting (s, a, s')", disable=args.no_progress,
               dynamic_ncols=True)
    bars.append(bar)
    shown = 0
    while proc.poll() is None:
        time.sleep(0.2)
        _check_alive(children, args, t0, "collecting transitions")     # sim and tracker
        if log.is_file():
            done = sum(1 for line in log.read_text().splitlines() if line and not line.startswith("#"))
            bar.update(min(done, plan.collect) - shown)
            shown = min(done, plan.collect)
    bar.close()
    if proc.returncode != 0 or not model.is_file():
        path = out / "collect_transitions.log"
        raise SessionFailed(f"collect_transitions exited with status {proc.returncode}; its log is {path}\n"
                            f"{_tail(path)}")
    return model


def teach(args, plan, monitor, children, out, tqdm, bars, t0):
    """Follow the session until the teacher is satisfied; the estimator's final update (JSON reply)."""
    from std_srvs.srv import Trigger
    demo_bar = tqdm(total=plan.demo_steps, unit="step", desc="demonstrating", dynamic_ncols=True,
                    disable=args.no_progress or plan.demo_steps == 0)
    bar = None
    bars.append(demo_bar)
    shown = shown_demos = 0
    shown_score = None
    future = None
    while True:
        time.sleep(0.05)
        if monitor.demonstrations > shown_demos:
            demo_bar.update(min(monitor.demonstrations, plan.demo_steps) - shown_demos)
            shown_demos = min(monitor.demonstrations, plan.demo_steps)
        if bar is None and monitor.mode in ("learn", "satisfied"):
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
        _check_alive(children, args, t0, f"mode {monitor.mode}, {monitor.critiques} critiques")
        if future is not None and future.done():
            reply = json.loads(future.result().message)
            future = None
            if reply["records"] >= monitor.records:     # the estimator has everything the learner did
                if bar is not None:
                    bar.update(max(0, min(reply["critiques"], plan.budget) - shown))
                    bar.close()
                return reply
        # The learner's "satisfied" comes after its last record on the experience stream; the reply
        # counts what the estimator holds, and the request is repeated until that is everything.
        if (future is None and monitor.learner_mode == "satisfied" and monitor.update_client.service_is_ready()):
            future = monitor.update_client.call_async(Trigger.Request())


def arena_figures(world, mdp, theta, monitor, out, timeout=30.0):
    """``reward.png`` and ``camera.png`` in ``out``; their paths (camera None if no frame came)."""
    from epuck_sim.figures import camera_figure, reward_figure
    from epuck_sim.tracking import TrackingError
    figures = {"reward": str(reward_figure(out / "reward.png", world, theta, mdp=mdp))}
    monitor.start_capture()
    deadline = time.monotonic() + timeout
    while monitor.capture is None and time.monotonic() < deadline:
        time.sleep(0.05)
    figures["camera"] = None
    if monitor.capture is None:
        print(f"irldc-session: no camera frame with a tracked pose within {timeout:.0f} s: no camera.png",
              file=sys.stderr)
    else:
        rgb, pose = monitor.capture
        try:
            figures["camera"] = str(camera_figure(out / "camera.png", rgb, monitor.K, world, pose))
        except (TrackingError, OSError, ValueError) as exc:    # not worth losing the run for: say why
            print(f"irldc-session: camera.png not written: {exc}", file=sys.stderr)
    print(f"wrote {figures['reward']}" + (f" and {figures['camera']}" if figures["camera"] else ""))
    return figures


def _tail(path, lines=20):
    try:
        return "".join(Path(path).read_text(errors="replace").splitlines(True)[-lines:])
    except OSError:
        return ""


if __name__ == "__main__":
    sys.exit(main())
