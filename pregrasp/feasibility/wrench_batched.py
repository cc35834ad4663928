"""Batched wrench-closure test and margin for thousands of grasps at once: a dense two-phase
simplex method run on all grasps' tableaus together with numpy.

Why not the library: proxsuite (and HiGHS) solve one small problem per call, and from Python
the call overhead (about 0.3-0.5 ms) dominates a 15-variable problem, while datagen and the
planner check thousands of grasps per batch. The problems are tiny and all the same shape, so
one pivot of every tableau at once is a handful of array operations.

Formulation (same feasible set as Section 3's QP in :mod:`pregrasp.feasibility.wrench_qp`):
each contact force is a non-negative combination ``lambda_i`` of its four pyramid edges (unit
inward normal component, :func:`~pregrasp.feasibility.grasp_matrix.pyramid_edges`), so contact
i's inward normal force is ``S_i lambda = sum(lambda_i)``. With ``A`` the net-wrench map of the
edge weights:

    max t   s.t.  A lambda = 0,   sum(lambda) = 1,   S_i lambda - sigma_i - t = 0,
                  lambda, sigma, t >= 0

The grasp is in wrench closure with a positive minimum normal force iff this LP is feasible
with ``t* > 0`` (the QP is homogeneous: scale the forces to reach any ``f_min``). Phase 1 finds a
feasible basis or proves there is none; phase 2 maximizes ``t``. Bland's rule keeps the heavily
degenerate problems (zero right-hand sides) from cycling. ``margin = n t*`` as in
:mod:`pregrasp.feasibility.wrench_lp`.
"""

from __future__ import annotations

import numpy as np

from pregrasp.feasibility.grasp_matrix import edge_wrench_matrix, pyramid_edges
from pregrasp.feasibility.wrench_config import WrenchConfig
from pregrasp.feasibility.wrench_qp import WrenchResult

_EPS = 1e-10


def _simplex(T: np.ndarray, basis: np.ndarray, allowed: np.ndarray, artificial_from: int, max_iter: int,
             active: np.ndarray, dantzig_iters: int = 0, phase2: bool = False) -> np.ndarray:
    """Minimize the objective row (last) of each tableau in ``active``, in place.

    ``T`` (B, m+1, N+1), ``basis`` (B, m). Columns >= ``artificial_from`` are artificial and
    ``allowed`` (N,) masks entering columns; in phase 2 (artificials barred) a zero-level
    artificial still in the basis is pivoted out first whenever the entering column touches its
    row, so artificials never turn positive. Pivoting: Dantzig's rule (most negative reduced
    cost) for ``dantzig_iters`` pivots, then Bland's rule, which cannot cycle. The working set is
    compacted as tableaus finish. Returns a (B,) mask of tableaus that hit ``max_iter``.
    """
    B, m1, n1 = T.shape
    m = m1 - 1
    gidx = np.flatnonzero(active)
    Tw, bw = T[gidx], basis[gidx]
    live = np.ones(len(gidx), bool)
    stuck = np.zeros(B, bool)
    for it in range(max_iter + 1):
        red = Tw[:, m, :-1]
        neg = (red < -_EPS) & allowed[None, :]
        live &= neg.any(axis=1)
        if not live.any() or it == max_iter:
            break
        if live.mean() < 0.8:  # write finished tableaus back, keep working on the rest
            T[gidx], basis[gidx] = Tw, bw
            gidx, Tw, bw, neg, red = gidx[live], Tw[live], bw[live], neg[live], red[live]
            live = np.ones(len(gidx), bool)
        ar = np.arange(len(gidx))
        if it < dantzig_iters:
            col = np.argmin(np.where(neg, red, np.inf), axis=1)
        else:
            col = np.argmax(neg, axis=1)
        colv = Tw[ar, :m, col]
        rhs = Tw[:, :m, -1]
        pos = colv > _EPS
        ratio = np.where(pos, rhs / np.where(pos, colv, 1.0), np.inf)
        if phase2:
            art_zero = (bw >= artificial_from) & (np.abs(rhs) <= _EPS) & (np.abs(colv) > _EPS)
            ratio = np.where(art_zero, -1.0, ratio)
        best = ratio.min(axis=1)
        bad = ~np.isfinite(best)  # unbounded: impossible for these bounded LPs; give up on them
        if bad.any():
            stuck[gidx[bad & live]] = True
            live &= ~bad
            best = np.where(bad, 0.0, best)
        tie = ratio <= best[:, None] + _EPS
        row = np.argmin(np.where(tie, bw, np.iinfo(np.int64).max), axis=1)
        piv = Tw[ar, row, col]
        piv = np.where(live, piv, 1.0)
        prow = Tw[ar, row] / piv[:, None]
        factor = Tw[ar, :, col].copy()
        factor[ar, row] = 0.0
        factor[~live] = 0.0
        Tw -= factor[:, :, None] * prow[:, None, :]
        Tw[ar[live], row[live]] = prow[live]
        bw[ar[live], row[live]] = col[live]
    T[gidx], basis[gidx] = Tw, bw
    stuck[gidx[live]] = True
    return stuck


