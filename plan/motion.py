"""Hand motion synthesis (paper 4.4): the whole 28-DoF hand along a planned pregrasp.

Input: the planner's recorded trajectory (object pose and thumb/index fingertip spheres per
physics step, stage starts) and the completed five-finger grasp at the final pose. Output: a hand
configuration per animation frame (:mod:`plan.motion_targets` says which frames and what they ask).

The multi-layer strategy of the paper:

1. **Keyframes** (the first frame of each contact stage and the last frame) are solved one after
   the other. In ``reverse`` order the last keyframe (the five-finger grasp, the most constrained
   frame) comes first, started from the planner's certified grasp configuration when there is one,
   and every earlier keyframe is started from the solution of the keyframe after it. In
   ``forward`` order the first keyframe comes first (from palm placements facing its contacts)
   and each later one is started from the one before (the comparison of paper Figure 7).
   "Started from" carries the wrist with the object: the neighbour's palm pose is expressed in the
   object frame and put back at this frame's object pose, the finger joints are copied.
2. **In-between frames** are initialised by interpolating their two keyframes (palm pose in the
   object frame: position linearly, rotation by slerp; finger joints linearly) and refined with
   a pull towards that interpolation (smoothness), all frames in one batch.
3. Every frame goes through :func:`plan.motion_solve.solve_frames`: several attempts, then the
   tolerance ladder; the accepted rung of each frame is recorded.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from datagen.grasp_check import opposition_guesses
from plan.motion_config import MotionConfig
from plan.motion_measures import motion_measures
from plan.motion_solve import FrameSolution, perturbed, solve_frames
from plan.motion_targets import FrameTargets, SurfaceProjector, frame_targets
from pregrasp.feasibility.hand_ik import euler_rxyz, initial_guesses, move_wrist, rxyz_matrix
from pregrasp.feasibility.kinematic_check import SceneGeometry


@dataclass
class MotionResult:
    """F animation frames (world frame) and how they were obtained."""

    frames: FrameTargets
    solution: FrameSolution
    keyframe_order: list[int]  # frame indices of the keyframes in the order they were solved
    keyframe_init: np.ndarray  # (K, nq) the initial guess of each keyframe, in solve order
    init_source: list[str]  # per keyframe in solve order: certified_grasp | guesses | next_keyframe | previous_keyframe
    final_source: str  # what the last frame's grasp is: certified_completion | uncertified_completion
    order: str
    rungs: int  # length of the tolerance ladder: a frame whose level equals it met no rung
    timings_s: dict = field(default_factory=dict)
    measures: dict = field(default_factory=dict)

    def arrays(self) -> dict:
        """What ``motion.npz`` stores (see :mod:`plan.run_output`)."""
        s, f = self.solution, self.frames
        return {"hand_frames": f.steps, "hand_q": s.q, "tolerance_level": s.level, "keyframe": f.keyframe,
                "contacting": f.contacting, "tip_targets": f.targets, "tip_error": s.tip_error,
                "penetration_object": s.object_penetration_m, "penetration_env": s.environment_penetration_m,
                "self_collision": s.self_collision, "keyframe_order": np.array(self.keyframe_order),
                "keyframe_init": self.keyframe_init}


def motion_grasp(completions: np.ndarray, feasible: np.ndarray, hand_q: np.ndarray | None,
                 contacting: np.ndarray | None = None) -> dict:
    """The last frame's grasp among a plan's completions (P, 5, 3) object frame: the first
    feasible one (with its certified ``hand_q`` (nq,)), else the first one, uncertified. Returns
    the ``grasp_obj`` / ``grasp_contacting`` / ``grasp_q`` arguments of :func:`synthesize_motion`;
    ``contacting`` (5,) defaults to the fingers the completion places (non-zero rows)."""
    feas = np.asarray(feasible, bool)
    k = int(np.argmax(feas)) if feas.any() else 0
    g = completions[k]
    q = None if hand_q is None or not np.isfinite(hand_q).all() else np.asarray(hand_q, float)
    return {"grasp_obj": g, "grasp_contacting": np.abs(g).sum(-1) > 0 if contacting is None else contacting,
            "grasp_q": q}


def carry(q: np.ndarray, T_from: np.ndarray, T_to: np.ndarray) -> np.ndarray:
    """Configuration ``q`` (nq,) with its wrist moved rigidly along with the object from pose
    ``T_from`` to ``T_to`` (4, 4); finger joints unchanged."""
    return move_wrist(q, T_to @ np.linalg.inv(T_from))


def interpolate(qa: np.ndarray, qb: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Configurations (n, nq) between two (n, nq) ones expressed at the same object pose: wrist
    position and finger joints linearly, wrist rotation by slerp, at fractions ``alpha`` (n,)."""
    out = qa + alpha[:, None] * (qb - qa)
    for i in range(len(alpha)):
        key = Rotation.from_matrix(np.stack([rxyz_matrix(qa[i, 3:6]), rxyz_matrix(qb[i, 3:6])]))
        out[i, 3:6] = euler_rxyz(Slerp([0.0, 1.0], key)([alpha[i]]).as_matrix()[0])
    return out


