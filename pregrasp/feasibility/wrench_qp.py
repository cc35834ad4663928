"""Reference wrench-closure test: Section 3's QP, one proxsuite solve per grasp.

    min_f  || sum_i f_i ||^2 + || sum_i r_i x f_i ||^2
    s.t.   -f_i . n_i >= f_min                       (minimum inward normal force)
           |f_i . t_ij| <= mu (-f_i . n_i), j = 1, 2  (friction pyramid)

feasible when the optimum is numerically zero. ``r_i`` are the normalized lever arms of
:mod:`pregrasp.feasibility.grasp_matrix` (same zero set as the paper's ``p_i``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.feasibility.grasp_matrix import grasp_matrix, tangent_basis
from pregrasp.feasibility.wrench_config import WrenchConfig


@dataclass(frozen=True)
class WrenchResult:
    """Per-grasp outcome. ``residual`` is ``||G f|| / f_min`` of the returned forces."""

    feasible: np.ndarray  # (B,) bool
    residual: np.ndarray  # (B,) float
    forces: np.ndarray  # (B, n, 3) newtons, object frame, pushing into the object
    undecided: np.ndarray | None = None  # (B,) bool: pivot cap hit (batched solver only)
    margin: np.ndarray | None = None  # (B,) dimensionless wrench margin n t* (batched solver only)


def friction_constraints(normals: np.ndarray, mu: float) -> np.ndarray:
    """(5n, 3n) inequality rows C with C f <= u."""
    n = normals.shape[0]
    t1, t2 = tangent_basis(normals)
    C = np.zeros((5 * n, 3 * n))
    for i in range(n):
        s = slice(3 * i, 3 * i + 3)
        C[5 * i, s] = normals[i]  # n.f <= -f_min
        for k, t in enumerate((t1[i], -t1[i], t2[i], -t2[i])):
            C[5 * i + 1 + k, s] = t + mu * normals[i]  # +-t.f <= mu (-n.f)
    return C


def solve_cone_qp(H: np.ndarray, g: np.ndarray, C: np.ndarray, u: np.ndarray, x0: np.ndarray,
                  max_iter: int) -> np.ndarray:
    """``argmin 1/2 x'Hx + g'x  s.t.  C x <= u`` by proxsuite, started from ``x0`` (forces pushing
    along each inward normal, which satisfy the constraints)."""
    from proxsuite import proxqp

    m, k = C.shape
    qp = proxqp.dense.QP(k, 0, m)
    qp.settings.eps_abs = 1e-10
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = max_iter
    qp.settings.verbose = False
    # The constraints are always satisfiable (push along each inward normal), so primal
    # infeasibility is impossible; proxsuite's default detection threshold misfires on
    # degenerate (coplanar) grasps, so it is tightened and the solver starts from that point.
    qp.settings.eps_primal_inf = 1e-12
    qp.settings.initial_guess = proxqp.InitialGuess.WARM_START
    qp.init(H, g, None, None, C, np.full(m, -1e20), u)
    qp.solve(x0, None, np.zeros(m))
    return np.asarray(qp.results.x)


def wrench_closure_qp(points: np.ndarray, normals: np.ndarray, cfg: WrenchConfig = WrenchConfig()) -> WrenchResult:
    """Solve the QP for each grasp in turn. ``points``, ``normals``: (B, n, 3) or (n, 3)."""
    points = np.asarray(points, float).reshape(-1, *np.shape(points)[-2:])
    normals = np.asarray(normals, float).reshape(points.shape)
    normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    B, n, _ = points.shape
    G = grasp_matrix(points)
    feas = np.zeros(B, bool)
    res = np.full(B, np.inf)
    forces = np.zeros((B, n, 3))
    for b in range(B):
        H = 2.0 * G[b].T @ G[b]
        C = friction_constraints(normals[b], cfg.mu)
        u = np.zeros(5 * n)
        u[0::5] = -cfg.f_min_N
        f = solve_cone_qp(H, np.zeros(3 * n), C, u, (-cfg.f_min_N * normals[b]).ravel(), max_iter=2000)
        violation = max(0.0, float((C @ f - u).max()))
        resid = float(np.linalg.norm(G[b] @ f)) / cfg.f_min_N
        forces[b] = f.reshape(n, 3)
        res[b] = resid
        feas[b] = resid <= cfg.residual_tol and violation <= 1e-6 * cfg.f_min_N
    return WrenchResult(feas, res, forces)
