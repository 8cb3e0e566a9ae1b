"""The e-puck arena study (paper §5.3, Table 4; ALGORITHM.md §7, §12).

``irldc-experiment epuck``: the two uses of two arenas with the same features
and the same teacher's style (``arena_a``, ``arena_b``):

(a) the reward is learned in arena A — demonstrations (20 steps at 60 %
    optimality, habitual errors) and critiques of the simulated teacher, until
    it is satisfied or the budget is spent — and evaluated in A and in B;
(b) the demonstrations are given in A and the critiques in B; evaluated in B.

Every θ is scored by the §8 expected value under the arena's true θ, on the
arena's transition model estimated from logged ``(s, a, s')`` triplets (§7),
beside the teacher's and a uniform-random policy's scores.

``epuck`` runs the teaching **through the real node graph**: each session is
``irldc-session`` (sim, tracker, learner, reward_estimator and simulated
teacher as separate processes on simulated time, real pybullet and OpenCV
tracking from pixels). A's model is the one shipped in ``epuck_sim/models``
(collected by ``collect_transitions``); B's is collected by the study itself
through the same graph (``irldc-session --collect``) once per seed and
reused. The estimator node learns in one arena only, so in (b) the learner in
B explores with what B's critiques teach it, and the θ reported is the §5
objective refitted over both arenas at the end — A's logged demonstrations on
A's model, B's critiqued experience on B's model (:func:`cross_arena_fit`);
the critiques-alone θ of the same session is reported beside it.

``epuck-mdp`` is the same table from the library alone (no ROS): Algorithm 1
on the arena MDPs, stepping A on its §7 model and B on its nominal model, with
(b) as the paper's loop — every update maximises the two-arena objective
(:class:`CrossArenaLearner`). It is fast; use it for many repetitions.

Rows: ``method`` is the learner, ``point`` the condition ``"<taught> → <evaluated in>"``.
The graph sessions are kept under ``$IRLDC_EPUCK_STUDY_DIR`` (default
``out/epuck-sessions``), one folder per seed, settings and repetition; a
re-run reuses every finished session (its ``run.json`` and log) and scores it again.
The settings name the session's demonstrations and budget and a fingerprint of the
estimator's defaults (:func:`estimator_fingerprint`), so a session fitted under other
defaults (another ``demo_weight``, ``restarts``, ...) is never reused.
"""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import time
import zlib
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import experience_log
from ..domains.arena import ArenaWorld, planning_mdp
from ..domains.shipped_models import shipped_model
from ..estimator import DEFAULTS as ESTIMATOR_DEFAULTS
from ..estimator import DEMONSTRATION, NO_CRITIQUE, OWN
from ..evaluation import Scorer
from ..framework import IRLDCLearner, run_teaching
from ..likelihood import DEFAULT_BETA, mlirl
from ..mdp import TabularMDP
from ..teachers import SimulatedTeacher, demonstrations, optimal_actions
from .grid import Row, stable_key
from .registry import Study, register
# the two-arena objective of (b), in its own module (re-exported: the study's API is this module's)
from .cross_arena import CrossArenaLearner, cross_arena_fit, cross_arena_objective, cross_arena_parts  # noqa: F401

STUDY, STUDY_MDP = "epuck", "epuck-mdp"
DEMO_STEPS, DEMO_OPTIMALITY = 20, 0.6     # the session's arena defaults
BUDGET = 150                              # critiques at most per session (the teacher may be satisfied sooner)
SATISFIED_AT = 0.98
COLLECT_B = 150                           # actions logged in B for its §7 model
BATCH = 10
BETA = DEFAULT_BETA
SESSION_TIMEOUT = 900.0                   # s per session
WORK_DIR = os.environ.get("IRLDC_EPUCK_STUDY_DIR", "out/epuck-sessions")

IRLDC, STAGE1, CRITIQUES_ONLY = "IRLDC", "MLIRL, demonstrations only", "critiques only"
JOINT_REFIT = "IRLDC, both arenas refitted"
A_TO_A, A_TO_B = "learned in A → A", "learned in A → B"
DEMOS_A_CRIT_B, CRIT_B = "demos in A, critiques in B → B", "critiques in B → B"


class EpuckTask(NamedTuple):
    engine: str             # "graph" (irldc-session) or "mdp" (the library alone)
    repetition: int
    seed: int
    budget: int = BUDGET
    demo_steps: int = DEMO_STEPS
    demo_optimality: float = DEMO_OPTIMALITY
    collect: int = COLLECT_B
    work_dir: str = WORK_DIR