def _guesses(hand, ft: FrameTargets, f: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, nq) palm placements facing frame ``f``'s contacts (or the object from above)."""
    c = ft.contacting[f]
    if c.any():
        return opposition_guesses(hand, ft.targets[f], -ft.inward[f], c, n, rng)
    centre = ft.object_pose[f][:3, 3]
    return initial_guesses(hand, centre[None], np.array([[0.0, 0.0, 1.0]]), n, rng,
                           approach=np.array([0.0, 0.0, -1.0]))


def synthesize_motion(hand, obj, boxes, record: dict, stage_starts: np.ndarray, grasp_obj: np.ndarray,
                      grasp_contacting: np.ndarray, grasp_q: np.ndarray | None, tip_radius_m: float,
                      cfg: MotionConfig = MotionConfig(), timestep_s: float = 1.0 / 250.0) -> MotionResult:
    """The hand along a recorded plan.

    ``obj``: the processed object (surface samples, collision parts); ``boxes``: the scene's
    obstacles; ``record``: the rollout's per-step arrays; ``stage_starts`` (N,) first step of
    each stage; ``grasp_obj`` (5, 3) the completed grasp (object frame) with its contacting
    fingers ``grasp_contacting`` (5,), and ``grasp_q`` (nq,) its certified configuration, or
    None when the completion was not certified (the last frame is then solved from palm guesses).
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng(cfg.seed)
    proj = SurfaceProjector(obj.points, obj.normals)
    ft = frame_targets(record, stage_starts, proj, tip_radius_m, grasp_obj, grasp_contacting, cfg.frame_stride)
    F, nq, A = len(ft), hand.nq, max(1, int(cfg.attempts))
    scene = SceneGeometry.build(boxes, [v for v, _ in obj.parts], ft.object_pose[0])
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    keys = np.flatnonzero(ft.keyframe)
    seq = keys[::-1] if cfg.order == "reverse" else keys
    q = np.zeros((F, nq))
    sol_rows: dict[int, tuple] = {}
    inits, sources = [], []
    for j, f in enumerate(seq):
        f = int(f)
        if j == 0 and f == F - 1 and grasp_q is not None:
            init, src = np.asarray(grasp_q, float), "certified_grasp"
            starts, prior = perturbed(init[None], A, cfg, lo, hi, rng), init[None]
        elif j == 0:
            starts = _guesses(hand, ft, f, A, rng)[None]
            init, src, prior = starts[0, 0], "guesses", None
        else:
            p = int(seq[j - 1])
            init = carry(q[p], ft.object_pose[p], ft.object_pose[f])
            src = "next_keyframe" if cfg.order == "reverse" else "previous_keyframe"
            # the neighbour's solution and copies of it first; fresh palm placements only as a
            # fallback (the tie-break prefers solutions near the neighbour's)
            starts = np.concatenate([perturbed(init[None], A, cfg, lo, hi, rng),
                                     _guesses(hand, ft, f, cfg.fallback_guesses, rng)[None]], axis=1)
            prior = init[None]
        s = solve_frames(hand, ft, np.array([f]), starts, prior, cfg.keyframe_prior_weight, scene, proj, cfg)
        q[f] = s.q[0]
        sol_rows[f] = s
        inits.append(init)
        sources.append(src)
    t_key = time.perf_counter() - t0
    # in-between frames: interpolate the two keyframes around each, refine all in one batch
    mid = np.flatnonzero(~ft.keyframe)
    if len(mid):
        a = keys[np.searchsorted(keys, mid) - 1]
        b = keys[np.searchsorted(keys, mid)]
        alpha = (ft.steps[mid] - ft.steps[a]) / (ft.steps[b] - ft.steps[a])
        qa = np.stack([carry(q[x], ft.object_pose[x], ft.object_pose[m]) for x, m in zip(a, mid)])
        qb = np.stack([carry(q[x], ft.object_pose[x], ft.object_pose[m]) for x, m in zip(b, mid)])
        qi = np.clip(interpolate(qa, qb, alpha), lo, hi)
        s_mid = solve_frames(hand, ft, mid, perturbed(qi, A, cfg, lo, hi, rng), qi, cfg.prior_weight, scene, proj,
                             cfg)
    sol = FrameSolution(q=q, level=np.zeros(F, int), tip_error=np.zeros((F, 5)), object_penetration_m=np.zeros(F),
                        environment_penetration_m=np.zeros(F), self_collision=np.zeros(F, bool))
    parts = [(np.array([f]), s) for f, s in sol_rows.items()] + ([(mid, s_mid)] if len(mid) else [])
    for rows, s in parts:
        for name in ("q", "level", "tip_error", "object_penetration_m", "environment_penetration_m",
                     "self_collision"):
            getattr(sol, name)[rows] = getattr(s, name)
    wall = time.perf_counter() - t0
    res = MotionResult(frames=ft, solution=sol, keyframe_order=[int(f) for f in seq], keyframe_init=np.stack(inits),
                       init_source=sources, final_source="certified_completion" if grasp_q is not None
                       else "uncertified_completion", order=cfg.order, rungs=len(cfg.ladder),
                       timings_s={"keyframes": round(t_key, 3), "in_between": round(wall - t_key, 3),
                                  "total": round(wall, 3), "per_frame": round(wall / F, 4)})
    res.measures = motion_measures(res, res.rungs, timestep_s)
    return res


__all__ = ["MotionResult", "carry", "interpolate", "motion_grasp", "synthesize_motion"]
