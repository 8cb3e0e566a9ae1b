"""The session's graph at work: the robot (sim, tracker, the §7 collection), the learner, estimator and teacher
started, and the loop that follows the teaching to the estimator's final update."""

from __future__ import annotations

import json
import os
import socket
import time

from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from tqdm import tqdm

from irldc_core.domains.arena import planning_mdp
from irldc_core.estimator import LEARN, PAUSE, SATISFIED
from irldc_core.failures import CONFIG_ERROR_STATUS

from .packages import executable
from .session_plan import NODES, PROG, TEACHERS, node_parameters, person_parameters
from .session_robot import ROBOT_PACKAGES, robot_nodes, robot_parameters
from .supervisor import SessionFailed, node_argv

# Seconds (wall clock) after the end before the session says, once, what it waits for (it decides nothing by it).
SAY_WAITING_S = 10.0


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
          + (f", the teacher's ε = {args.epsilon} (estimated, not told)" if args.teacher == "simulated"
             else ", the teacher's ε estimated") + f", {args.exploration} exploration"
          + (f" asking at ≥ {args.ask_threshold:g} bit" if args.ask_threshold > 0 else "") + f", {graph}, "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" + (f"; {plan.model_note}" if plan.arena else ""),
          flush=True)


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
    last_reply, waiting_said = None, False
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
                       f"estimator {monitor.estimator_mode}, {monitor.records} records seen (last step "
                       f"{monitor.last_step}), the estimator read to step {monitor.estimator_next - 1}, last reply "
                       f"{'none' if last_reply is None else last_reply['records']} records")
        if future is not None and future.done():
            last_reply = reply = json.loads(future.result().message)
            future = None
            # the estimator holds every step the session saw (its next_step is past the learner's last record;
            # the monitor's record count can be low when its reader missed some, the steps cannot be passed)
            if reply["next_step"] > monitor.last_step:
                if bar is not None:
                    bar.update(max(0, min(reply["critiques"], plan.budget) - shown))
                    bar.close()
                return reply
        # The learner's "satisfied" comes after its last record on the experience stream. Ask only once the
        # estimator has read it there (its irldc/estimator_status says so): a request while it still reads the records
        # would fit part of a batch early and shift every batch after it, a fit no replay of the bag makes. No timer
        # asks instead: an estimator that exits ends the session (children.check, spin.check) with its log's tail.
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
            monitor.estimator_mode == monitor.learner_mode and monitor.estimator_next > monitor.last_step
        ended_at = satisfied_at if satisfied_at is not None else left_at
        read = monitor.estimator_mode == SATISFIED or left_read
        if future is None and ended_at is not None and read and monitor.update_client.service_is_ready():
            future = monitor.update_client.call_async(Trigger.Request())
        if ended_at is not None and not read and not waiting_said and time.monotonic() - ended_at > SAY_WAITING_S:
            waiting_said = True
            print(f"{PROG}: waiting for the reward estimator to read the learner's last record (step "
                  f"{monitor.last_step}; its status says it read to step {monitor.estimator_next - 1})", flush=True)
