"""``irldc-experiment``: the paper's simulated-navigation studies (§5.1, Figs. 3–9), one sub-command each.

    irldc-experiment compare-a5 --reps 100 --jobs 2 --out out/paper
    irldc-experiment all --scheduler tcp://10.0.0.5:8786

Every study writes ``<study>.csv`` (tidy: one row per repetition and budget),
``<study>.json`` (the summary docs/RESULTS.md quotes) and its figures (PNG and
PDF) into ``--out``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from tqdm import tqdm

from ..failures import command, replaces_other_run
from . import STUDIES
from .execution import SchedulerError, now, open_executor, run_studies, study_methods, write_outputs


def parser():
    p = argparse.ArgumentParser(prog="irldc-experiment", description=(
        "Reproduce the paper's simulated-navigation study (ALGORITHM.md §11, Table 2): "
        "one sub-command per figure, or 'all'."))
    sub = p.add_subparsers(dest="study", metavar="STUDY", required=True)
    sub.add_parser("list", help="list the studies and exit")
    r = sub.add_parser("report", help="print the Markdown tables of a finished run (from its JSON summaries)",
                       description="Print, as Markdown, the tables docs/RESULTS.md quotes, from the "
                                   "<study>.json summaries a run wrote into --out.")
    r.add_argument("--out", default="out/paper", help="the run's output folder (default: %(default)s)")
    r.add_argument("studies", nargs="*", metavar="STUDY", help="only these studies (default: every one found)")
    names = list(STUDIES) + ["all"]
    for name in names:
        s = STUDIES.get(name)
        help_text = f"{s.figure}: {s.title}" if s else "every study above, on one pool"
        # argparse %-formats help strings: a title's "60 % optimal" must reach it as "60 %% optimal"
        q = sub.add_parser(name, help=help_text.replace("%", "%%"), description=help_text)
        q.add_argument("--reps", type=int, default=100, help="repetitions per method and point (default: %(default)s, as in the paper)")
        q.add_argument("--seed", type=int, default=0, help="base seed; results depend only on it (default: %(default)s)")
        q.add_argument("--jobs", type=int, default=1, help="local worker processes (default: %(default)s; ignored with --scheduler)")
        q.add_argument("--out", default="out/paper", help="output folder (default: %(default)s)")
        q.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="Dask scheduler address (e.g. tcp://host:8786); without it a local process pool runs")
        q.add_argument("--max-budget", type=int, default=None,
                       help="cap every curve at this many critiques (quick runs; default: each study's own)")
        q.add_argument("--no-progress", action="store_true", help="no progress bar")
        if s is not None:       # not for 'all': an arm belongs to one study
            q.add_argument("--method", action="append", default=None, metavar="NAME",
                           help="run only this arm (its label in the CSV; repeat for several; default: every arm)")
    return p


def _fail(message):
    print(f"irldc-experiment: {message}", file=sys.stderr)
    return 2


def _replaces_other_settings(studies, out, args):
    """Why writing these studies into ``out`` would replace a run made with other settings (repetitions, seed,
    --max-budget), or None (:func:`irldc_core.failures.replaces_other_run`)."""
    ours = {"reps": args.reps, "seed": args.seed, "max_budget": args.max_budget}
    return next(filter(None, (replaces_other_run(out / f"{study.name}.json", "a summary", ours)
                              for study in studies)), None)


@command("irldc-experiment")
def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser().parse_args(argv)
    if args.study == "list":
        for name, s in STUDIES.items():
            print(f"{name:16s} {s.figure:8s} {s.title}")
        return 0
    if args.study == "report":
        from .report import ReportError, report
        unknown = [n for n in args.studies if n not in STUDIES]
        if unknown:
            return _fail(f"report: unknown study {unknown[0]!r} (see irldc-experiment list)")
        try:
            sys.stdout.write(report(args.out, args.studies))
        except ReportError as exc:
            return _fail(f"report: {exc}")
        return 0
    if args.reps < 1:
        return _fail("--reps must be ≥ 1")
    if args.jobs < 1:
        return _fail("--jobs must be ≥ 1")
    if args.seed < 0:
        return _fail("--seed must be ≥ 0")
    if args.max_budget is not None and args.max_budget < 0:
        return _fail("--max-budget must be ≥ 0")
    studies = [s for s in STUDIES.values() if s.in_all] if args.study == "all" else [STUDIES[args.study]]
    methods = list(dict.fromkeys(getattr(args, "method", None) or ())) or None     # in order, once each
    if methods:
        arms = study_methods(studies[0], args.seed, args.max_budget)
        if arms is None:
            return _fail(f"--method: {studies[0].name} runs all its arms in one task; they cannot be run apart")
        unknown = [m for m in methods if m not in arms]
        if unknown:
            return _fail(f"--method {unknown[0]!r}: not an arm of {studies[0].name} "
                         f"(its arms: {', '.join(repr(a) for a in arms)})")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _fail(f"--out {out}: {exc.strerror or exc}")
    if methods and (out / f"{studies[0].name}.csv").exists():
        # a quick run of some arms must not replace a long run of all of them
        return _fail(f"--method: {out / (studies[0].name + '.csv')} exists (an earlier run); "
                     "choose another --out for a run of some arms")
    replaced = _replaces_other_settings(studies, out, args)
    if replaced:
        # a quick try (--reps 5, --max-budget 30, another seed) must not replace a long run's results
        return _fail(replaced)
    command = "irldc-experiment " + " ".join(shlex.quote(a) for a in argv)
    print(f"{len(studies)} stud{'y' if len(studies) == 1 else 'ies'} ({', '.join(s.name for s in studies)}), "
          f"{args.reps} repetitions each, seed {args.seed}, "
          + (f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.jobs} local worker(s)"), flush=True)
    t0 = time.perf_counter()
    started = now()
    written = []

    def write(study, rows):
        # Each study is written as soon as its last repetition is in (a stopped `all` keeps them).
        seconds = time.perf_counter() - t0
        n = len({(r.method, r.point, r.repetition) for r in rows})
        meta = {"command": command, "reps": args.reps, "seed": args.seed, "started": started,
                "seconds_until_written": seconds, "repetitions": n,
                "executor": args.scheduler or f"local process pool, {args.jobs} worker(s)",
                "max_budget": args.max_budget}
        if methods:
            meta["methods_run"] = methods
        paths = write_outputs(study, rows, out, meta)
        written.append((study.name, n))
        tqdm.write(f"{study.name} ({n} repetitions, done after {seconds:.1f} s): "
                   + ", ".join(str(p) for p in paths))

    try:
        with open_executor(args.jobs, args.scheduler) as executor:
            run_studies(studies, reps=args.reps, seed=args.seed, executor=executor,
                        max_budget=args.max_budget, methods=methods, show_progress=not args.no_progress,
                        on_study_done=write)
    except SchedulerError as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        kept = ", ".join(name for name, _ in written) or "nothing"
        return _fail(f"interrupted; written so far: {kept}")
    seconds = time.perf_counter() - t0
    n_tasks = sum(n for _, n in written)
    print(f"{n_tasks} repetitions in {seconds:.1f} s ({n_tasks / seconds:.2f} per second)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
