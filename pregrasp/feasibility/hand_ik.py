"""Fingertip inverse kinematics for the 28-DoF floating hand, batched over grasps and restarts.

Damped least squares (Levenberg-Marquardt) on all five fingertips at once: position residuals
``target - p`` and pad-direction residuals ``w (d - z)`` (``z`` the pad's outward normal, ``d`` the
surface's inward normal), with joint limits enforced by projection after each step. Every
(grasp, restart) pair is one row of one batch, so a thousand grasps with sixteen restarts each
cost one vectorized solve per iteration. Collision constraints are not in the objective; the
kinematic check (:mod:`pregrasp.feasibility.kinematic_check`) rejects colliding solutions and
restarts supply alternatives.
"""

from __future__ import annotations

import numpy as np

from pregrasp.feasibility.ik_config import IKConfig

PALM_GRASP_POINT = np.array([0.0, -0.05, 0.11])
"""Where a grasped object's centre tends to sit in the palm frame (m): in front of the palm
(palm faces -y) at the height of the middle phalanges."""


STATIONARY_STEP = 1e-5
"""A row whose largest joint step falls below this (rad or m) has converged and stops iterating."""


def euler_rxyz(R: np.ndarray) -> np.ndarray:
    """Wrist joint angles (..., 3) with R = Rx(a) Ry(b) Rz(c) for rotations (..., 3, 3)."""
    b = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    c = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([a, b, c], axis=-1)


def rxyz_matrix(angles: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) R = Rx(a) Ry(b) Rz(c) from wrist angles (..., 3); inverse of :func:`euler_rxyz`."""
    a = np.asarray(angles, float)
    ca, sa = np.cos(a[..., 0]), np.sin(a[..., 0])
    cb, sb = np.cos(a[..., 1]), np.sin(a[..., 1])
    cc, sc = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([
        np.stack([cb * cc, -cb * sc, sb], -1),
        np.stack([sa * sb * cc + ca * sc, -sa * sb * sc + ca * cc, -sa * cb], -1),
        np.stack([-ca * sb * cc + sa * sc, ca * sb * sc + sa * cc, ca * cb], -1)], -2)


def move_wrist(q: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Configurations q (..., nq) with the wrist moved by the rigid transform D (4, 4) (world
    frame: the whole hand moves as if attached to something that moved by D); fingers unchanged."""
    out = np.array(q, float)
    out[..., :3] = out[..., :3] @ D[:3, :3].T + D[:3, 3]
    out[..., 3:6] = euler_rxyz(D[:3, :3] @ rxyz_matrix(out[..., 3:6]))
    return out


