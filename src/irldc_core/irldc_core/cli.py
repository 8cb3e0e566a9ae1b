"""Command-line entry points of irldc_core.

``irldc-teach`` (``python -m irldc_core.cli teach``): the grid-world teaching
loop of ALGORITHM.md §6 with a simulated teacher — stage 1 from a demonstration
point (A5 by default), then critiques — with a progress bar, a score table and
a PNG learning curve. It runs the graph's own code in one process
(:mod:`irldc_core.teaching.local`: the learner's acting loop, the reward estimator's
session and its log, in ``<out>/sessions/``), so its θ is the graph's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .domains.gridworld import GridWorld
from .domains.spec import DomainError
from .estimator import DEMONSTRATE, LEARN, SATISFIED, add_flag, flag_problem, parameters
from .evaluation import Scorer
from .failures import ConfigError, command, replaces_other_run
from .feedback import ESTIMATE
from .framework import EXPLORATION
from .points import parse_point
from .teachers import SimulatedTeacher, demonstrations, optimal_actions
from .teaching.bodies import GridBody
from .teaching.local import SIMULATED, LocalSession, open_local_session
from .teaching.settings import Settings


def teach_parser():
    p = argparse.ArgumentParser(prog="irldc-teach", description=(
        "Teach the grid world's style with a simulated teacher: demonstrations first "
        "(ALGORITHM.md §11 point), then critiques (Algorithm 1, §6)."))
    p.add_argument("--domain", default="grid_10x10", help="domain YAML file or shipped name (default: %(default)s)")
    p.add_argument("--point", default="A5", help="demonstrations: A1..A8, B1..B10 or C (default: %(default)s)")
    p.add_argument("--budget", type=int, default=300, help="critiques the teacher will give (default: %(default)s)")
    add_flag(p, "batch", "interaction steps per MLIRLDC update")
    p.add_argument("--exploration", choices=EXPLORATION, default="probabilistic", help="learner policy (default: %(default)s)")
    add_flag(p, "epsilon", "the teacher's feedback error ε, assumed by the learner too (§4)")
    add_flag(p, "beta")
    add_flag(p, "demo_weight")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    p.add_argument("--out", default="out/teach", help="output folder for curve.png, run.json and the event log "
                   "(sessions/: the reward estimator's session log) (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


@command("irldc-teach")
def teach_main(argv=None):
    args = teach_parser().parse_args(argv)
    try:
        point = parse_point(args.point)
        world = GridWorld(args.domain)
    except (DomainError, ValueError) as exc:
        print(f"irldc-teach: {exc}", file=sys.stderr)
        return 2
    if world.true_theta is None:
        print(f"irldc-teach: {world.spec.source}: true_theta: missing (the simulated teacher needs it)", file=sys.stderr)
        return 2
    out = Path(args.out)
    problem = ("--budget: must be ≥ 1" if args.budget < 1 else
               f"--seed {args.seed}: must be 0..{2**32 - 1}" if not 0 <= args.seed < 2**32 else
               flag_problem(args, ("batch", "epsilon", "beta", "demo_weight")))
    if problem is None:                 # the folder, before the run rather than after it
        try:
            out.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            problem = f"--out {out}: a file, not a folder"
        except OSError as exc:
            problem = f"--out {out}: cannot be made a folder ({exc.strerror or exc})"
    if problem is None:
        problem = replaces_other_run(out / "run.json", "a run.json", {
            "domain_sha256": world.spec.sha256, "point": point.name, "seed": args.seed, "epsilon": args.epsilon,
            "epsilon_mode": ESTIMATE, "beta": args.beta, "demo_weight": args.demo_weight,
            "exploration": args.exploration, "batch": args.batch, "budget": args.budget})
    if problem:
        print(f"irldc-teach: {problem}", file=sys.stderr)
        return 2

    mdp = world.mdp
    scorer = Scorer(mdp, world.true_theta)
    optimal = optimal_actions(mdp, world.true_theta)
    rng = np.random.default_rng(args.seed)
    demos = demonstrations(world, optimal, point.steps, point.optimality, rng)
    teacher = SimulatedTeacher(optimal, args.epsilon, rng=rng.integers(2**32))
    params = parameters({"beta": args.beta, "epsilon": args.epsilon, "demo_weight": args.demo_weight,
                         "batch": args.batch, "batch_mode": "steps", "epsilon_mode": ESTIMATE})

    print(f"domain {world.name}: {mdp.n_states} states, {mdp.n_actions} actions, features {', '.join(world.feature_names)}")
    print(f"stage 1: {len(demos.pairs)} demonstration steps at point {point.name} "
          f"(realised optimality {demos.optimality:.0%}); stage 2: up to {args.budget} critiques, "
          f"ε = {args.epsilon}, {args.exploration} exploration")
    bar = _progress(args.budget, args.no_progress)
    t0 = time.perf_counter()
    try:
        session = open_local_session(world, params, out / "sessions", "irldc-teach")
    except ConfigError as exc:
        print(f"irldc-teach: {exc}", file=sys.stderr)
        return 2
    records = teach(world, session, demos.pairs, teacher, args.budget, args.exploration, rng, scorer, bar)
    bar.close()
    seconds = time.perf_counter() - t0
    crit, score = (np.array([r[i] for r in records]) for i in (0, 1))
    base = scorer.baselines

    print()
    print(score_table(crit, score, base, scorer))
    hit = crit[np.argmax(score >= 0.98)] if np.any(score >= 0.98) else None
    print(f"\nteacher level (normalised ≥ 0.98) first reached after "
          f"{'%d critiques' % hit if hit is not None else 'never (within the budget)'}; "
          f"{len(crit) - 1} MLIRLDC updates in {seconds:.1f} s")
    plot_curve(out / "curve.png", crit, score, f"IRLDC on {world.name}, point {point.name}, ε = {args.epsilon}")
    summary = {
        "domain": world.name, "domain_file": world.spec.source, "domain_sha256": world.spec.sha256,
        "point": point.name, "seed": args.seed, "epsilon": args.epsilon, "epsilon_mode": ESTIMATE,
        "beta": args.beta, "demo_weight": args.demo_weight,
        "exploration": args.exploration, "batch": args.batch, "budget": args.budget,
        "teacher_score": base.teacher, "random_score": base.random,
        "curve": [{"critiques": int(c), "normalised_score": float(s)} for c, s in zip(crit, score)],
        "final_theta": dict(zip(world.feature_names, map(float, records[-1][2]))),
        "seconds": seconds, "event_log": str(session.log.path),
    }
    (out / "run.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {out / 'curve.png'} and {out / 'run.json'}; the event log {session.log.path}")
    return 0


def teach(world, session, demos, teacher, budget, exploration, rng, scorer, bar):
    """Algorithm 1 (§6) through the graph's own loop and estimator in this process (:mod:`irldc_core.teaching.local`):
    the demonstrations, taught from where each was drawn, then the teacher's critiques of the learner's
    decisions until ``budget`` are given, then ``satisfied``. ``[(critiques, normalised score, θ)]`` after
    each update: stage 1's fit first."""
    records = []

    def updated(update):
        crit = session.est.counts["critiques"]
        records.append((crit, scorer.normalised(update.fit.theta), session.est.theta.copy()))
        bar.update(crit - bar.n)

    local = LocalSession(world, session, GridBody(world, rng.integers(2**32)), np.random.default_rng(rng.integers(2**32)),
                         Settings(exploration=exploration, **SIMULATED), on_update=updated)
    local.set_mode(DEMONSTRATE)
    for s, a in demos:
        if local.body.state() != s:
            local.body.place(s)
        refused = local.demonstrate(a)
        if refused:
            raise RuntimeError(f"the acting loop refused a demonstration: {refused}")
    local.set_mode(LEARN)
    if not records:                      # no demonstrations: stage 1 is θ = 0
        records.append((0, scorer.normalised(session.est.theta), session.est.theta.copy()))
    given = steps = 0
    while given < budget and steps < 200 * budget:
        d = local.next_decision()
        steps += 1
        f = teacher.critique(d.state, d.action)
        if f is not None and local.critique(d.step, f).accepted:
            given += 1
    local.set_mode(SATISFIED)            # the last batch's fit, if it was not a whole batch
    local.close()
    return records


