"""``collect_transitions``: drive the e-puck to log ``(state, action, next_state)`` and save the §7 model.

Runs beside ``sim`` and ``tracker`` (or a real e-puck and camera) and drives
the robot through the arena body (:mod:`irldc_ros.epuck.arena_body`): at each
state it tries the action it has tried least there (ties at random), so the
log covers the arena evenly. An action that ends without a pose
(:data:`irldc_ros.epuck.arena_body.POSE_TIMEOUT`) is not logged. Every triplet is appended to ``log`` (CSV,
flushed line by line) the moment it is observed, so a crash loses nothing
and ``resume:=true`` continues a log; without it, a log that already holds
triplets is refused (status 2), never truncated. At the end (``actions`` triplets, or
Ctrl-C) it writes ``model``: the triplets and
``T̂ = (count + α·prior) / (count[s,a] + α)`` with the nominal motion as the
prior (ALGORITHM.md §7; :func:`irldc_core.domains.arena.save_transition_model`),
which the estimator loads with ``load_transition_model``.

    collect_transitions --ros-args -p use_sim_time:=true -p actions:=400 -p model:=out/arena_a_T.npz
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from rclpy.node import Node

from irldc_core.domains.arena import ArenaWorld, save_transition_model
from irldc_core.failures import ConfigError
from irldc_core.transitions import count_triplets, logged_lines
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import MAX_COLLECT, ParameterError, declare

from irldc_ros.epuck.arena_body import ArenaBody


class TripletLogError(ConfigError):
    """A triplet log that cannot be resumed (names the file and the line)."""


def read_log(path, world):
    """Triplets ``(N, 3)`` from a CSV log; :class:`TripletLogError` naming the file and line."""
    rows = []
    for number, line in enumerate(Path(path).read_text().splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        try:
            s, a, s2 = (int(v) for v in line.split(","))
        except ValueError:
            raise TripletLogError(f"{path}: line {number}: expected 'state,action,next_state', got {line!r}") from None
        if not (0 <= s < world.n_states and 0 <= a < world.n_actions and 0 <= s2 < world.n_states):
            raise TripletLogError(f"{path}: line {number}: ({s}, {a}, {s2}) is outside {world.name}")
        rows.append((s, a, s2))
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


class Collector(Node):
    prog = "collect_transitions"

    def __init__(self, **kwargs):
        super().__init__("collect_transitions", **kwargs)
        domain = declare(self, "domain_file", "arena_a", "arena domain YAML or shipped name", read_only=True)
        self.target = declare(self, "actions", 200, "triplets to collect (this run plus a resumed log)",
                                 lo=1, hi=MAX_COLLECT, read_only=True)
        self.log_path = Path(declare(self, "log", "out/arena_transitions/triplets.csv",
                                        "CSV log of state,action,next_state (appended, flushed)", read_only=True))
        self.model_path = Path(declare(self, "model", "out/arena_transitions/model.npz",
                                          "where the §7 model is written at the end", read_only=True))
        self.alpha = declare(self, "alpha", 0.1, "Dirichlet weight of the nominal prior (§7)", lo=1e-6, hi=100.0,
                                read_only=True)
        resume = declare(self, "resume", False, "continue the log instead of starting a new one", read_only=True)
        seed = declare(self, "seed", 0, "random seed (ties between least-tried actions)", lo=0, hi=2**31 - 1,
                          read_only=True)
        self.world = ArenaWorld(domain)
        self.rng = np.random.default_rng(seed)
        try:
            held = logged_lines(self.log_path)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"parameter log: {self.log_path}: {getattr(exc, 'strerror', None) or exc}") from None
        if held and not resume:           # the robot's logged experience is never truncated
            raise ParameterError(f"parameter log: {self.log_path} already holds {held} logged line(s): set "
                                 "resume:=true to continue it, or choose another file")
        if self.model_path.suffix != ".npz":          # numpy would add it: the file checked here must be the one written
            raise ParameterError(f"parameter model: {self.model_path}: must end in .npz")
        if not resume and os.path.lexists(self.model_path):   # sessions name a model by its hash: never replaced
            raise ParameterError(f"parameter model: {self.model_path} exists (sessions may plan on it): choose "
                                 "another file, or resume:=true to bring it up to date with its log")
        self.triplets = read_log(self.log_path, self.world) if resume and self.log_path.exists() else \
            np.zeros((0, 3), dtype=np.int64)
        self.counts = count_triplets(self.triplets, self.world.n_states, self.world.n_actions)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        new_log = not resume or not self.log_path.exists() or self.log_path.stat().st_size == 0
        self.log = open(self.log_path, "a" if resume else "w", encoding="utf-8")
        if new_log:                       # a new log (or a resumed one that was not there yet) starts with its header
            self.log.write(f"# {self.world.name} {self.world.spec.sha256}\n# state,action,next_state\n")
            self.log.flush()
        self.body = ArenaBody(self, self.world)
        self.current = None               # (state, action) being executed
        self.finished = len(self.triplets) >= self.target
        self.create_timer(0.05, self.on_tick)
        self.get_logger().info(f"collecting {self.target} triplets in {self.world.name} "
                               f"({len(self.triplets)} already logged) into {self.log_path}")

    def on_tick(self):
        if self.finished:
            return
        if self.current is not None:
            next_state = self.body.poll()
            if next_state is None:
                return
            s, a = self.current
            self.current = None
            if not self.body.observed:          # ended without a pose (the body said so): not a transition seen
                self.get_logger().info(f"({s}, {a}) not logged: its next state was not seen")
                return
            self.log.write(f"{s},{a},{next_state}\n")
            self.log.flush()
            self.triplets = np.vstack([self.triplets, [[s, a, next_state]]])
            self.counts[s, a] += 1
            if len(self.triplets) % 10 == 0:
                self.get_logger().info(f"{len(self.triplets)}/{self.target} triplets")
            self.finished = len(self.triplets) >= self.target
            return
        s = self.body.state()
        if s is None:
            return                        # not localised: the body keeps the robot still
        tried = self.counts[s]
        a = int(self.rng.choice(np.flatnonzero(tried == tried.min())))
        self.current = (s, a)
        self.body.execute(a)

    def shutdown(self):
        """Stop the wheels (the context is still valid)."""
        self.body.stop()

    def close(self):
        """Write the model from what was logged (at the end, also after Ctrl-C)."""
        self.log.close()
        self.model_path.parent.mkdir(parents=True, exist_ok=True)
        # beside it, then renamed: a reader (or a kill mid-write) never sees half a model
        tmp = self.model_path.with_name(f".{self.model_path.stem}.{os.getpid()}.tmp.npz")
        save_transition_model(tmp, self.world, self.triplets, alpha=self.alpha)
        os.replace(tmp, self.model_path)
        tried = int((self.counts > 0).sum())
        self.get_logger().info(f"wrote {self.model_path}: {len(self.triplets)} triplets, {tried} of "
                               f"{self.counts.size} (state, action) pairs tried")


def main(args=None):
    return run_node(Collector, args)


if __name__ == "__main__":
    sys.exit(main())
