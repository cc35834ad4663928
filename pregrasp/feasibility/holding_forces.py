"""Contact forces that hold an object against a load: what a grasp controller should apply.

Section 3's test asks whether *some* forces in the friction cones, each pressing at least
``f_min``, sum to a zero wrench. A hand that closes every finger joint the same way applies
other forces, and on a box held by four fingers on one face and the thumb on a rounded edge it
pushes the object out of its hand even where the test passes. This solves for the forces the
hand should apply instead, with the load (the object's weight, scaled for the lift's
acceleration) on the right-hand side:

    min_f  || sum_i f_i + w_f ||^2 + || sum_i (p_i - c) x f_i / L + w_t / L ||^2 + eps ||f||^2
    s.t.   -f_i . n_i >= f_min                        (every finger presses)
           |f_i . t_ij| <= mu (-f_i . n_i), j = 1, 2  (friction pyramid)

with torques about the centre of mass ``c`` divided by the contacts' largest distance ``L`` from
it (one scale for forces and torques, as in :mod:`pregrasp.feasibility.grasp_matrix`), and
``w = (w_f, w_t)`` the external wrench (weight: a pure force about ``c``). ``eps`` picks the
least squeezing among the forces that balance. One proxsuite solve (a 3n-variable QP; one grasp
per call, so the library's per-call overhead does not matter here, unlike the batched test), set
up as Section 3's reference QP (:func:`pregrasp.feasibility.wrench_qp.solve_cone_qp`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.feasibility.grasp_matrix import wrench_map
from pregrasp.feasibility.wrench_qp import friction_constraints, solve_cone_qp


@dataclass(frozen=True)
class HoldingForces:
    """``forces`` (n, 3) newtons, object frame, pushing into the object; ``residual`` the net
    wrench left unbalanced (newtons, torques divided by ``L``) over the load's magnitude;
    ``balanced`` whether it is within ``tol``."""

    forces: np.ndarray
    residual: float
    balanced: bool


def holding_forces(points: np.ndarray, normals: np.ndarray, center_of_mass: np.ndarray, load_N: np.ndarray,
                   mu: float, f_min_N: float, regularization: float = 1e-8, tol: float = 1e-3) -> HoldingForces:
    """Forces for contacts ``points`` (n, 3) with outward unit ``normals`` (n, 3), object frame,
    metres, holding the object against the external force ``load_N`` (3,) (object frame, newtons)
    acting at ``center_of_mass`` (3,)."""
    p = np.asarray(points, float).reshape(-1, 3)
    nrm = np.asarray(normals, float).reshape(p.shape)
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    n = len(p)
    r = p - np.asarray(center_of_mass, float)
    L = max(float(np.linalg.norm(r, axis=1).max()), 1e-3)
    G = wrench_map((r / L)[None])[0]
    w = np.concatenate([np.asarray(load_N, float), np.zeros(3)])
    u = np.zeros(5 * n)
    u[0::5] = -f_min_N
    H = 2.0 * (G.T @ G + regularization * np.eye(3 * n))
    f = solve_cone_qp(H, 2.0 * G.T @ w, friction_constraints(nrm, mu), u, (-f_min_N * nrm).ravel(), max_iter=5000)
    resid = float(np.linalg.norm(G @ f + w)) / max(float(np.linalg.norm(load_N)), 1e-9)
    return HoldingForces(f.reshape(n, 3), resid, bool(resid <= tol))


def weight_force(mass_kg: float, object_pose: np.ndarray, gravity_m_s2=(0.0, 0.0, -9.81)) -> np.ndarray:
    """(3,) newtons, object frame: the weight of an object of ``mass_kg`` at ``object_pose``
    (4, 4), world <- object, under the world-frame ``gravity_m_s2``."""
    return float(mass_kg) * (np.asarray(object_pose, float)[:3, :3].T @ np.asarray(gravity_m_s2, float))


def holding_force_needed(points: np.ndarray, normals: np.ndarray, obj, object_pose: np.ndarray, mu: float,
                         f_min_N: float) -> tuple[float, bool]:
    """(the largest fingertip force in newtons, whether any forces balance) for contacts
    ``points`` / ``normals`` (m, 3), object frame, holding the processed object ``obj`` (its
    ``mass_kg`` and ``center_of_mass``) against its weight at ``object_pose``."""
    h = holding_forces(points, normals, obj.center_of_mass, weight_force(obj.mass_kg, object_pose), mu, f_min_N)
    return float(np.linalg.norm(h.forces, axis=1).max()), h.balanced
