"""Solving animation frames: attempts, the loosening ladder, and the record of what was accepted.

A frame is solved by fingertip IK (:func:`pregrasp.feasibility.hand_ik.solve_ik`, batched over
frames and attempts) from several starts: the given initial guess first, then perturbed copies.
Collisions are not terms of the least-squares objective (they are not smooth on convex hulls);
they are measured on each attempt (:mod:`pregrasp.feasibility.hand_clearance`) and decide which
attempt is taken. A second pass pushes a non-contacting finger that came too close to the object
back out to ``clearance_m``. The accepted attempt is the one meeting the tightest rung of the
tolerance ladder (ties: the one closest to the initial guess); a frame that meets no rung keeps
its smallest-error attempt and is recorded as failed (level = number of rungs).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from plan.motion_config import MotionConfig
from plan.motion_targets import FrameTargets, SurfaceProjector
from pregrasp.feasibility.hand_clearance import FINGER_PREFIXES, Violations, violations
from pregrasp.feasibility.hand_ik import solve_ik
from pregrasp.feasibility.ik_config import IKConfig
from pregrasp.feasibility.kinematic_check import SceneGeometry

SELF_COLLISION_COST_M = 0.01
"""Weight of a self-collision, in metres of tip error or depth, when no attempt meets any rung."""


@dataclass
class FrameSolution:
    """Per solved frame (n frames)."""

    q: np.ndarray  # (n, nq)
    level: np.ndarray  # (n,) int: accepted rung of the ladder; len(ladder) = failed
    tip_error: np.ndarray  # (n, 5) m, 0 for non-contacting fingers
    object_penetration_m: np.ndarray  # (n,)
    environment_penetration_m: np.ndarray  # (n,)
    self_collision: np.ndarray  # (n,) bool


def perturbed(q0: np.ndarray, n: int, cfg: MotionConfig, lo: np.ndarray, hi: np.ndarray,
              rng: np.random.Generator) -> np.ndarray:
    """(len(q0), n, nq): attempt 0 is ``q0`` itself, the others ``q0`` plus joint noise."""
    q = np.repeat(np.asarray(q0, float)[:, None], n, axis=1)
    if n > 1:
        noise = rng.normal(size=q[:, 1:].shape) * cfg.perturb_rad
        noise[..., :3] *= 0.1  # wrist translation: metres
        noise[..., 3:6] *= 0.5
        q[:, 1:] = np.clip(q[:, 1:] + noise, lo, hi)
    return q


def finger_joint_mask(hand) -> np.ndarray:
    """(5, nq) bool: the joints of each finger (thumb .. little)."""
    names = hand.meta.joint_names
    return np.array([[n.startswith(p) for n in names] for p in FINGER_PREFIXES])


def relax_free_fingers(hand, q: np.ndarray, contacting: np.ndarray) -> np.ndarray:
    """Copies of q (n, nq) with the joints of every non-contacting finger (contacting (n, 5)) set
    to the open hand (all joints 0, within limits): the attempt that undoes a grasp's finger
    posture where those fingers have nothing to hold."""
    m = finger_joint_mask(hand)  # (5, nq)
    free = (~np.asarray(contacting, bool))[:, :, None] & m[None]  # (n, 5, nq)
    open_q = np.clip(np.zeros(hand.nq), hand.meta.lower_np, hand.meta.upper_np)
    return np.where(free.any(1), open_q[None], q)


def _pushout(hand, q: np.ndarray, ft: FrameTargets, rows: np.ndarray, proj: SurfaceProjector,
             clearance_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets, directions and active mask (R, 5, ...) adding, for every non-contacting finger
    whose pad lies closer than ``clearance_m`` to the surface, a point ``clearance_m`` out."""
    p, R = hand.kinematics.forward(q)
    tg, inn, act = ft.targets[rows].copy(), ft.inward[rows].copy(), ft.contacting[rows].copy()
    for r in range(len(q)):
        T = ft.object_pose[rows[r]]
        s, n, _ = proj.project(p[r], T)
        gap = ((p[r] - s) * n).sum(-1)
        near = ~act[r] & (gap < clearance_m)
        tg[r, near] = s[near] + clearance_m * n[near]
        inn[r, near] = R[r, near, :, 2]  # no pad-direction demand on a finger pushed clear
        act[r, near] = True
    return tg, inn, act


