"""The compiled dense solves of :mod:`irldc_core.planning` (ALGORITHM.md §2): the defined-fixed-point rule
(:mod:`irldc_core.sweeps`) and its Newton in one numba call each, with the LU factors a solution keeps for
the next warm start. Re-exported by :mod:`irldc_core.planning`, whose general path takes over when a
compiled solve gives up."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .mdp import TabularMDP
from .planning import MAX_SWEEPS, NEWTON_TRIES, NONMONOTONE, SWEEP_NEAR, SWEEP_UNTIL, SoftSolution


class DenseFactors(NamedTuple):
    """LU factors of ``J = I − γ W P`` at a solution of the compiled dense solver (LAPACK's
    column-major ``getrf`` output, held transposed in C order, and its pivots), kept by its
    :class:`SoftSolution` for the next warm start's chord steps."""

    mdp: TabularMDP
    lu: np.ndarray
    piv: np.ndarray
    dense: bool = True


def _newton_compiled(mdp, R, beta, V0, factor, tol, max_iter, jacobian):
    """Step 2 of :func:`_newton` for a dense map in one compiled call
    (:func:`irldc_core._kernels.newton_dense`): the same guarded Newton and chord steps as
    :func:`_newton_local`, where the chord steps may also use the warm start's factors
    (:class:`DenseFactors`), and ``dV`` from a fresh factorisation at the solution. ``None`` when
    it does not converge; the caller's general path then runs from the start."""
    from . import _kernels
    P = mdp.P
    n = R.shape[0]
    V = np.zeros(n) if V0 is None else V0
    if isinstance(factor, DenseFactors) and factor.lu.shape == (n, n):
        lu, piv = factor.lu, factor.piv
    else:
        lu, piv = np.empty((0, 0)), np.empty(0, dtype=_kernels.PIVOT_DTYPE)
    done, it, res, Q, pi, log_pi, BV, dQ, lu, piv, _ = _kernels.newton_dense(
        P.indptr, P.indices, P.data, R.shape[1], float(mdp.gamma), beta, np.ascontiguousarray(R, dtype=float),
        np.ascontiguousarray(V, dtype=float), lu, piv, float(tol), int(max_iter), NONMONOTONE, mdp.features,
        bool(jacobian))
    if not done:
        return None
    return SoftSolution(Q, dQ if jacobian else None, pi, log_pi, BV, int(it), True, float(res),
                        DenseFactors(mdp, lu, piv) if jacobian and lu.shape == (n, n) else None)


def _solve_compiled(mdp, R, beta, V0, factor, tol, max_iter, jacobian):
    """:func:`_newton` on a dense map in one compiled call (:func:`irldc_core._kernels.solve_dense`: the
    same sweeps, Newton steps and drift bound); ``None`` when a Newton step fails, and the general path of
    :func:`_newton` then solves from the start."""
    from . import _kernels, sweeps
    P = mdp.P
    n = R.shape[0]
    V = np.zeros(n) if V0 is None else np.ascontiguousarray(V0, dtype=float)
    if isinstance(factor, DenseFactors) and factor.lu.shape == (n, n):
        lu, piv = factor.lu, factor.piv
    else:
        lu, piv = np.empty((0, 0)), np.empty(0, dtype=_kernels.PIVOT_DTYPE)
    done, it, res, Q, pi, log_pi, BV, dQ, lu, piv, _ = _kernels.solve_dense(
        P.indptr, P.indices, P.data, R.shape[1], float(mdp.gamma), beta, np.ascontiguousarray(R, dtype=float), V,
        lu, piv, float(tol), int(min(max_iter, NEWTON_TRIES)), NONMONOTONE, mdp.features, bool(jacobian),
        SWEEP_NEAR, SWEEP_UNTIL, sweeps.MIN_SWEEPS, MAX_SWEEPS, sweeps.DRIFT, sweeps.FASTEST_RATE)
    if not done:
        return None
    return SoftSolution(Q, dQ if jacobian else None, pi, log_pi, BV, int(it), True, float(res),
                        DenseFactors(mdp, lu, piv) if jacobian and lu.shape == (n, n) else None)