# ------------------------------------------------------------------ arenas, models, scores
class ModelEnv:
    """An arena stepped on a given transition model (``run_teaching``'s env)."""

    def __init__(self, world: ArenaWorld, mdp: TabularMDP):
        self.world, self.mdp = world, mdp

    def sample_start(self, rng):
        return self.world.sample_start(rng)

    def step(self, state, action, rng):
        row = int(state) * self.mdp.n_actions + int(action)
        lo, hi = self.mdp.P.indptr[row], self.mdp.P.indptr[row + 1]
        return int(rng.choice(self.mdp.P.indices[lo:hi], p=self.mdp.P.data[lo:hi]))

    def is_terminal(self, state):
        return self.world.is_terminal(state)


class Arena(NamedTuple):
    world: ArenaWorld
    mdp: TabularMDP             # planned on and scored on
    model: str                  # where the transitions come from, for the write-up
    scorer: Scorer
    optimal: np.ndarray         # (n, k) the teacher's optimal actions


def arena(name, model_path=None):
    world = ArenaWorld(name)
    mdp = planning_mdp(world, model_path)
    model = f"§7 model {model_path}" if model_path else "nominal model"
    return Arena(world, mdp, model, Scorer(mdp, world.true_theta), optimal_actions(mdp, world.true_theta))


def shipped_model_a():
    """A's §7 model as shipped in ``epuck_sim/models`` (made by ``collect_transitions``)."""
    path = shipped_model(ArenaWorld("arena_a"))
    if path is None:
        raise FileNotFoundError("epuck_sim/models/arena_a_transitions.npz is missing (run ./project setup)")
    return str(path)


@lru_cache(maxsize=4)
def mdp_context():
    return arena("arena_a", shipped_model_a()), arena("arena_b")


def _rows(study, method, point, rep, critiques, ar: Arena, theta):
    return Row(study, method, point, rep, int(critiques), 0, ar.scorer.raw(theta), ar.scorer.normalised(theta))


def _seq(task, *tags):
    return np.random.SeedSequence(task.seed, spawn_key=tuple(stable_key(t) for t in tags) + (task.repetition,))


# ------------------------------------------------------------------ engine "mdp": the library alone
def run_mdp_task(task: EpuckTask):
    """One repetition of Table 4 on the arena MDPs (see the module docstring)."""
    A, B = mdp_context()
    rng_demo, rng_a, rng_b, rng_c = (np.random.default_rng(s) for s in _seq(task, STUDY_MDP).spawn(4))
    envA, envB = ModelEnv(A.world, A.mdp), ModelEnv(B.world, B.mdp)
    demos = demonstrations(envA, A.optimal, task.demo_steps, task.demo_optimality, rng_demo).pairs
    teach = dict(budget=task.budget, batch=BATCH, satisfied_at=SATISFIED_AT)
    run_a = run_teaching(envA, IRLDCLearner(A.mdp, beta=BETA), SimulatedTeacher(A.optimal, rng=rng_a), demos,
                         scorer=A.scorer, rng=rng_a, **teach)
    run_b = run_teaching(envB, CrossArenaLearner(B.mdp, A.mdp, demos, beta=BETA),
                         SimulatedTeacher(B.optimal, rng=rng_b), None, scorer=B.scorer, rng=rng_b, **teach)
    run_c = run_teaching(envB, IRLDCLearner(B.mdp, beta=BETA), SimulatedTeacher(B.optimal, rng=rng_c), None,
                         scorer=B.scorer, rng=rng_c, **teach)
    stage1 = run_a.records[0].theta
    theta_a, n_a = run_a.records[-1].theta, run_a.records[-1].critiques
    r = task.repetition
    return [_rows(STUDY_MDP, STAGE1, A_TO_A, r, 0, A, stage1), _rows(STUDY_MDP, STAGE1, A_TO_B, r, 0, B, stage1),
            _rows(STUDY_MDP, IRLDC, A_TO_A, r, n_a, A, theta_a), _rows(STUDY_MDP, IRLDC, A_TO_B, r, n_a, B, theta_a),
            _rows(STUDY_MDP, IRLDC, DEMOS_A_CRIT_B, r, run_b.records[-1].critiques, B, run_b.records[-1].theta),
            _rows(STUDY_MDP, CRITIQUES_ONLY, CRIT_B, r, run_c.records[-1].critiques, B, run_c.records[-1].theta)]


# ------------------------------------------------------------------ engine "graph": irldc-session
def estimator_fingerprint() -> str:
    """8 hex digits of the estimator's defaults (:data:`irldc_core.estimator.DEFAULTS`), which every
    session of the study fits with: part of the folder a finished session is reused from."""
    return f"{zlib.crc32(json.dumps(ESTIMATOR_DEFAULTS, sort_keys=True, default=str).encode()):08x}"