def score_table(crit, score, base, scorer, rows=10):
    """A plain-text table: normalised and raw score against critiques used."""
    idx = np.unique(np.linspace(0, len(crit) - 1, min(rows, len(crit))).round().astype(int))
    lines = [f"{'critiques':>10}  {'normalised':>10}  {'raw score':>10}",
             f"{'-' * 10}  {'-' * 10}  {'-' * 10}"]
    for i in idx:
        raw = base.random + score[i] * (base.teacher - base.random)
        lines.append(f"{crit[i]:>10d}  {score[i]:>10.3f}  {raw:>10.2f}")
    lines.append(f"{'teacher':>10}  {1.0:>10.3f}  {base.teacher:>10.2f}")
    lines.append(f"{'random':>10}  {0.0:>10.3f}  {base.random:>10.2f}")
    return "\n".join(lines)


def plot_curve(path, crit, score, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    ax.plot(crit, score, color="tab:blue", lw=2, label="IRLDC")
    ax.axhline(1.0, color="tab:green", ls="--", label="teacher policy")
    ax.axhline(0.0, color="tab:red", ls=":", label="random policy")
    ax.set_xlabel("number of feedbacks (critiques)")
    ax.set_ylabel("normalised expected-value score")
    ax.set_title(title, fontsize=10)
    ax.set_ylim(min(-0.1, float(np.min(score)) - 0.05), 1.1)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _progress(total, disabled):
    from tqdm import tqdm
    return tqdm(total=total, unit="critique", desc="teaching", disable=disabled, dynamic_ncols=True)


@command("irldc-teach")
def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    commands = {"teach": teach_main}
    if not argv or argv[0] not in commands:
        print("usage: python -m irldc_core.cli {teach} [options]", file=sys.stderr)
        return 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
