"""Mutation score of the core tests: small realistic bugs planted in a copy of irldc_core.

    ./project run python benchmarks/mutation_score.py [--tests test/core] [--only NAME ...] [--list]

Each mutant below is one textual change to one file of ``src/irldc_core/irldc_core``. For
each, the package is copied to a temporary directory, the change is applied there (the
checkout is never touched) and the tests run against the copy (it comes first on
``PYTHONPATH``). A mutant is *killed* when the tests fail, *survives* when they pass;
the score is killed / total. Survivors name what the tests do not protect.

The list is the project's own, not a generator's: each mutant is a slip someone could
plausibly make in that line (a factor, a sign, a dropped term, a loosened tolerance).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "irldc_core" / "irldc_core"


class Mutant(NamedTuple):
    name: str
    file: str          # relative to src/irldc_core/irldc_core
    original: str      # must occur exactly once in the file
    mutated: str
    why: str


MUTANTS = [
    Mutant("sparse-jacobian-gamma", "planning.py",
           "A = sp.identity(n, format=\"csc\") - mdp.gamma * (Wm @ mdp.P).tocsc()",
           "A = sp.identity(n, format=\"csc\") - mdp.gamma * 0.99 * (Wm @ mdp.P).tocsc()",
           "γ × 0.99 in the sparse LU of I − γWP (large maps only)"),
    Mutant("dense-jacobian-gamma", "planning.py",
           "A = np.eye(n) - mdp.gamma * np.einsum(\"sa,sat->st\", W, Pd)",
           "A = np.eye(n) - mdp.gamma * 0.99 * np.einsum(\"sa,sat->st\", W, Pd)",
           "γ × 0.99 in the dense LU of I − γWP"),
    Mutant("jacobian-weight", "planning.py",
           "W = out.pi * (1.0 + beta * (out.Q - out.BV[:, None]))",
           "W = out.pi * (1.0 + 0.9 * beta * (out.Q - out.BV[:, None]))",
           "a 10 % error in the §2 weight w = π(1 + β(Q − V)) of dV"),
    Mutant("refinement-tolerance", "planning.py",
           "def _jacobian_solve(mdp, W, b, solver, rtol=1e-13, max_refine=25):",
           "def _jacobian_solve(mdp, W, b, solver, rtol=1e-3, max_refine=25):",
           "dV refined on a reused sparse factorisation only to 1e-3"),
    Mutant("cold-sweeps-stop-early", "planning.py",
           "SWEEP_NEAR = 1e-3",
           "SWEEP_NEAR = 1e3",
           "the sweeps before Newton skipped (Newton from two sweeps past the start)"),
    Mutant("sweep-kernel-weight", "_kernels.py",
           "dv += pi[s, a] * (1.0 + beta * (Q[s, a] - V)) * dq",
           "dv += pi[s, a] * dq",
           "the §2 sweep drops dπ from dV"),
    Mutant("hard-q-tie-tolerance", "hard_planning.py",
           "improve = best > current + 1e-10 * max(1.0, np.abs(best).max())",
           "improve = best > current + 1e-2 * max(1.0, np.abs(best).max())",
           "policy iteration stops at a 1 % suboptimal policy"),
    Mutant("gradient-drops-state-weight", "likelihood.py",
           "G = C - C.sum(axis=1, keepdims=True) * sol.pi",
           "G = C - sol.pi",
           "∇L forgets the per-state weight c_s of Σ_b π dQ"),
    Mutant("prior-not-scaled", "likelihood.py",
           "lam = l2 * total",
           "lam = l2",
           "the prior does not scale with the total weight"),
    Mutant("prior-gradient-sign", "likelihood.py",
           "return -obj * scale, -(g - lam * theta) * scale",
           "return -obj * scale, -(g + lam * theta) * scale",
           "the prior's gradient with the wrong sign"),
    Mutant("feedback-error-share", "feedback.py",
           "other = f * epsilon / (k - 1) if k > 1 else np.zeros_like(f)",
           "other = f * epsilon / k if k > 1 else np.zeros_like(f)",
           "§4 spreads ε over k instead of k − 1 actions"),
    Mutant("teacher-model-xi", "feedback.py",
           "shifted = U - U.min(axis=1, keepdims=True) + xi",
           "shifted = U - U.min(axis=1, keepdims=True) + 10 * xi",
           "π_T with ten times the smoothing ξ"),
    Mutant("enhance-skipped", "feedback.py",
           "keep = is_max[np.arange(len(pairs)), pairs[:, 1]]",
           "keep = np.ones(len(pairs), dtype=bool)",
           "§5 step 2 keeps every demonstrated action (no enhancement)"),
    Mutant("teacher-flip-ignored", "teachers.py",
           "if self.epsilon > 0.0 and self.rng.random() < self.epsilon:",
           "if self.epsilon > 0.5 and self.rng.random() < self.epsilon:",
           "the simulated teacher never errs for ε ≤ 0.5"),
    Mutant("score-random-baseline", "evaluation.py",
           "uniform = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)",
           "uniform = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions) * 0 + np.eye(mdp.n_actions)[0]",
           "the random baseline is 'always action 0'"),
    Mutant("transition-prior-self-loop", "transitions.py",
           "prior_m = sp.csr_matrix((np.ones(n * k), (np.arange(n * k), np.repeat(np.arange(n), k))), shape=(n * k, n))",
           "prior_m = sp.csr_matrix((np.ones(n * k), (np.arange(n * k), np.tile(np.arange(n), k))), shape=(n * k, n))",
           "§7's default prior loops to the wrong state"),
]


def apply(mutant: Mutant, package: Path):
    path = package / mutant.file
    text = path.read_text()
    if text.count(mutant.original) != 1:
        raise SystemExit(f"mutation_score: mutant {mutant.name}: {mutant.file} has "
                         f"{text.count(mutant.original)} copies of the line to change (expected 1); update the list")
    path.write_text(text.replace(mutant.original, mutant.mutated))


def run_tests(copy_root: Path, tests, timeout):
    env = dict(os.environ, PYTHONPATH=f"{copy_root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               PYTHONDONTWRITEBYTECODE="1", NUMBA_CACHE_DIR=str(copy_root / ".numba"))
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header", *tests]
    try:
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "killed (timeout)", ""
    tail = proc.stdout.strip().splitlines()[-1:] or [""]
    if proc.returncode == 0:
        return "survived", tail[0]
    if proc.returncode in (1,):
        failed = [ln for ln in proc.stdout.splitlines() if ln.startswith("FAILED") or ln.startswith("ERROR")]
        return "killed", (failed[0] if failed else tail[0])
    return f"error (pytest exit {proc.returncode})", proc.stdout[-500:] + proc.stderr[-500:]


def check_import(copy_root: Path):
    env = dict(os.environ, PYTHONPATH=f"{copy_root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    out = subprocess.run([sys.executable, "-c", "import irldc_core; print(irldc_core.__file__)"],
                         env=env, capture_output=True, text=True, cwd=ROOT)
    where = Path(out.stdout.strip()).resolve()
    if copy_root.resolve() not in where.parents:
        raise SystemExit(f"mutation_score: the copy is not the imported irldc_core ({where}); "
                         "run through ./project run")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tests", nargs="+", default=["test/core"], help="test paths run against each mutant")
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME", help="run only these mutants")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per mutant's test run")
    ap.add_argument("--source", metavar="REV", default=None,
                    help="mutate irldc_core as committed at git revision REV (default: the working tree)")
    args = ap.parse_args(argv)
    mutants = MUTANTS
    if args.list:
        for m in mutants:
            print(f"{m.name:30} {m.file:14} {m.why}")
        return 0
    if args.only:
        unknown = set(args.only) - {m.name for m in mutants}
        if unknown:
            raise SystemExit(f"mutation_score: unknown mutant(s): {', '.join(sorted(unknown))}")
        mutants = [m for m in mutants if m.name in args.only]
    results = []
    with tempfile.TemporaryDirectory(prefix="irldc-mutants-") as tmp:
        source = PACKAGE
        if args.source:
            archive = subprocess.run(["git", "archive", args.source, str(PACKAGE.relative_to(ROOT))], cwd=ROOT,
                                     capture_output=True)
            if archive.returncode:
                raise SystemExit(f"mutation_score: git archive {args.source}: {archive.stderr.decode().strip()}")
            subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
            source = Path(tmp) / PACKAGE.relative_to(ROOT)
        baseline = Path(tmp) / "unmutated"
        shutil.copytree(source, baseline / "irldc_core", ignore=shutil.ignore_patterns("__pycache__"))
        check_import(baseline)
        verdict, detail = run_tests(baseline, args.tests, args.timeout)
        if verdict != "survived":
            raise SystemExit(f"mutation_score: the tests do not pass on the unmutated package ({verdict}: "
                             f"{detail[:300]}); a score needs a green baseline")
        print(f"{'(unmutated)':30} {'passes':10} {detail[:110]}", flush=True)
        for m in mutants:
            copy_root = Path(tmp) / m.name
            shutil.copytree(source, copy_root / "irldc_core", ignore=shutil.ignore_patterns("__pycache__"))
            check_import(copy_root)
            apply(m, copy_root / "irldc_core")
            t0 = time.monotonic()
            verdict, detail = run_tests(copy_root, args.tests, args.timeout)
            results.append((m, verdict))
            print(f"{m.name:30} {verdict:10} {time.monotonic() - t0:6.1f} s  {detail[:110]}", flush=True)
            shutil.rmtree(copy_root, ignore_errors=True)
    killed = sum(v.startswith("killed") for _, v in results)
    print(f"\nmutation score: {killed}/{len(results)} killed against {' '.join(args.tests)}")
    survivors = [m for m, v in results if v == "survived"]
    for m in survivors:
        print(f"  survived: {m.name} ({m.file}): {m.why}")
    errors = [m for m, v in results if v.startswith("error")]
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
