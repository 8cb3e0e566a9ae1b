"""Restarts screened on a coarsened map (project rule; refines ALGORITHM.md §5 and the restarted fits of
:mod:`irldc_core.likelihood`).

A restart's screen is a few optimiser iterations from a random θ: a cold planning solve, then solves at
θ far from any warm one — on 10 000 states about 0.3–8 s each, 45 solves and 31 s for one update, against
about 1 s for the warm fit. On a map above :data:`COARSE_ABOVE` states the screen therefore runs on a
**coarsened MDP** of a few hundred states (a thirty-second of the map's on the largest), where a solve
costs milliseconds:

* states are **aggregated** by greedy neighbourhood aggregation of the transition graph (each aggregate a
  state and its not yet aggregated neighbours, as in algebraic multigrid), repeated until the map has at
  most ``max(COARSE_STATES, n / COARSE_RATIO)`` aggregates;
* an aggregate ``c`` of ``|c|`` states has ``T_c[c, a, c'] = (1/|c|) Σ_{s∈c} Σ_{s'∈c'} T[s, a, s']``
  (uniform disaggregation: a lumped chain that crosses an aggregate in about as many steps as the map's),
  ``φ_c(c, a)`` the mean of ``φ(s, a)`` over ``s ∈ c``, the same ``γ``, and the weight table
  ``C_c(c, a) = Σ_{s∈c} C(s, a)`` (a :class:`~irldc_core.likelihood.SlipTable`'s table with the critiques,
  ``right``), so the prior's total weight is the same;
* on it every start is fitted to the end (a coarse fit costs milliseconds), and the start whose coarse
  optimum is highest is the one screened on the full map: ``screen_iter`` iterations from that coarse
  optimum θ_c; only when the screen is already above the warm optimum is it fitted to the end, and it wins
  only if its full objective beats the warm optimum's — the one-sided rule of the full screen, so a
  restart never returns a worse fit than the warm one.

The coarse map does not say *whether* the warm fit is stuck: lumping averages the features, so the coarse
objective's basins are not the full map's (measured on a 35×35 map: the coarse optimum from the warm θ was
the restarts' own, where on the full map the warm fit stuck). It says *where* a restart leads, and one screen
of the full map from there decides, at the cost of one start's screen instead of all of them
(``benchmarks/bench_coarse_screen.py``: escapes against the full-map screen; docs/RESULTS.md, "Performance").

So an update whose restarts do not win costs the warm fit, the coarse fits and one screen; one that
escapes pays one full fit more. The coarse objective only orders the starts; every θ returned is a
full-map optimum. Maps of up to ``COARSE_ABOVE`` states (the grid, the arenas, the highway) screen on the
full map as before, so their figures do not change.
"""

from __future__ import annotations

import dataclasses
import weakref
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .mdp import TabularMDP
from .planning import DENSE_MAX_STATES

COARSE_ABOVE = DENSE_MAX_STATES     # maps larger than this screen their restarts on the coarsened map
COARSE_STATES = 400                 # aggregate until at most max(this, n / COARSE_RATIO) states
COARSE_RATIO = 32


class Coarsening(NamedTuple):
    """An aggregation of ``mdp``'s states: ``labels (n,)`` the aggregate of each state, ``mdp`` the lumped
    MDP, ``sum_rows`` the sparse ``(n_c·k, n·k)`` map that adds a table's rows over each aggregate."""

    labels: np.ndarray
    mdp: TabularMDP
    sum_rows: sp.csr_matrix

    def table(self, C):
        """``C_c (n_c, k)``: the weight table summed over each aggregate (a SlipTable: its ``right``)."""
        C = getattr(C, "right", C)
        k = C.shape[1]
        return (self.sum_rows @ np.asarray(C, dtype=float).ravel()).reshape(-1, k)


_CACHE: "weakref.WeakKeyDictionary[TabularMDP, Coarsening]" = weakref.WeakKeyDictionary()


