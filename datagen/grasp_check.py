"""The datagen feasibility check for grasps proposed from outside the dataset (CVAE completions,
score labels, the planner's final grasp): fingertip positions in, certified or not out.

Each proposed fingertip is projected onto the object's surface (``projection``, see
:mod:`datagen.surface_projection`): by default onto the closest point of the mesh, with that
triangle's outward normal as the contact normal. A grasp then passes when

1. every contacting fingertip lands on a point clear of obstacles (a pad cannot press on a face
   lying on the table or flush against a wall) and no two contacts are closer than
   ``MIN_CONTACT_SPACING_M``, unless they press from opposite sides (a pinch across a thin part,
   :func:`~datagen.cell.crowded`);
2. the contacting fingers are in wrench closure (paper Section 3, batched simplex);
3. some IK restart (palm facing the contacts from random directions, see
   :func:`~pregrasp.feasibility.hand_ik.initial_guesses`) puts every contacting fingertip within
   tolerance with its pad facing the surface, and the configuration passes the kinematic check in
   the cell's context (joint limits, environment, object penetration, self-collision).

A finger that is not in contact (the index finger of a thumb-only completion, say) has no
target; the rest of the check applies to it unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.cell import PreparedCell, crowded
from datagen.surface_projection import projected_contacts
from pregrasp.feasibility.hand_ik import (
    PALM_GRASP_POINT,
    far_off,
    initial_guesses,
    palm_pose_to_wrist_q,
    solve_ik_staged,
    within_tolerance,
)
from pregrasp.feasibility.kinematic_check import HOPELESS, check_grasp
from pregrasp.feasibility.wrench_batched import wrench_closure_batched


@dataclass
class CheckResult:
    """Outcome per proposed grasp (K grasps)."""

    feasible: np.ndarray  # (K,) bool
    reason: np.ndarray  # (K,) str: '' when feasible, else the first failed criterion
    contacts: np.ndarray  # (K, 5, 3) object frame, metres: the projected contacts (zeros when not in contact)
    normals: np.ndarray  # (K, 5, 3) their outward unit normals, object frame
    hand_q: np.ndarray  # (K, nq) the certified configuration (zeros when infeasible)


def opposition_guesses(hand, contacts_w: np.ndarray, normals_w: np.ndarray, active: np.ndarray, n: int,
                       rng: np.random.Generator) -> np.ndarray:
    """``n`` starting configurations (n, nq) for one grasp (world frame, (5, 3) each, ``active`` (5,))
    built the way the contact-first seed sampler builds them: the palm looks across the squeeze
    axis (the thumb pushes along its inward normal) with the knuckle line along the row of
    contacting fingers, index side first, fingers part flexed."""
    fingers = np.flatnonzero(active[1:]) + 1
    s = -normals_w[0] if active[0] else normals_w[fingers].mean(0)
    s = s / (np.linalg.norm(s) + 1e-12)
    if len(fingers) >= 2:
        u = contacts_w[fingers[-1]] - contacts_w[fingers[0]]
    else:
        u = rng.normal(size=3)
    u = u - (u @ s) * s
    u /= np.linalg.norm(u) + 1e-12
    c = contacts_w[active].mean(0)
    q = np.zeros((n, hand.nq))
    lo, hi = hand.meta.lower_np[6:], hand.meta.upper_np[6:]
    for i in range(n):
        a = np.cross(s, u) * (1.0 if i % 2 == 0 else -1.0) + 0.3 * rng.normal(size=3)
        a -= (a @ s) * s
        if a[2] > 0:
            a[2] = -a[2]
        a /= np.linalg.norm(a) + 1e-12
        y = -a
        x = -u + 0.2 * rng.normal(size=3)
        x -= (x @ y) * y
        x /= np.linalg.norm(x) + 1e-12
        R = np.column_stack([x, y, np.cross(x, y)])
        q[i, :6] = palm_pose_to_wrist_q((c - R @ PALM_GRASP_POINT)[None], R[None])[0]
        q[i, 6:] = lo + rng.uniform(0.3, 0.6, size=hand.nq - 6) * (hi - lo)
    return q


def ik_starts(cell: PreparedCell, contacts_obj: np.ndarray, contacts_w: np.ndarray, normals_w: np.ndarray,
              active: np.ndarray, restarts: int, rng: np.random.Generator, library=None,
              q_init: np.ndarray | None = None) -> np.ndarray:
    """``restarts`` IK starts (restarts, nq) for one grasp ((5, 3) contacts in the object and world
    frames, outward world normals, ``active`` (5,)): ``q_init`` if given, up to half from the
    library's nearest grasps, the rest opposition and random palm placements (2 : 1)."""
    nq = cell.hand.nq
    lib = np.zeros((0, nq)) if library is None else library.warm_starts(
        contacts_obj, active, cell.T, restarts // 2, cell.manifest.id)
    own = np.zeros((0, nq)) if q_init is None else np.asarray(q_init, float).reshape(1, nq)
    rest = restarts - len(lib) - len(own)
    opp = opposition_guesses(cell.hand, contacts_w, normals_w, active, rest - rest // 3, rng)
    return np.concatenate([own, lib, opp, initial_guesses(cell.hand, contacts_w[active], normals_w[active],
                                                          rest // 3, rng)])


def check_grasps(cell: PreparedCell, fingertips_obj: np.ndarray, active: np.ndarray | None = None,
                 restarts: int = 8, seed: int = 0, library=None, closure: str = "all",
                 q_init: np.ndarray | None = None, candidates: int = 3, exposed: bool = False,
                 projection: str = "mesh") -> CheckResult:
    """Certify K proposed grasps of ``cell``: fingertips (K, 5, 3) object frame, metres, ordered
    thumb..little; ``active`` (K, 5) bool marks the contacting fingers (default all).

    ``library``: a :class:`~datagen.grasp_library.GraspLibrary`; when given, half the IK restarts
    start from its nearest grasps, the rest from opposition and random palm placements.
    ``closure``: ``"all"`` (the contacting fingers together are in wrench closure) or ``"any3"``
    (some three of them are: the planner's rule, paper 4.2).
    ``q_init`` (K, nq): one extra IK start per grasp (a refined configuration,
    :mod:`datagen.grasp_refine`), taking the place of one opposition guess.
    ``candidates``: how many restarts, closest first, get the collision checks.
    ``exposed``: project the fingertips onto the surface clear of obstacles only (see
    :func:`~datagen.surface_projection.project_to_mesh`), instead of onto the closest point, which
    may lie on an occluded face. ``projection``: onto the mesh or the cell's surface samples
    (:data:`~datagen.surface_projection.PROJECTIONS`)."""
    tips = np.asarray(fingertips_obj, float).reshape(-1, 5, 3)
    K = len(tips)
    active = np.ones((K, 5), bool) if active is None else np.asarray(active, bool)
    c, n, clear = projected_contacts(cell, tips, active, exposed, projection)
    reason = np.full(K, "", dtype=object)
    q_out = np.zeros((K, cell.hand.nq))
    rng = np.random.default_rng(seed)
    for k in range(K):
        a = active[k]
        if a.sum() < 2:
            reason[k] = "too_few_contacts"
        elif not clear[k, a].all():
            reason[k] = "occluded_contact"
        elif crowded(c[k, a], n[k, a]):
            reason[k] = "spacing"
    # wrench closure of the contacting fingers, grouped by how many there are
    todo = np.flatnonzero(reason == "")
    if closure == "all":
        for m in np.unique(active[todo].sum(1)):
            grp = todo[active[todo].sum(1) == m]
            pc = np.stack([c[k, active[k]] for k in grp])
            nc = np.stack([n[k, active[k]] for k in grp])
            w = wrench_closure_batched(pc, nc, cell.wcfg)
            reason[grp[~w.feasible]] = "wrench"
    elif closure == "any3":
        from itertools import combinations

        ok = np.zeros(K, bool)
        for trio in combinations(range(5), 3):
            t = list(trio)
            grp = todo[active[todo][:, t].all(1) & ~ok[todo]]
            if len(grp):
                ok[grp[wrench_closure_batched(c[grp][:, t], n[grp][:, t], cell.wcfg).feasible]] = True
        reason[todo[~ok[todo]]] = "wrench"
    else:
        raise ValueError(f"closure must be 'all' or 'any3', got {closure!r}")
    todo = np.flatnonzero(reason == "")
    if len(todo):
        tw = cell.to_world(c[todo].reshape(-1, 3)).reshape(-1, 5, 3)
        nw = cell.to_world(n[todo].reshape(-1, 3), vec=True).reshape(-1, 5, 3)
        q0 = np.concatenate([ik_starts(cell, c[k], tw[j], nw[j], active[k], restarts, rng, library,
                                       None if q_init is None else q_init[k]) for j, k in enumerate(todo)])
        rep = np.repeat(np.arange(len(todo)), restarts)
        cfg = cell.ikcfg
        checked = np.zeros(len(todo), int)  # collision checks spent per grasp (at most ``candidates``)
        first = [None] * len(todo)  # the first failed criterion, the most telling one
        decided = np.zeros(len(todo), bool)

        def judge(q, err, ang, j, count: bool) -> str | None:
            why = check_grasp(cell.hand, q, err, ang, cell.scene, cfg)
            checked[j] += count
            if why is None:
                q_out[todo[j]] = q
                decided[j] = True
            elif first[j] is None:
                first[j] = why
            return why

        def decide(rows, q, err, ang, done_its, final):
            # as in PreparedCell.certify: a settled restart is checked (outside the ``candidates``
            # budget) and its grasp is done once one passes; restarts beyond hope retire; after
            # the last stage the closest remaining restarts are checked, ``candidates`` at most
            if final:
                for i in np.argsort(err.max(1), kind="stable"):
                    j = rep[rows[i]]
                    if not decided[j] and checked[j] < candidates:
                        judge(q[i], err[i], ang[i], j, count=True)
                return np.ones(len(rows), bool)
            settled = within_tolerance(err, ang, cfg, cfg.settled_tip_m, cfg.settled_pad_angle_deg)
            late = done_its >= cfg.hopeless_after
            lost = far_off(err, cfg) if late else np.zeros(len(rows), bool)
            done = np.zeros(len(rows), bool)
            for i in range(len(rows)):
                j = rep[rows[i]]
                if decided[j]:
                    continue
                if settled[i]:
                    done[i] = late and judge(q[i], err[i], ang[i], j, count=False) in HOPELESS
                elif lost[i]:
                    done[i] = True
                    first[j] = first[j] or "tip_error"
            return done | decided[rep[rows]]

        solve_ik_staged(cell.hand, tw[rep], -nw[rep], q0, cfg, decide, active=active[todo][rep])
        for j, k in enumerate(todo):
            reason[k] = "" if decided[j] else (first[j] or "tip_error")
    feasible = reason == ""
    return CheckResult(feasible=feasible, reason=reason.astype(str), contacts=c, normals=n, hand_q=q_out)
