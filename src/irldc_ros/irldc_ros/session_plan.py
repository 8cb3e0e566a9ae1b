"""The plan of an ``irldc-session``: its defaults, filled in from the arguments and the domain's kind,
and the parameters every node of the graph is started with.

:class:`Plan` holds what the session will do (demonstrations, budget, the §7 model, one process or
many); :func:`pace` fills in the options whose default depends on who teaches; and
:func:`node_parameters` gives each node's ``-p`` parameters — the ones ``record_fixture.py`` starts
the graph with too.
"""

from __future__ import annotations

import secrets
from pathlib import Path

from irldc_core.domains import registry
from irldc_core.estimator import flag_problem
from irldc_core.failures import ConfigError
from irldc_core.limits import INT32_MAX
from irldc_core.points import parse_point
from irldc_ros_base.params import (MAX_BUDGET, MAX_COLLECT, MAX_DEMO_STEPS, MAX_SATISFIED, MAX_SECONDS,
                                     MIN_SATISFIED)

PERSON_DEFAULTS = {"reaction_time": 0.0, "slip": 0.0}      # the simulated teacher answers at once, never slips

from .packages import shipped_model
from .web_server import is_loopback

PROG = "irldc-session"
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


class Refused(ConfigError):
    """The session cannot run with these arguments (one out of range, a missing config): the message says why."""


# Refused before or while the graph starts (exit status 2): a ConfigError (an argument, the domain or model
# file, a node's parameters) or a missing install (FileNotFoundError from packages.executable).
REFUSALS = (ConfigError, FileNotFoundError)


class Plan:
    """What the session will do, from the arguments and the domain's kind."""

    def __init__(self, args, world):
        self.arena = registry.kind(world.spec).robot      # the e-puck's graph: sim, tracker, sim time, §7 model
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
        """The first argument out of range, as ``"--name VALUE: must be RANGE"``, or None.

        The ranges are the nodes' own (their ``declare`` ranges, :data:`MAX_BUDGET` and the rest): a session these
        accept is one every node accepts, so a refusal names the flag the user typed, before any node
        is built (and before the estimator opens a session log)."""
        satisfied = self.satisfied_at
        for name, value, ok, allowed in (
                ("budget", self.budget, 1 <= self.budget <= MAX_BUDGET, f"1..{MAX_BUDGET} critiques"),
                ("satisfied-at", satisfied, satisfied is None or MIN_SATISFIED <= satisfied <= MAX_SATISFIED,
                 f"a normalised score in {MIN_SATISFIED:g}..{MAX_SATISFIED:g} (above 1: never satisfied, the "
                 "budget ends the session)"),
                ("critique-window", args.critique_window, 0.0 <= args.critique_window <= MAX_SECONDS,
                 f"0..{MAX_SECONDS:g} seconds"),
                ("step-period", args.step_period, 0.0 <= args.step_period <= MAX_SECONDS,
                 f"0..{MAX_SECONDS:g} seconds"),
                ("demo-steps", self.demo_steps, 0 <= self.demo_steps <= MAX_DEMO_STEPS, f"0..{MAX_DEMO_STEPS} steps"),
                ("demo-optimality", self.demo_optimality, 0.0 <= self.demo_optimality <= 1.0, "0..1"),
                ("collect", args.collect, 0 <= args.collect <= MAX_COLLECT, f"0..{MAX_COLLECT} actions"),
                ("start-delay", args.start_delay, 0.0 <= args.start_delay <= 600.0, "0..600 seconds"),
                ("real-time-factor", args.real_time_factor, 0.0 <= args.real_time_factor <= 100.0, "0..100"),
                ("timeout", args.timeout, args.timeout >= 0, "0 (never) or more seconds"),
                # the teacher draws from seed + 1; -1 would make the nodes pick a fresh, unrecorded seed
                ("seed", args.seed, 0 <= args.seed < INT32_MAX, f"0..{INT32_MAX - 1}")):
            if not ok:                              # NaN fails every comparison, so it lands here too
                return f"--{name} {value:g}: must be {allowed}" if isinstance(value, float) else \
                    f"--{name} {value}: must be {allowed}"
        return person_problem(args) or flag_problem(args, ("batch", "epsilon"))    # the estimator's own ranges


