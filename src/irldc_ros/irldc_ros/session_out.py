"""The session's ``--out``: an earlier session's results never overwritten, the folder held while it runs, the
results written (the score table, ``run.json``, the arena figures) and a refused session's empty logs removed."""

from __future__ import annotations

import fcntl
import json
import sys
from pathlib import Path

import numpy as np

from irldc_core import Scorer
from irldc_core.cli import score_table
from irldc_core.estimator import DEMONSTRATION
from irldc_core.failures import write_failed
from irldc_core.transitions import logged_lines

from .session_plan import Refused, person_parameters

# A finished session's results in --out: never overwritten (a second session there is refused).
RESULT_FILES = ("run.json", "reward.png", "camera.png")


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


def session_held(log_dir, final, monitor):
    """``(demonstrations, events)``: the demonstration records the estimator holds and its records and mode changes
    together, counted in its session log (the monitor's counts if the log is not this session's or cannot be read)."""
    from irldc_core import experience_log as xlog
    sid = final.get("session")              # the session's id is its log's name (irldc_core.teaching.sessions)
    loaded = None
    if isinstance(sid, str) and sid == Path(sid).name and sid not in ("", ".", ".."):
        try:
            loaded = xlog.load(Path(log_dir) / f"{sid}{xlog.SUFFIX}")
        except (OSError, ValueError, TypeError):
            loaded = None
    if loaded is None:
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
