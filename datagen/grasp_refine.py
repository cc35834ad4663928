"""Kinematic refinement of proposed grasps: slide the predicted fingers to where the hand reaches.

A generated completion (the CVAE's middle, ring and little fingertips) is usually a centimetre
or so away from a placement the hand can realise with the given thumb and index contacts: the
strict check (:func:`datagen.grasp_check.check_grasps`) then fails it on tip error although a
feasible grasp lies next to it. Refinement alternates

1. fingertip IK towards the current targets (every restart, batched), and
2. re-targeting each *free* finger (contacting, not fixed) to the surface sample nearest its
   current fingertip, among the samples clear of obstacles (a search over candidates, so random
   samples are fine here: the check then lands a refined finger on its own sample),

for a few rounds, then keeps the restart with the smallest tip error. The fixed fingers (the
thumb and/or index contacts that the manipulation produced) never move. A free finger may slide
at most ``max_slide_m`` from its proposed contact (the wanted point is pulled back to that radius
before it is projected), so refinement stays a local correction of the proposal and does not
become a grasp search of its own.

The refined fingertips are proposals like any other: the caller certifies them with the same
strict check (wrench closure, tolerance, collisions), warm-started from the refined
configuration. Refinement certifies nothing by itself.

Not in the paper (its r_suc counts raw samples), so it is off by default
(``train.completion_check.refine``); switched on, the completion metrics, labels and planner
all count refined completions.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from datagen.cell import PreparedCell
from datagen.grasp_check import ik_starts
from datagen.surface_projection import projected_contacts
from pregrasp.feasibility.hand_ik import solve_ik


@dataclass(frozen=True)
class RefineConfig:
    """Refinement settings (``params.yaml: train.completion_check`` sets rounds and slide)."""

    rounds: int = 4
    """IK / re-target alternations."""
    iterations_per_round: int = 30
    """IK iterations per round."""
    max_slide_m: float = 0.03
    """Largest distance a free finger's contact may move from its proposal, metres."""
    free_weight: float = 0.3
    """IK weight of a free finger's residual (fixed fingers: 1), so an unreachable proposal gives
    way instead of pulling the fixed fingers off their contacts."""


@dataclass
class Refined:
    """Refined proposals for K grasps."""

    tips: np.ndarray  # (K, 5, 3) object frame, metres: surface samples (inactive fingers: as given)
    q: np.ndarray  # (K, nq) the IK configuration the refinement ended in (a warm start)
    slide_m: np.ndarray  # (K, 5) distance each contact moved from its projected proposal


def refine_grasps(cell: PreparedCell, fingertips_obj: np.ndarray, active: np.ndarray, fixed: np.ndarray,
                  cfg: RefineConfig = RefineConfig(), restarts: int = 8, seed: int = 0,
                  library=None, projection: str = "mesh") -> Refined:
    """Refine K proposals: fingertips (K, 5, 3) object frame; ``active`` (K, 5) contacting fingers;
    ``fixed`` (K, 5) fingers whose contacts must not move (a subset of ``active``). The proposals
    start where the check would put them (``projection``, :mod:`datagen.surface_projection`)."""
    tips = np.asarray(fingertips_obj, float)
    K = len(tips)
    active, fixed = np.asarray(active, bool), np.asarray(fixed, bool) & np.asarray(active, bool)
    free = active & ~fixed
    c0, n0, _ = projected_contacts(cell, tips, active, projection=projection)
    if K == 0 or not free.any() or cell.exposed is None:
        return Refined(tips=np.where(active[..., None], c0, tips), q=np.zeros((K, cell.hand.nq)),
                       slide_m=np.zeros((K, 5)))
    rng = np.random.default_rng(seed)
    tree, clear_idx = cell.exposed
    Rw, tw0 = cell.T[:3, :3], cell.T[:3, 3]
    cw = cell.to_world(c0.reshape(-1, 3)).reshape(K, 5, 3)
    nw = cell.to_world(n0.reshape(-1, 3), vec=True).reshape(K, 5, 3)
    q = np.concatenate([ik_starts(cell, c0[k], cw[k], nw[k], active[k], restarts, rng, library) for k in range(K)])
    rep = np.repeat(np.arange(K), restarts)
    act_r, free_r = active[rep], free[rep]
    weight = np.where(free_r, float(cfg.free_weight), act_r.astype(float))
    c_r, n_r = c0[rep].copy(), n0[rep].copy()
    ikcfg = replace(cell.ikcfg, iterations=int(cfg.iterations_per_round))
    for _ in range(int(cfg.rounds)):
        tw = cell.to_world(c_r.reshape(-1, 3)).reshape(-1, 5, 3)
        inward = -cell.to_world(n_r.reshape(-1, 3), vec=True).reshape(-1, 5, 3)
        q, _, _ = solve_ik(cell.hand, tw, inward, q, ikcfg, active=weight)
        p, _ = cell.hand.kinematics.forward(q)
        p_obj = (p - tw0) @ Rw  # world -> object frame
        # a free finger's new target: the clear sample nearest its fingertip, kept within the slide bound
        want = np.where(free_r[..., None], p_obj, c_r)
        d = np.linalg.norm(want - c0[rep], axis=-1, keepdims=True)
        want = c0[rep] + (want - c0[rep]) * np.minimum(1.0, cfg.max_slide_m / np.maximum(d, 1e-12))
        _, j = tree.query(want.reshape(-1, 3))
        near = clear_idx[j].reshape(-1, 5)
        c_r = np.where(free_r[..., None], cell.pts[near], c_r)
        n_r = np.where(free_r[..., None], cell.nrm[near], n_r)
    tw = cell.to_world(c_r.reshape(-1, 3)).reshape(-1, 5, 3)
    p, _ = cell.hand.kinematics.forward(q)
    err = np.where(act_r, np.linalg.norm(p - tw, axis=-1), 0.0).max(1).reshape(K, restarts)
    best = np.arange(K) * restarts + err.argmin(1)
    out = np.where(active[..., None], c_r[best], tips)
    return Refined(tips=out, q=q[best], slide_m=np.where(active, np.linalg.norm(out - c0, axis=-1), 0.0))