CHUNK = 512
"""Tableaus pivoted together. Every pivot sweeps the whole working set several times; at 512
grasps (about 1.4 MB of tableau for 5 contacts) that set stays in cache, while 20,000 at once
(56 MB) makes each sweep a trip to memory: measured 21k against 11.6k checks/s on one core,
with smaller chunks losing again to the per-pivot interpreter overhead (``pregrasp bench wrench``)."""


def wrench_closure_batched(points: np.ndarray, normals: np.ndarray, cfg: WrenchConfig = WrenchConfig(),
                           max_iter: int = 200, margin_tol: float = 1e-7, dantzig_iters: int = 40,
                           chunk: int = CHUNK) -> WrenchResult:
    """Wrench closure for a batch: ``points``, ``normals`` (B, n, 3), object frame, solved
    ``chunk`` grasps at a time (:data:`CHUNK`).

    ``residual`` is the net wrench of the returned forces over ``f_min`` (0 up to rounding for
    feasible grasps); ``margin`` is ``n t*`` (0 when not in closure); ``undecided`` flags the
    (rare) tableaus that hit the pivot cap.
    """
    points = np.asarray(points, float)
    normals = np.asarray(normals, float)
    if len(points) > chunk:
        parts = [_closure(points[s:s + chunk], normals[s:s + chunk], cfg, max_iter, margin_tol, dantzig_iters)
                 for s in range(0, len(points), chunk)]
        return WrenchResult(**{f: np.concatenate([getattr(r, f) for r in parts])
                               for f in ("feasible", "residual", "forces", "undecided", "margin")})
    return _closure(points, normals, cfg, max_iter, margin_tol, dantzig_iters)


def _closure(points: np.ndarray, normals: np.ndarray, cfg: WrenchConfig, max_iter: int, margin_tol: float,
             dantzig_iters: int) -> WrenchResult:
    """:func:`wrench_closure_batched` on one chunk."""
    normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    B, n, _ = points.shape
    A = edge_wrench_matrix(points, normals, cfg.mu)  # (B, 6, 4n)
    nl, m = 4 * n, 7 + n
    nv = nl + n + 1  # lambda, sigma, t
    # Tableau without artificial columns: an artificial that leaves the basis never re-enters,
    # and one still basic is a unit column, so only its basis slot (index >= nv) is kept.
    T = np.zeros((B, m + 1, nv + 1))
    T[:, :6, :nl] = A
    T[:, 6, :nl] = 1.0
    for i in range(n):  # -(S_i lambda) + sigma_i + t = 0: sigma_i starts basic at level zero
        T[:, 7 + i, 4 * i:4 * i + 4] = -1.0
        T[:, 7 + i, nl + i] = 1.0
        T[:, 7 + i, nv - 1] = 1.0
    T[:, 6, -1] = 1.0
    basis = np.empty((B, m), np.int64)
    basis[:, :7] = np.arange(nv, nv + 7)  # artificials for the wrench and normalization rows
    basis[:, 7:] = np.arange(nl, nl + n)  # sigma
    # phase 1: minimize the sum of the seven artificials (objective row = -sum of their rows)
    T[:, m, :] = -T[:, :7, :].sum(axis=1)
    allowed = np.ones(nv, bool)
    everyone = np.ones(B, bool)
    stuck1 = _simplex(T, basis, allowed, nv, max_iter, everyone, dantzig_iters, phase2=False)
    phase1 = -T[:, m, -1]
    feasible_lp = (phase1 <= 1e-9) & ~stuck1
    # phase 2: maximize t (minimize -t); zero-level artificials are pivoted out when touched
    T[:, m, :] = 0.0
    T[:, m, nv - 1] = -1.0
    ar = np.arange(B)
    for r in range(m):  # express the objective in the current basis
        bcol = basis[:, r]
        real = bcol < nv
        coef = np.where(real, T[ar, m, np.minimum(bcol, nv - 1)], 0.0)
        T[:, m, :] -= coef[:, None] * T[:, r, :]
    stuck2 = _simplex(T, basis, allowed, nv, max_iter, feasible_lp, dantzig_iters, phase2=True)
    x = np.zeros((B, nv + 7))
    np.put_along_axis(x, basis, T[:, :m, -1], axis=1)
    t_star = np.where(feasible_lp, x[:, nv - 1], 0.0)
    lam = x[:, :nl]
    feasible = feasible_lp & (t_star > margin_tol) & ~stuck2
    # forces scaled so the weakest contact pushes with exactly f_min
    scale = np.where(t_star > margin_tol, cfg.f_min_N / np.maximum(t_star, margin_tol), 0.0)
    E = pyramid_edges(normals, cfg.mu)
    forces = scale[:, None, None] * np.einsum("bnk,bnkd->bnd", lam.reshape(B, n, 4), E)
    resid = np.linalg.norm(np.einsum("bij,bj->bi", A, lam * scale[:, None]), axis=1) / cfg.f_min_N
    resid = np.where(feasible, resid, np.inf)
    return WrenchResult(feasible=feasible, residual=resid, forces=forces, undecided=stuck1 | stuck2,
                        margin=n * np.clip(t_star, 0.0, None))