def person_problem(args):
    """The first of ``--reaction-time`` and ``--slip`` out of range (the simulated teacher's ``reaction_time`` and
    ``slip``), or given with a person teaching, as one line; None."""
    for name, value, ok, allowed in (
            ("reaction-time", args.reaction_time, value_ok(args.reaction_time, lambda v: 0.0 <= v <= MAX_SECONDS),
             f"0..{MAX_SECONDS:g} seconds (the median of the simulated teacher's reaction time)"),
            ("slip", args.slip, value_ok(args.slip, lambda v: 0.0 <= v < 1.0),
             "a probability in [0, 1) (the simulated teacher's wrong keys)")):
        if not ok:
            return f"--{name} {value:g}: must be {allowed}"
        if value is not None and args.teacher != "simulated":
            return f"--{name}: models the simulated teacher; --teacher {args.teacher} is a person, who has their own"
    return None


def value_ok(value, rule):
    return value is None or bool(rule(value))


def node_parameters(args, plan, log_dir):
    """``{node: {parameter: value}}`` for every node the session may start (``log_dir``: the estimator's log)."""
    model = {} if plan.model is None else {"transition_model": str(Path(plan.model).resolve())}
    clock = {"use_sim_time": True} if plan.arena else {}
    params = {
        "learner": {"domain_file": args.domain, "domain_mode": "epuck" if plan.arena else "grid",
                    "exploration": args.exploration, "ask_threshold": float(args.ask_threshold),
                    "critique_window": args.critique_window,
                    "step_period": args.step_period, "seed": args.seed, **clock,
                    # a simulated teacher outpaces the fits: act each batch on the fit before it (§6)
                    "follow_fits": args.teacher == "simulated"},
        "reward_estimator": {"domain_file": args.domain, "epsilon": args.epsilon, "batch": args.batch,
                             "publish_warm": args.teacher != "simulated",
                             "batch_mode": "steps", "log_dir": str(log_dir), "resume": False, **model, **clock},
        "simulated_teacher": {"domain_file": args.domain, "demo_steps": plan.demo_steps,
                              "demo_optimality": float(plan.demo_optimality), "epsilon": args.epsilon,
                              "critique_budget": plan.budget,
                              "satisfied_score": 2.0 if plan.satisfied_at is None else plan.satisfied_at,
                              "seed": args.seed + 1, "start_delay": float(args.start_delay),
                              **person_parameters(args), **model, **clock},
    }
    if plan.arena:
        # Each episode starts on a start state of the domain (the sim puts the robot there, as a person
        # would): short episodes spread the demonstrations and the critiques over the arena.
        params["learner"]["respawn_service"] = "sim/respawn"
        params["learner"]["episode_length"] = ARENA_DEFAULTS["episode_length"]
        params["sim"] = {"domain_file": args.domain, "real_time_factor": float(args.real_time_factor),
                         "seed": args.seed, **clock}
        params["tracker"] = {"domain_file": args.domain, **clock}
    token = {"token": args.web_token} if args.web_token else {}
    # results_dir: where the page says the results are once the session has ended
    params["teach_web"] = {"domain_file": args.domain, "host": args.web_host, "port": args.web_port,
                           "results_dir": str(Path(args.out).resolve()), **token, **model, **clock}
    params["teleop_key"] = {"domain_file": args.domain, **clock}
    return params


def person_parameters(args):
    """The simulated teacher's ``reaction_time`` and ``slip`` from ``--reaction-time`` and ``--slip``."""
    return {name: float(PERSON_DEFAULTS[name] if getattr(args, name, None) is None else getattr(args, name))
            for name in PERSON_DEFAULTS}


def pace(args):
    """Fill in the options whose default depends on who teaches (PACE)."""
    for key, value in PACE["simulated" if args.teacher == "simulated" else "person"].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.timeout == 0:
        args.timeout = float("inf")
    args.web_token = ""
    if args.teacher == "web":
        if not is_loopback(args.web_host):
            args.web_token = secrets.token_urlsafe(16)