def _session(args, out, timeout):
    """Run one ``irldc-session`` (its own free ROS_DOMAIN_ID); its ``run.json`` and session log."""
    out.mkdir(parents=True, exist_ok=True)
    run_json = out / "run.json"
    if run_json.is_file():                      # done before (the study was interrupted and re-run)
        return _session_result(out)
    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)              # every session claims its own domain: parallel jobs never mix
    cmd = [sys.executable, "-m", "irldc_ros.session", *args, "--out", str(out), "--no-progress",
           "--timeout", str(timeout)]
    with open(out / "session.out", "a") as log:            # a re-run of an unfinished session adds to it
        code = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, timeout=timeout + 120).returncode
    if code != 0 or not run_json.is_file():
        tail = (out / "session.out").read_text(errors="replace").splitlines()[-15:]
        raise RuntimeError(f"irldc-session {' '.join(args)} exited with status {code}; its output is "
                           f"{out / 'session.out'}:\n" + "\n".join(tail))
    return _session_result(out)


def _session_result(out):
    summary = json.loads((out / "run.json").read_text())
    logs = sorted((out / "logs").glob("session-*.jsonl"))
    if not logs:
        raise RuntimeError(f"{out / 'logs'}: no session log")
    experience = experience_log.load(logs[-1]).experience
    return summary, experience