def solve_frames(hand, ft: FrameTargets, frames: np.ndarray, starts: np.ndarray, prior: np.ndarray | None,
                 prior_weight: float, scene: SceneGeometry, proj: SurfaceProjector, cfg: MotionConfig) -> FrameSolution:
    """Solve ``frames`` (n,) of ``ft`` from ``starts`` (n, A, nq) (A attempts each, the first being
    the initial guess proper, plus one with its free fingers opened); ``prior``
    (n, nq) is the configuration each frame is pulled towards with ``prior_weight``."""
    frames = np.asarray(frames)
    # one more attempt: the initial guess with the fingers that are not in contact opened
    starts = np.concatenate([starts, relax_free_fingers(hand, starts[:, 0], ft.contacting[frames])[:, None]], 1)
    n, A, nq = starts.shape
    rows = np.repeat(frames, A)
    q0 = starts.reshape(n * A, nq)
    pr = None if prior is None else np.repeat(prior, A, axis=0)
    ik = IKConfig(iterations=cfg.iterations)
    tg, inn, act = ft.targets[rows], ft.inward[rows], ft.contacting[rows]
    q1, _, _ = solve_ik(hand, tg, inn, q0, ik, active=act, prior=pr, prior_weight=prior_weight)
    tg2, inn2, act2 = _pushout(hand, q1, ft, rows, proj, cfg.clearance_m)
    q2, _, _ = solve_ik(hand, tg2, inn2, q1, ik, active=act2, prior=pr, prior_weight=prior_weight)
    cand = np.concatenate([q1.reshape(n, A, nq), q2.reshape(n, A, nq)], axis=1)  # (n, 2A, nq)
    p, _ = hand.kinematics.forward(cand.reshape(-1, nq))
    err = np.linalg.norm(p.reshape(n, 2 * A, 5, 3) - ft.targets[frames][:, None], axis=-1)
    err = np.where(ft.contacting[frames][:, None], err, 0.0)  # (n, 2A, 5)
    dist = np.abs(cand - starts[:, :1]).sum(-1)  # closeness to the initial guess
    ladder = cfg.ladder
    out = FrameSolution(q=np.zeros((n, nq)), level=np.full(n, len(ladder)), tip_error=np.zeros((n, 5)),
                        object_penetration_m=np.zeros(n), environment_penetration_m=np.zeros(n),
                        self_collision=np.zeros(n, bool))
    for i, f in enumerate(frames):
        geo = replace(scene, object_pose=ft.object_pose[f])
        memo: dict[int, Violations] = {}

        def viol(c: int) -> Violations:
            if c not in memo:
                memo[c] = violations(hand, cand[i, c], geo, ft.contacting[f])
            return memo[c]

        emax = err[i].max(1)
        order = np.lexsort((dist[i], emax))
        chosen = None
        for lv, rung in enumerate(ladder):
            for c in order:
                if emax[c] > rung.tip_m:
                    break  # sorted by error: no later attempt meets this rung either
                v = viol(c)
                if (v.object_penetration_m <= rung.object_penetration_m
                        and v.environment_penetration_m <= rung.environment_penetration_m
                        and (rung.self_collision or not v.self_collision)):
                    chosen = (lv, c)
                    break
            if chosen is not None:
                break
        if chosen is None:  # meets no rung: keep the attempt with the smallest total violation
            bad = [emax[c] + viol(c).object_penetration_m + viol(c).environment_penetration_m
                   + SELF_COLLISION_COST_M * viol(c).self_collision for c in range(len(emax))]
            chosen = (len(ladder), int(np.argmin(bad)))
        lv, c = chosen
        v = viol(c)
        out.q[i], out.level[i], out.tip_error[i] = cand[i, c], lv, err[i, c]
        out.object_penetration_m[i], out.environment_penetration_m[i] = v.object_penetration_m, \
            v.environment_penetration_m
        out.self_collision[i] = v.self_collision
    return out


__all__ = ["FrameSolution", "perturbed", "solve_frames"]