def palm_pose_to_wrist_q(position: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The six wrist joints (..., 6) placing the palm frame at ``position`` with rotation ``R``."""
    return np.concatenate([position, euler_rxyz(R)], axis=-1)


def random_palm_rotations(approach: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Rotations (N, 3, 3) whose palm normal (-y) points along ``approach`` (N, 3), random roll."""
    a = approach / np.linalg.norm(approach, axis=-1, keepdims=True)
    r = rng.normal(size=a.shape)
    z = r - (r * a).sum(-1, keepdims=True) * a
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    y = -a
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def initial_guesses(hand, contacts: np.ndarray, normals: np.ndarray, n: int, rng: np.random.Generator,
                    approach: np.ndarray | None = None) -> np.ndarray:
    """``n`` starting configurations (n, nq) for one grasp given in the world frame.

    The palm faces the contacts' centroid from a random direction (biased against the mean
    outward normal of the fingers, or around ``approach`` when given), fingers half flexed.
    """
    c = contacts.mean(0)
    if approach is None:
        base = -(normals[1:].mean(0) - normals[0])
        base = base / (np.linalg.norm(base) + 1e-9)
        dirs = rng.normal(size=(n, 3)) + 0.5 * base
    else:
        dirs = approach[None] + 0.3 * rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    R = random_palm_rotations(dirs, rng)
    pos = c[None] - np.einsum("nij,j->ni", R, PALM_GRASP_POINT)
    q = np.zeros((n, hand.nq))
    q[:, :6] = palm_pose_to_wrist_q(pos, R)
    lo, hi = hand.meta.lower_np[6:], hand.meta.upper_np[6:]
    q[:, 6:] = lo + rng.uniform(0.25, 0.6, size=(n, hand.nq - 6)) * (hi - lo)
    return q


def solve_ik(hand, targets: np.ndarray, inward: np.ndarray, q0: np.ndarray, cfg: IKConfig = IKConfig(),
             active: np.ndarray | None = None, prior: np.ndarray | None = None,
             prior_weight: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched fingertip IK.

    targets, inward: (N, 5, 3) world-frame contact points and inward unit normals; q0: (N, nq).
    ``active`` (N, 5) bool: fingers that must reach their target (default all); an inactive
    finger's residual rows are zero, so only the damping moves its joints. A float array weighs
    each finger's residual instead (0: inactive).
    ``prior`` (N, nq) with ``prior_weight`` w > 0 adds the residual sqrt(w) (prior - q) (units of
    the joints: rad, m), which keeps a frame of an animation near its neighbours' interpolation.
    Returns q (N, nq), tip errors (N, 5) metres, pad angles (N, 5) degrees (0 for inactive fingers).
    """
    wt = None if active is None else np.repeat(np.asarray(active, float), 3, axis=1)  # (N, 15)
    kin = hand.kinematics
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    q = np.clip(np.asarray(q0, float).copy(), lo, hi)
    w = cfg.orientation_weight_m
    eye = np.eye(hand.nq)
    act = np.arange(len(q))  # rows still moving; a row whose step has become tiny is done
    for it in range(cfg.iterations):
        if len(act) == 0:
            break
        qa, ta, ia = q[act], targets[act], inward[act]
        N = len(act)
        p, R, J = kin.pad_jacobian(qa, w)  # J (N, 30, nq): tip positions, then w x pad normals
        z = R[..., :, 2]  # (N, 5, 3) pad normals
        e_p = ta - p
        e_z = w * (ia - z)
        r = np.concatenate([e_p.reshape(N, 15), e_z.reshape(N, 15)], axis=1)
        if wt is not None:
            m = np.concatenate([wt[act], wt[act]], axis=1)
            J = J * m[..., None]
            r = r * m
        JT = np.swapaxes(J, 1, 2)
        H = JT @ J + (cfg.damping ** 2) * eye
        g = (JT @ r[..., None])[..., 0]
        if prior is not None and prior_weight > 0:
            H = H + prior_weight * eye
            g = g + prior_weight * (prior[act] - qa)
        dq = np.linalg.solve(H, g[..., None])[..., 0]
        scale = np.maximum(1.0, np.abs(dq).max(axis=1, keepdims=True) / cfg.max_step_rad)
        q[act] = np.clip(qa + dq / scale, lo, hi)
        if it % 10 == 9:
            act = act[np.abs(dq).max(axis=1) > STATIONARY_STEP]
    p, R = kin.forward(q)
    err = np.linalg.norm(targets - p, axis=-1)
    cosang = np.clip((R[..., :, 2] * inward).sum(-1), -1.0, 1.0)
    ang = np.degrees(np.arccos(cosang))
    if active is not None:
        err, ang = np.where(active, err, 0.0), np.where(active, ang, 0.0)
    return q, err, ang


def within_tolerance(err: np.ndarray, ang: np.ndarray, cfg: IKConfig, tip_m: float | None = None,
                     angle_deg: float | None = None) -> np.ndarray:
    """(N,) rows whose every fingertip is within ``tip_m`` (default ``cfg.tip_tolerance_m``) of
    its target with the pad within ``angle_deg`` (default ``cfg.pad_angle_deg``) of the inward
    normal (errors (N, 5) m, angles (N, 5) deg)."""
    tol = cfg.tip_tolerance_m if tip_m is None else tip_m
    amax = cfg.pad_angle_deg if angle_deg is None else angle_deg
    return (err.max(axis=1) <= tol) & (ang.max(axis=1) <= amax)


def far_off(err: np.ndarray, cfg: IKConfig) -> np.ndarray:
    """(N,) rows with a fingertip farther than ``cfg.hopeless_tip_factor`` tip tolerances from its
    target (errors (N, 5) m): beyond hope once ``cfg.hopeless_after`` iterations are done."""
    return err.max(axis=1) > cfg.hopeless_tip_factor * cfg.tip_tolerance_m


def solve_ik_staged(hand, targets: np.ndarray, inward: np.ndarray, q0: np.ndarray, cfg: IKConfig,
                    on_stage, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`solve_ik` in stages of ``cfg.stage_iterations`` that lets the caller retire rows early.

    After each stage ``on_stage(rows, q, err, ang, done_its, final)`` sees the rows still open
    (indices (M,) into the batch, their q (M, nq), tip errors and pad angles (M, 5)) after
    ``done_its`` iterations and returns an (M,) bool mask of the rows it is done with (typically:
    those that passed the check, those beyond hope, and every restart of a grasp already
    certified); on the last stage (``final``) every row closes. Rows keep iterating from where
    they stopped, so a row open to the end follows the iterations of :func:`solve_ik` (but for
    the steps under ``STATIONARY_STEP`` that a converged row still takes after a stage starts).

    Why: most rows of a batch are beyond hope early (a tip centimetres off, a link in the table)
    and a reachable grasp has often settled well before the last iteration. Measured on the seed
    search and the walk of two cells (about 2,000 rows checked after every 20 iterations): no row
    more than 10 mm off, or touching an obstacle or itself, after 40 iterations passed later, and
    checking every 20 iterations certified more grasps (180 against 157) than checking once at
    the end. Same shapes and frames as :func:`solve_ik`; returns the final q, errors and angles.
    """
    q = np.clip(np.asarray(q0, float).copy(), hand.meta.lower_np, hand.meta.upper_np)
    N = len(q)
    err, ang = np.zeros((N, 5)), np.zeros((N, 5))
    act_all = None if active is None else np.asarray(active)
    total = cfg.iterations
    stage = cfg.stage_iterations if cfg.stage_iterations > 0 else total
    open_rows = np.arange(N)
    done_its = 0
    while len(open_rows):
        its = min(stage, total - done_its)
        final = done_its + its >= total
        sub = IKConfig(**{**cfg.__dict__, "iterations": its})
        qs, es, as_ = solve_ik(hand, targets[open_rows], inward[open_rows], q[open_rows], sub,
                               active=None if act_all is None else act_all[open_rows])
        q[open_rows], err[open_rows], ang[open_rows] = qs, es, as_
        done_its += its
        close = np.asarray(on_stage(open_rows, qs, es, as_, done_its, final), bool)
        if final:
            close[:] = True
        open_rows = open_rows[~close]
    return q, err, ang
