"""What ``pregrasp plan`` writes: ``DIR/metrics.json`` and ``DIR/trajectory.npz``.

trajectory.npz (T steps of the chosen path's recorded rollout, world frame, metres):
``object_pose`` (T, 4, 4), ``tips`` (T, 2, 3) fingertip centres (thumb, index), ``targets``
(T, 2, 3) (NaN while detached), ``active`` (T, 2), ``forces`` (T, 2, 3) N, ``stage`` (T,),
``stage_boundaries`` (N,) first step of each stage, ``path_nodes`` (N, 2) triangle pairs,
``final_contacts`` (2, 3) object frame (invalid token where detached), ``completions`` (P, 5, 3)
object frame, ``feasible`` (P,), ``hand_q`` (nq,) of the first feasible completion (NaN if none),
``controls_*`` the stored controls (modes, barycentric, knots) that replay the trajectory.

states.npz (S states: the start of each stage and the final state of every path tried that was
simulated, :func:`path_states`): ``path`` (S,) index into ``metrics.json``'s paths, ``stage``
(S,) the stage whose start it is (N: the final state), ``object_pose`` (S, 4, 4) world,
``contacts`` (S, 2, 3) thumb and index object frame (invalid token where detached): the states
the planner's own search reached, which ``pregrasp plan-labels`` labels (plan/state_labels.py);
``scenario`` () and ``object_scale`` (3,) (``plan.object_scale``, the factors on the scenario's
own scale) say which scene to rebuild for that.

motion.npz (when motion synthesis ran, :mod:`plan.motion`; F animation frames): ``hand_frames``
(F,) physics step of each frame (index into trajectory.npz's per-step arrays), ``hand_q`` (F, nq)
in the hand URDF's joint order, ``tolerance_level`` (F,) accepted rung of the loosening ladder
(``len(ladder)`` = no rung met), ``keyframe`` (F,), ``contacting`` (F, 5), ``tip_targets`` (F, 5, 3),
``tip_error`` (F, 5) m, ``penetration_object`` / ``penetration_env`` (F,) m, ``self_collision`` (F,),
``keyframe_order`` (K,) frame indices in solve order, ``keyframe_init`` (K, nq) their initial guesses.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from plan.planner import chosen_outcome
from plan.rollout import stage_starts
from pregrasp.io.atomic_write import write_bytes, write_json


def rollout_losses(rollout) -> dict:
    """Why a path's reported rollout may end with fewer fingers than its modes ask for: stages in
    which an active finger lost contact or could not be placed (``lost_stages``), and of those the
    placements refused because the fingertip would start inside an obstacle (``blocked``)."""
    if not hasattr(rollout, "lost"):  # a baseline's static contacts: nothing simulated
        return {}
    return {"lost_stages": int(rollout.lost), "blocked": int(rollout.blocked)}


def object_motion(rollout) -> dict:
    """How far the path's reported rollout moved the object: its origin's displacement
    (``object_moved_m``) and the angle of its rotation (``object_turned_deg``) from the start
    of the first stage to the final state. The first thing to read when no completion passes:
    a pregrasp that never moved the object leaves it where it cannot be grasped."""
    if not hasattr(rollout, "stage_poses"):  # a baseline's static contacts: nothing simulated
        return {}
    T0, T1 = np.asarray(rollout.stage_poses[0], float), np.asarray(rollout.final_pose, float)
    R = T1[:3, :3] @ T0[:3, :3].T
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    return {"object_moved_m": round(float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])), 5),
            "object_turned_deg": round(float(np.degrees(np.arccos(cos))), 2)}


def path_states(outcomes) -> dict:
    """The object poses and finger contacts at the start of every stage and at the end of each
    simulated path (see the module docstring, states.npz); empty arrays when none was simulated."""
    path, stage, poses, contacts = [], [], [], []
    for i, o in enumerate(outcomes):
        r = o.rollout
        if r is None or not hasattr(r, "stage_poses"):  # exploded, or a baseline's static contacts
            continue
        n = len(r.stage_poses)
        path += [i] * (n + 1)
        stage += list(range(n + 1))
        poses += [*np.asarray(r.stage_poses, float), np.asarray(r.final_pose, float)]
        contacts += [*np.asarray(r.stage_contacts, float), np.asarray(r.final_contacts, float)]
    return {"path": np.asarray(path, np.int64), "stage": np.asarray(stage, np.int64),
            "object_pose": np.asarray(poses, float).reshape(-1, 4, 4),
            "contacts": np.asarray(contacts, float).reshape(-1, 2, 3)}


def metrics_of(result, params: dict) -> dict:
    cert = result.certification
    return {
        "scenario": result.scenario,
        "seed": result.seed,
        "success": bool(result.success),
        "r_suc": round(float(result.r_suc), 6),
        "n_path": int(result.n_path),
        "wall_time_s": round(float(result.wall_time_s), 3),
        "timings_s": result.timings_s,
        "graph": result.graph_stats,
        "certification": cert,
        "lift": result.lift,
        "motion": result.motion.measures if result.motion is not None else None,
        "paths": [{"nodes": o.nodes.tolist(), "path_score": None if o.path_score is None else round(o.path_score, 6),
                   "mppi_cost": round(o.cost, 6) if np.isfinite(o.cost) else None,
                   "final_mode": o.final_mode, "r_suc": round(o.r_suc, 6), "wall_s": round(o.wall_s, 3),
                   **rollout_losses(o.rollout), **object_motion(o.rollout),
                   **({"exploded": o.exploded} if o.exploded else {}),
                   **({"rejected": o.rejected} if o.rejected else {}),
                   **({"completion_failures": o.failures} if o.failures else {}),
                   **({"verified": o.verified} if o.verified else {}),
                   **({"placement": o.placement} if o.placement else {})}
                  for o in result.outcomes],
        "score_variant": params["plan"]["score_variant"],
        "profile": params.get("profile"),
    }


def write_run(out: Path, result, params: dict) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = metrics_of(result, params)
    chosen = chosen_outcome(result.outcomes)
    if chosen is not None:
        rec = chosen.rollout.record
        arrays = {k: rec[k] for k in ("object_pose", "tips", "targets", "active", "forces", "stage")}
        arrays.update({
            "stage_boundaries": stage_starts(rec["stage"], len(chosen.nodes)),
            "path_nodes": chosen.nodes, "final_contacts": chosen.rollout.final_contacts,
            "completions": chosen.completions if chosen.completions is not None else np.zeros((0, 5, 3)),
            "feasible": chosen.feasible if chosen.feasible is not None else np.zeros(0, bool),
            "hand_q": chosen.hand_q if chosen.hand_q is not None else np.full(28, np.nan),
            "controls_modes": chosen.controls.modes, "controls_bary": chosen.controls.bary,
            "controls_knots": chosen.controls.knots,
        })
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        write_bytes(out / "trajectory.npz", buf.getvalue())
    buf = io.BytesIO()
    scale = params["plan"].get("object_scale") if "plan" in params else None
    np.savez(buf, **path_states(result.outcomes), scenario=np.asarray(result.scenario),
             object_scale=np.asarray(scale if scale is not None else (1.0, 1.0, 1.0), float))
    write_bytes(out / "states.npz", buf.getvalue())
    if result.motion is not None:
        buf = io.BytesIO()
        np.savez(buf, **result.motion.arrays())
        write_bytes(out / "motion.npz", buf.getvalue())
    write_json(out / "metrics.json", m)
    return m
