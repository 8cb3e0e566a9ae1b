"""Benchmarks of irldc_core's numerical core (run by hand, not a test).

    ./project run python benchmarks/bench_core.py [--quick]

1. A full warm-started MLIRLDC solve (ALGORITHM.md §5) on 10×10, 50×50 and
   100×100 grids: the interactive loop's situation — the previous fit on the
   critiques so far, then ten more critiques arrive and θ is re-estimated from
   the previous θ and the previous planning solution.
2. The soft-value sweep of §2 (one sparse product advancing ``[V | dV]``): its
   throughput as a fraction of the memory-bandwidth bound (bytes one sweep must
   move ÷ measured numpy copy bandwidth).
3. The same MLIRLDC solve by a plain dense implementation (dense ``T (n,k,n)``,
   §2 recursion iterated to convergence with einsum), side by side.
4. Optimisers on the same exact gradient: L-BFGS against plain gradient ascent.
5. The compiled dense kernels (``irldc_core._kernels``: Newton for §2, policy iteration for §8)
   against the scipy path they replace (``_kernels.COMPILED`` off), interleaved, side by side:
   a cold MLIRLDC fit with its restarts, the warm re-estimate of 1., and ``hard_q``.

Figures are from one run of this script; the machine is shared, so compare
the ratios within a run rather than absolute times across runs. The agreement
figures are assertions: the script fails (AssertionError, exit 1) when Newton,
the §2 sweeps and the dense reference disagree beyond ``AGREE_Q``/``AGREE_DQ``
(one solve) or ``AGREE_THETA`` (a whole fit).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.optimize as so

from irldc_core import GridWorld, SimulatedTeacher, _kernels
from irldc_core.feedback import dc_weight_table, mlirldc
from irldc_core.likelihood import fit_table
from irldc_core._kernels import soft_sweep
from irldc_core.planning import hard_q, soft_solve
from irldc_core.teachers import demonstrations, optimal_actions

BETA = 5.0
AGREE_Q = 1e-8          # max |ΔQ| / max(1, |Q|): Newton against the §2 sweeps, one solve (measured: 1e-10)
AGREE_DQ = 1e-5         # max |ΔdQ| / max(1, |dQ|) (measured: 4e-7 on 50×50, 4e-9 on 100×100)
AGREE_THETA = 1e-4      # max |Δθ|: the sparse-Newton fit against the dense reference fit (measured: 1e-11 on 10×10)


def agreement(a, b):
    """max |a − b| / max(1, max |b|)."""
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def world(size):
    return GridWorld() if size == 10 else GridWorld.random(size, size, seed=1)


def interactive_problem(g, seed=0, n_critiques=200):
    """A5-style demonstrations plus learner critiques from the error-free teacher."""
    rng = np.random.default_rng(seed)
    opt = optimal_actions(g.mdp, g.true_theta)
    demos = demonstrations(g, opt, 100, 0.6, rng).pairs
    teacher = SimulatedTeacher(opt, 0.0, rng=seed)
    s = rng.integers(g.n_states, size=n_critiques)
    a = rng.integers(g.n_actions, size=n_critiques)
    crit = np.column_stack([s, a, [teacher.critique(x, y) for x, y in zip(s, a)]])
    return demos, crit


def tables(g, demos, crit):
    C, _ = dc_weight_table(np.concatenate([demos, crit[:, :2]]), crit, g.n_states, g.n_actions, 0.0)
    return C


def bench_warm_solve(size, repeats):
    """The interactive loop's re-estimate three ways, each warm-started from the previous fit:
    the plain fit (one start), the product's default (:func:`mlirldc`: restarts only when the warm
    optimum contradicts the critiques, ALGORITHM.md §5 and feedback.RESTART_MARGIN) and every
    restart run (``fit_table``'s restarts unconditionally)."""
    g = world(size)
    demos, crit = interactive_problem(g)
    prev = fit_table(g.mdp, tables(g, demos, crit[:-10]), BETA, restarts=0)
    C = tables(g, demos, crit)
    variants = {
        "plain": lambda: fit_table(g.mdp, C, BETA, prev.theta, warm=prev.solution, restarts=0),
        "default": lambda: mlirldc(g.mdp, np.concatenate([demos, crit[:, :2]]), crit, BETA, 0.0,
                                   prev.theta, warm=prev.solution),
        "always": lambda: fit_table(g.mdp, C, BETA, prev.theta, warm=prev.solution),
    }
    out = {}
    for name, run in variants.items():
        times, evals = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = run()
            times.append(time.perf_counter() - t0)
            evals.append(res.n_evals)
        out[name] = (res, float(np.median(times)), int(np.median(evals)))
    cold = fit_table(g.mdp, C, BETA, restarts=0)
    return g, C, prev, out, cold


def bench_sweep(g, theta, n_sweeps=200):
    """Seconds per fused §2 sweep (Q, dQ, π, V, dV) and the bytes it moves."""
    mdp = g.mdp
    n, k, m = mdp.n_states, mdp.n_actions, mdp.n_features
    P = mdp.P
    R = np.ascontiguousarray(mdp.reward(theta))
    Phi = mdp.features
    X = np.zeros((n, 1 + m))
    X[:, 0] = soft_solve(mdp, theta, BETA, jacobian=False).V
    X_out = np.empty_like(X)
    Q, dQ, pi = np.zeros((n, k)), np.zeros((n, k, m)), np.empty((n, k))
    args = (P.indptr, P.indices, P.data, k, mdp.gamma, BETA, R, Phi)
    soft_sweep(*args, X, X_out, Q, dQ, pi, True)          # compile outside the timing
    t0 = time.perf_counter()
    for _ in range(n_sweeps):
        soft_sweep(*args, X, X_out, Q, dQ, pi, True)
        X, X_out = X_out, X
    per_sweep = (time.perf_counter() - t0) / n_sweeps
    # What one sweep moves at the least: the CSR matrix (values, column indices, row
    # pointers), [V | dV] read and written, R and Φ read, Q and dQ read (for the
    # convergence test) and written, π written.
    nbytes = (P.data.nbytes + P.indices.nbytes + P.indptr.nbytes + 2 * X.nbytes + R.nbytes + Phi.nbytes
              + 2 * Q.nbytes + 2 * dQ.nbytes + pi.nbytes)
    return per_sweep, nbytes


def copy_bandwidth(nbytes=256 * 2**20, repeats=5):
    src = np.ones(nbytes // 8)
    dst = np.empty_like(src)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        best = min(best, time.perf_counter() - t0)
    return 2 * src.nbytes / best          # read + write


# ---------------------------------------------------------------- plain dense reference

def dense_soft_q(T, Phi, gamma, theta, beta, tol=1e-10, max_iter=100_000):
    """§2 as written, on dense arrays: the textbook implementation."""
    n, k, m = Phi.shape
    R = Phi @ theta
    V = np.zeros(n)
    dV = np.zeros((n, m))
    Q = dQ = None
    for _ in range(max_iter):
        Q_new = R + gamma * np.einsum("sat,t->sa", T, V)
        dQ_new = Phi + gamma * np.einsum("sat,tm->sam", T, dV)
        z = beta * Q_new
        pi = np.exp(z - z.max(axis=1, keepdims=True))
        pi /= pi.sum(axis=1, keepdims=True)
        V = (pi * Q_new).sum(axis=1)
        dpi = beta * pi[:, :, None] * (dQ_new - np.einsum("sb,sbm->sm", pi, dQ_new)[:, None, :])
        dV = np.einsum("sa,sam->sm", pi, dQ_new) + np.einsum("sa,sam->sm", Q_new, dpi)
        if Q is not None and max(np.abs(Q_new - Q).max() / max(1, np.abs(Q_new).max()),
                                 np.abs(dQ_new - dQ).max() / max(1, np.abs(dQ_new).max())) <= tol:
            return Q_new, dQ_new, pi
        Q, dQ = Q_new, dQ_new
    return Q, dQ, pi


def dense_fit(g, C, theta0, l2=1e-3):
    T = g.mdp.dense_transitions()
    Phi = g.mdp.features
    total = C.sum()
    lam = l2 * total

    def neg(theta):
        Q, dQ, pi = dense_soft_q(T, Phi, g.mdp.gamma, theta, BETA)
        z = BETA * Q
        log_pi = z - z.max(1, keepdims=True)
        log_pi -= np.log(np.exp(log_pi).sum(1, keepdims=True))
        L = np.sum(C * log_pi)
        grad = BETA * np.einsum("sa,sam->m", C - C.sum(1, keepdims=True) * pi, dQ)
        return -(L - 0.5 * lam * theta @ theta) / total, -(grad - lam * theta) / total

    t0 = time.perf_counter()
    res = so.minimize(neg, theta0, jac=True, method="L-BFGS-B", bounds=[(-100, 100)] * len(theta0),
                      options={"maxiter": 200, "ftol": 1e-9, "gtol": 1e-7})
    return res.x, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, skip the 50×50 dense reference")
    args = ap.parse_args()
    repeats = 3 if args.quick else 7

    print("== 1. warm-started MLIRLDC solve (10 new critiques on top of 190) ==")
    print("plain: one start; default: mlirldc (restarts only when the warm optimum contradicts the critiques);"
          " always: every restart")
    print(f"{'grid':>8} {'states':>7} {'plain s':>8} {'evals':>5} {'default s':>9} {'evals':>5} {'starts':>6}"
          f" {'always s':>9} {'evals':>5} {'cold s':>7} {'target (default)':>16}")
    results = {}
    for size, target in ((10, 0.05), (50, 2.0), (100, 2.0)):
        g, C, prev, out, cold = bench_warm_solve(size, repeats)
        res, t, ev = out["plain"]
        results[size] = (g, C, prev, res, t)
        d, a = out["default"], out["always"]
        print(f"{size}x{size:<4} {g.n_states:>7} {t:>8.4f} {ev:>5} {d[1]:>9.4f} {d[2]:>5} {d[0].starts:>6}"
              f" {a[1]:>9.4f} {a[2]:>5} {cold.seconds:>7.3f} {'≤ %gs' % target:>16}")

    print("\n== 2. §2 sweep throughput against the memory-bandwidth bound ==")
    bw = copy_bandwidth()
    print(f"numpy copy bandwidth: {bw / 1e9:.2f} GB/s (read + write)")
    for size in (50, 100):
        g = results[size][0]
        per, nbytes = bench_sweep(g, g.true_theta)
        print(f"{size}x{size}: {per * 1e3:.3f} ms/sweep, {nbytes / 2**20:.2f} MiB moved, "
              f"{nbytes / per / 1e9:.2f} GB/s = {nbytes / per / bw:.0%} of the bound (target ≥ 30 %)")
        newton = soft_solve(g.mdp, g.true_theta, BETA, tol=1e-12)
        sweep = soft_solve(g.mdp, g.true_theta, BETA, tol=1e-12, method="sweep")
        dq, ddq = agreement(newton.Q, sweep.Q), agreement(newton.dQ, sweep.dQ)
        print(f"{size}x{size}: Newton (sparse LU) against the sweeps: ΔQ {dq:.1e}, ΔdQ {ddq:.1e}")
        assert newton.converged and sweep.converged, f"{size}x{size}: a solver did not converge"
        assert dq <= AGREE_Q and ddq <= AGREE_DQ, f"{size}x{size}: Newton and the sweeps disagree"

    print("\n== 3. the same solve by a plain dense implementation ==")
    sizes = (10,) if args.quick else (10, 50)
    for size in sizes:
        g, C, prev, res, t = results[size]
        theta_d, t_dense = dense_fit(g, C, prev.theta)
        agree = np.abs(theta_d - res.theta).max()
        print(f"{size}x{size}: dense {t_dense:.3f} s vs sparse-Newton {t:.4f} s → {t_dense / t:.0f}× "
              f"(max |Δθ| = {agree:.1e})")
        assert agree <= AGREE_THETA, f"{size}x{size}: the dense reference fit reaches another θ ({agree:.1e})"
    print("100x100: a dense T (n, k, n) would take "
          f"{10_000 * 5 * 10_000 * 8 / 2**30:.1f} GiB; not run")

    print("\n== 4. optimisers on the exact gradient (10x10, cold start from θ = 0) ==")
    g, C = results[10][0], results[10][1]
    for method, opts in (("lbfgs", {}), ("gradient", {"lr": 0.5, "max_iter": 200})):
        r = fit_table(g.mdp, C, BETA, method=method, restarts=0, **opts)
        print(f"{method:>9}: L = {r.log_likelihood:.4f} after {r.n_evals} solves in {r.seconds:.3f} s")
    bench_compiled(repeats)


def bench_compiled(repeats):
    """Section 5: the compiled dense kernels against the scipy path, side by side."""
    print("\n== 5. compiled dense kernels against the scipy path (median of interleaved repeats) ==")
    print(f"{'case':>34} {'compiled ms':>12} {'scipy ms':>9} {'ratio':>6}")
    for size in (10, 25):
        g = world(size)
        demos, crit = interactive_problem(g)
        C = tables(g, demos, crit)
        prev = fit_table(g.mdp, tables(g, demos, crit[:-10]), BETA, restarts=0)
        cases = {"cold fit, 4 restarts": lambda: fit_table(g.mdp, C, BETA),
                 "warm re-estimate (plain)": lambda: fit_table(g.mdp, C, BETA, prev.theta, warm=prev.solution,
                                                               restarts=0),
                 "hard_q": lambda: hard_q(g.mdp, g.mdp.reward(prev.theta))}
        for name, run in cases.items():
            fast, slow = compiled_against_scipy(run, repeats)
            print(f"{size}x{size} {name:>28} {fast * 1e3:>12.2f} {slow * 1e3:>9.2f} {slow / fast:>5.1f}×")


def compiled_against_scipy(run, repeats):
    """Median seconds of ``run()`` with the compiled kernels and with ``_kernels.COMPILED`` off."""
    times = {True: [], False: []}
    compiled = _kernels.COMPILED
    try:
        for _ in range(repeats):
            for flag in (True, False):
                _kernels.COMPILED = flag and compiled
                t0 = time.perf_counter()
                run()
                times[flag].append(time.perf_counter() - t0)
    finally:
        _kernels.COMPILED = compiled
    return float(np.median(times[True])), float(np.median(times[False]))


if __name__ == "__main__":
    main()