def model_b(task: EpuckTask):
    """B's §7 model, collected through the graph once per seed (``irldc-session --collect``), under a lock."""
    folder = Path(task.work_dir) / f"seed{task.seed}" / f"arena_b_collect{task.collect}"
    folder.parent.mkdir(parents=True, exist_ok=True)
    model = folder / "transitions" / "model.npz"
    with open(folder.parent / f"arena_b_collect{task.collect}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        # the collector writes a model on every exit: only a finished collection session's (its run.json) is B's
        if not (model.is_file() and (folder / "run.json").is_file()):
            if folder.is_dir() and any(folder.iterdir()):      # a collection cut short: kept aside, never reused
                folder.rename(folder.with_name(f"{folder.name}.unfinished-{time.strftime('%Y%m%dT%H%M%S')}"))
            _session(["--domain", "arena_b", "--collect", str(task.collect), "--demo-steps", "0", "--budget", "1",
                      "--seed", str(task.seed)], folder, SESSION_TIMEOUT)
    return str(model)


def run_graph_task(task: EpuckTask):
    """One repetition of Table 4 through the real node graph (see the module docstring)."""
    path_b = model_b(task)
    A, B = arena("arena_a", shipped_model_a()), arena("arena_b", path_b)
    # A finished session is reused only by a task of the same settings (the folder names them).
    settings = (f"demos{task.demo_steps}at{round(100 * task.demo_optimality)}_budget{task.budget}"
                f"_estimator{estimator_fingerprint()}")
    folder = Path(task.work_dir) / f"seed{task.seed}" / settings / f"rep{task.repetition}"
    seed = str(task.seed * 1000 + task.repetition)
    common = ["--budget", str(task.budget), "--satisfied-at", str(SATISFIED_AT), "--batch", str(BATCH),
              "--seed", seed]
    sum_a, exp_a = _session(["--domain", "arena_a", "--demo-steps", str(task.demo_steps),
                             "--demo-optimality", str(task.demo_optimality), *common], folder / "a", SESSION_TIMEOUT)
    sum_b, exp_b = _session(["--domain", "arena_b", "--demo-steps", "0", "--transition-model", path_b, *common],
                            folder / "b", SESSION_TIMEOUT)
    demos = np.array([(e.state, e.action) for e in exp_a if e.source == DEMONSTRATION], dtype=np.int64).reshape(-1, 2)
    crit = [e for e in exp_b if e.source == OWN and e.critique != NO_CRITIQUE]
    experience = np.array([(e.state, e.action) for e in crit], dtype=np.int64).reshape(-1, 2)
    critiques = np.array([(e.state, e.action, e.critique) for e in crit], dtype=np.int64).reshape(-1, 3)
    stage1 = mlirl(A.mdp, demos, BETA).theta if len(demos) else np.zeros(A.mdp.n_features)
    theta_a, theta_c = np.array(sum_a["final"]["theta"]), np.array(sum_b["final"]["theta"])
    theta_b = cross_arena_fit(cross_arena_parts(A.mdp, demos, B.mdp, experience, critiques), BETA, theta_c)
    n_a, n_b = sum_a["final"]["critiques"], sum_b["final"]["critiques"]
    r = task.repetition
    return [_rows(STUDY, STAGE1, A_TO_A, r, 0, A, stage1), _rows(STUDY, STAGE1, A_TO_B, r, 0, B, stage1),
            _rows(STUDY, IRLDC, A_TO_A, r, n_a, A, theta_a), _rows(STUDY, IRLDC, A_TO_B, r, n_a, B, theta_a),
            _rows(STUDY, JOINT_REFIT, DEMOS_A_CRIT_B, r, n_b, B, theta_b),
            _rows(STUDY, CRITIQUES_ONLY, CRIT_B, r, n_b, B, theta_c)]


def run_task(task: EpuckTask):
    return run_graph_task(task) if task.engine == "graph" else run_mdp_task(task)


def _tasks(engine):
    def tasks(reps, seed, max_budget=None):
        budget = BUDGET if max_budget is None else max(1, min(BUDGET, max_budget))
        return [EpuckTask(engine, rep, seed, budget) for rep in range(reps)]
    return tasks


# ------------------------------------------------------------------ Table 4
ORDER = [(STAGE1, A_TO_A), (IRLDC, A_TO_A), (STAGE1, A_TO_B), (IRLDC, A_TO_B),
         (IRLDC, DEMOS_A_CRIT_B), (JOINT_REFIT, DEMOS_A_CRIT_B), (CRITIQUES_ONLY, CRIT_B)]


def summarise(rows):
    """Table 4: mean ± std of the normalised and raw scores per (method, condition)."""
    study = rows[0].study if rows else STUDY
    A, B = (arena("arena_a", shipped_model_a()), arena("arena_b")) if study == STUDY_MDP else (None, None)
    table = []
    for method, point in ORDER:
        sel = [r for r in rows if r.method == method and r.point == point]
        if not sel:
            continue
        norm = np.array([r.normalised for r in sel])
        raw = np.array([r.score for r in sel])
        crit = np.array([r.critiques for r in sel])
        table.append({"method": method, "condition": point, "evaluated_in": point.rsplit("→", 1)[1].strip(),
                      "reps": len(sel), "critiques_mean": float(crit.mean()), "critiques_max": int(crit.max()),
                      "normalised_mean": float(norm.mean()), "normalised_std": float(norm.std()),
                      "normalised_min": float(norm.min()), "raw_mean": float(raw.mean())})
    out = {"study": study, "paper": "§5.3, Table 4", "demo_steps": DEMO_STEPS, "demo_optimality": DEMO_OPTIMALITY,
           "budget": BUDGET, "satisfied_at": SATISFIED_AT, "batch": BATCH, "beta": BETA, "table4": table}
    if A is not None:
        out["baselines"] = {"A": dict(A.scorer.baselines._asdict(), model=A.model),
                            "B": dict(B.scorer.baselines._asdict(), model=B.model)}
    return out


def markdown_table(summary):
    """Table 4 as Markdown lines (for docs/RESULTS.md)."""
    lines = ["| condition | learner | critiques (mean, max) | normalised score (mean ± std, min) | raw score |",
             "|---|---|---:|---:|---:|"]
    for e in summary["table4"]:
        lines.append(f"| {e['condition']} | {e['method']} | {e['critiques_mean']:.0f}, {e['critiques_max']} | "
                     f"{e['normalised_mean']:.3f} ± {e['normalised_std']:.3f}, {e['normalised_min']:.3f} | "
                     f"{e['raw_mean']:.1f} |")
    return lines


def plot(rows, summary, out_dir):
    """One bar per (condition, learner): the normalised score, teacher = 1, random = 0."""
    from .plots import SCORE_AXIS, _pyplot, save

    plt = _pyplot()
    table = summary["table4"]
    fig, ax = plt.subplots(figsize=(9.0, 4.2))
    x = np.arange(len(table))
    ax.bar(x, [e["normalised_mean"] for e in table], yerr=[e["normalised_std"] for e in table], capsize=3,
           color=["tab:gray" if e["method"] in (STAGE1, CRITIQUES_ONLY) else "tab:blue" for e in table])
    ax.axhline(1.0, color="black", ls=":", lw=1.2, label="teacher policy")
    ax.axhline(0.0, color="tab:red", ls=":", lw=1.0, label="random policy")
    ax.set_xticks(x, [f"{e['condition']}\n{e['method']}" for e in table], fontsize=6.5)
    ax.set_ylabel(SCORE_AXIS)
    ax.set_title(f"Table 4 ({summary['study']}): e-puck arenas A and B, scored on the §7 models", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    paths = save(fig, Path(out_dir) / f"{summary['study']}_table4")
    md = Path(out_dir) / f"{summary['study']}_table4.md"
    md.write_text("\n".join(markdown_table(summary)) + "\n")
    return paths + [md]


EPUCK_STUDY = register(Study(
    STUDY, "e-puck arenas A and B through the node graph (sim, tracker, learner, estimator, teacher; use --reps 3)",
    "Table 4", _tasks("graph"), run_task, summarise, plot, in_all=False))
EPUCK_MDP_STUDY = register(Study(
    STUDY_MDP, "e-puck arenas A and B on the arena MDPs, library only (fast)",
    "Table 4", _tasks("mdp"), run_task, summarise, plot, in_all=False))