def applies(mdp) -> bool:
    """Whether ``mdp``'s restarts are screened on a coarsened map."""
    return mdp.n_states > COARSE_ABOVE


def coarsened(mdp: TabularMDP) -> Coarsening:
    """The :class:`Coarsening` of ``mdp`` (made once per MDP)."""
    found = _CACHE.get(mdp)
    if found is None:
        found = _CACHE[mdp] = _coarsen(mdp)
    return found


def _aggregate_once(adjacency):
    """Greedy neighbourhood aggregation: ``(labels, count)``."""
    n = adjacency.shape[0]
    indptr, indices = adjacency.indptr, adjacency.indices
    labels = np.full(n, -1, dtype=np.int64)
    count = 0
    for s in range(n):
        if labels[s] >= 0:
            continue
        nb = indices[indptr[s]:indptr[s + 1]]
        labels[nb[labels[nb] < 0]] = count
        labels[s] = count
        count += 1
    return labels, count


def _coarsen(mdp):
    n, k, m = mdp.n_states, mdp.n_actions, mdp.n_features
    P = mdp.P.tocoo()
    graph = sp.csr_matrix((np.ones(P.nnz), (P.row // k, P.col)), shape=(n, n))
    graph = ((graph + graph.T) > 0).astype(float).tocsr()
    labels = np.arange(n)
    count = n
    target = max(COARSE_STATES, n // COARSE_RATIO)
    while count > target:
        step, new = _aggregate_once(graph)
        if new > count / 1.5:               # no longer shrinking (isolated states): stop here
            break
        lump = sp.csr_matrix((np.ones(count), (np.arange(count), step)), shape=(count, new))
        graph = ((lump.T @ graph @ lump) > 0).astype(float).tocsr()
        labels, count = step[labels], new
    sizes = np.bincount(labels, minlength=count).astype(float)
    rows = labels[:, None] * k + np.arange(k)[None, :]            # (n, k): each fine row's coarse row
    sum_rows = sp.csr_matrix((np.ones(n * k), (rows.ravel(), np.arange(n * k))), shape=(count * k, n * k))
    mean_rows = sp.diags(1.0 / np.repeat(sizes, k)) @ sum_rows
    to_coarse = sp.csr_matrix((np.ones(n), (np.arange(n), labels)), shape=(n, count))
    Pc = (mean_rows @ mdp.P @ to_coarse).tocsr()
    Pc = sp.diags(1.0 / np.asarray(Pc.sum(axis=1)).ravel()) @ Pc     # rounding only: rows already sum to 1
    features = (mean_rows @ mdp.features.reshape(n * k, m)).reshape(count, k, m)
    start = np.bincount(labels, weights=mdp.start, minlength=count)
    return Coarsening(labels, TabularMDP(Pc.tocsr(), features, mdp.gamma, start / start.sum()), sum_rows.tocsr())


def screen(mdp, C, beta, first, starts, screened, options):
    """The restarts of :func:`irldc_core.likelihood.fit_table` found on the coarsened map (module
    docstring): ``first`` is the warm start's full-map optimum, ``starts (r, m)`` the starting points,
    ``screened(θ)`` the full-map screen from θ (``fit_table``'s)."""
    from .likelihood import TIE, fit_from
    coarse = coarsened(mdp)
    Cc = coarse.table(C)
    found = [fit_from(coarse.mdp, Cc, beta, start, **options) for start in starts]
    top = max(range(len(found)), key=lambda i: found[i].objective)
    short = screened(found[top].theta)
    spent = [first, short] + found
    best = first
    if short.objective > first.objective + TIE * max(1.0, abs(first.objective)):
        polished = fit_from(mdp, C, beta, short.theta, warm=short.solution, warm_theta=short.theta, **options)
        spent.append(polished)
        if polished.objective > first.objective:
            best = dataclasses.replace(polished, best_start=top + 1)
    return dataclasses.replace(best, n_evals=sum(f.n_evals for f in spent), seconds=sum(f.seconds for f in spent),
                               starts=1 + len(starts))
