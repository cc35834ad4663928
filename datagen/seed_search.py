"""Automatic seed grasps for a cell (the paper defines three by hand per object).

Two samplers feed the certification in rounds:

- *hand-first*: a palm pose facing the object from a direction that does not come from below the
  table, fingers closed along a flexion synergy until each tip touches, tips projected onto the
  surface samples the pads roughly face;
- *contact-first* (opposition): a thumb contact, the index finger across the object on a surface
  facing back at the thumb, the other fingers in a row beside it spaced by the object's span, and
  several palm poses per contact set that look across the squeeze axis and start clear of
  obstacles.

Accepted seeds must differ in approach direction by ``min_seed_angle_deg``.
"""

from __future__ import annotations

import numpy as np

from datagen.cell import (
    FACING_COS,
    MAX_PROJECTION_M,
    MIN_CONTACT_SPACING_M,
    PALM_FACE_Y,
    PreparedCell,
    clear_of_boxes,
    crowded,
)
from pregrasp.feasibility.hand_ik import PALM_GRASP_POINT, palm_pose_to_wrist_q, random_palm_rotations
from pregrasp.hand.fingertip_kinematics import cross3


def _seed_candidates(cell: PreparedCell, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``k`` hand-first samples: (contact indices (k', 5), configurations (k', nq), approach (k', 3))."""
    hand, rng = cell.hand, cell.rng
    # half the palms come along the object's axes with the fingers along another axis (boxes and
    # cans are grasped square far more often than askew), half from uniformly random directions
    axes = cell.T[:3, :3]
    signs = rng.choice([-1.0, 1.0], size=k)
    pick = rng.integers(3, size=k)
    a = signs[:, None] * axes[:, pick].T + 0.2 * rng.normal(size=(k, 3))
    free = rng.random(k) < 0.5
    a[free] = rng.normal(size=(int(free.sum()), 3))
    a[:, 2] = -np.abs(a[:, 2])  # palm above or beside the object, never from under the table
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    R = random_palm_rotations(a, rng)
    square = ~free
    if square.any():  # finger direction along an object axis orthogonal to the approach
        other = (pick[square] + rng.integers(1, 3, size=int(square.sum()))) % 3
        z = axes[:, other].T * rng.choice([-1.0, 1.0], size=(int(square.sum()), 1))
        z = z - (z * a[square]).sum(1, keepdims=True) * a[square] + 0.1 * rng.normal(size=z.shape)
        z -= (z * a[square]).sum(1, keepdims=True) * a[square]
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        y = -a[square]
        R[square] = np.stack([np.cross(y, z), y, z], axis=-1)
    center_w = cell.to_world(cell.center[None])[0]
    verts_w = cell.to_world(cell.obj.vertices[:: max(1, len(cell.obj.vertices) // 2000)])
    reach = np.max((verts_w - center_w) @ (-a).T, axis=0)  # object extent towards each palm
    depth = PALM_FACE_Y - reach - rng.uniform(0.0, 0.02, size=k)
    along = rng.uniform(0.07, 0.12, size=k)
    local = np.stack([rng.uniform(-0.02, 0.02, size=k), depth, along], axis=1)
    pos = center_w[None] - np.einsum("kij,kj->ki", R, local)
    q = np.zeros((k, hand.nq))
    q[:, :6] = palm_pose_to_wrist_q(pos, R)
    names = hand.meta.joint_names
    col = {n: i for i, n in enumerate(names)}
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    for f in ("index", "middle", "ring"):
        q[:, col[f"{f}_finger_joint1"]] = rng.uniform(-0.15, 0.15, size=k)
    q[:, col["little_finger_joint1"]] = rng.uniform(0.0, 0.4, size=k)
    q[:, col["little_finger_joint2"]] = rng.uniform(-0.15, 0.15, size=k)
    q[:, col["thumb_joint1"]] = rng.uniform(0.3, 1.05, size=k)
    q[:, col["thumb_joint2"]] = rng.uniform(0.3, 1.2, size=k)
    q[:, col["thumb_joint4"]] = rng.uniform(-0.5, 0.5, size=k)
    # close each finger along a flexion synergy until its tip is nearest the surface
    flex = {f: [col[f"{f}_finger_joint{j}"] for j in ((2, 3, 4) if f != "little" else (3, 4, 5))]
            for f in ("index", "middle", "ring", "little")}
    flex["thumb"] = [col["thumb_joint5"]]
    gains = {f: np.array([1.4, 1.2, 0.9]) for f in ("index", "middle", "ring", "little")}
    gains["thumb"] = np.array([1.3])
    levels = np.linspace(0.0, 1.0, 11)
    Rt, t = cell.T[:3, :3], cell.T[:3, 3]
    # (first level at which the tip touches the surface: signed distance along the nearest
    # sample's normal below 2 mm; fingers that never touch keep their closest level)
    best_d = np.full((k, 5), np.inf)
    best_s = np.zeros((k, 5))
    touched = np.zeros((k, 5), bool)
    # Only fingers still open are looked up, and only within MAX_PROJECTION_M (farther reads as
    # inf): a finger never that close at any level fails the projection below either way, and
    # the nearest-sample queries were half of this sampler's time.
    for s in levels:
        if touched.all():
            break
        qs = q.copy()
        for f, joints in flex.items():
            qs[:, joints] = s * gains[f]
        tips, _ = hand.kinematics.forward(np.clip(qs, lo, hi))
        tips_o = ((tips - t) @ Rt).reshape(-1, 3)
        ask = ~touched.ravel()
        d = np.full(5 * k, np.inf)
        sd = np.full(5 * k, np.inf)
        d[ask], near = cell.tree.query(tips_o[ask], distance_upper_bound=MAX_PROJECTION_M)
        near = np.minimum(near, len(cell.pts) - 1)  # the misses' index is n; their d is inf
        sd[ask] = ((tips_o[ask] - cell.pts[near]) * cell.nrm[near]).sum(-1)
        d, sd = d.reshape(k, 5), sd.reshape(k, 5)
        touch_now = (sd < 0.002) & (d < 0.02) & ~touched
        closer = (d < best_d) & ~touched
        upd = touch_now | closer
        best_d = np.where(upd, d, best_d)
        best_s = np.where(upd, s, best_s)
        touched |= touch_now
    for fi, f in enumerate(("thumb", "index", "middle", "ring", "little")):
        q[:, flex[f]] = best_s[:, fi, None] * gains[f]
    q = np.clip(q, lo, hi)
    tips, Rtip = hand.kinematics.forward(q)
    tips_obj = ((tips - t) @ Rt).reshape(-1, 3)
    pad_obj = (Rtip[..., :, 2] @ Rt).reshape(-1, 3)
    # nearest surface sample the pad roughly faces (the IK turns it the rest of the way) and not buried
    # against an obstacle; a candidate without one for some finger is dropped below
    dd, nn = cell.tree.query(tips_obj, k=16)
    facing = np.einsum("mkd,md->mk", cell.nrm[nn], pad_obj) < FACING_COS
    free = cell.clear_of_obstacles[nn]
    good = facing & free
    first = np.argmax(good, axis=1)
    rows = np.arange(len(nn))
    idx = nn[rows, first].reshape(k, 5)
    d = np.where(good.any(axis=1), dd[rows, first], np.inf).reshape(k, 5)
    c = cell.pts[idx]
    ok = (d.max(1) < MAX_PROJECTION_M) & ~crowded(c, cell.nrm[idx])
    cell.stats["seed_projection"] += int((~ok).sum())
    return idx[ok], q[ok], a[ok]


PALM_PROBES = np.array([[0.0, -0.01, 0.05], [0.03, -0.01, 0.09], [-0.03, -0.01, 0.09], [0.0, -0.01, 0.0]])
"""Points on the palm (palm frame, m) that must start clear of obstacles."""
PALM_CLEARANCE_M = 0.01

FINGER_SPACING_M = 0.022
"""Distance between neighbouring finger bases of the Shadow Hand (knuckles at x = 33, 11, -11, -33 mm)."""


def _opposition_candidates(cell: PreparedCell, k: int, restarts: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact-first samples: a thumb contact, the index finger across the object from it
    (surface facing back at the thumb), the other fingers in a row beside the index finger;
    each with ``restarts`` hand poses whose palm looks across the squeeze axis with the finger
    row along the palm's knuckle line. Returns (indices (k r, 5), q (k r, nq), approach (k r, 3))."""
    hand, rng = cell.hand, cell.rng
    eligible = np.flatnonzero(cell.clear_of_obstacles)
    pts, nrm = cell.pts, cell.nrm
    pts_e, nrm_e = pts[eligible], nrm[eligible]
    idx_out, q_out, a_out = [], [], []
    # no sample clear of the obstacles (a board thinner than the contact clearance lying on a
    # table): nothing to sample, the cell simply finds no seed
    for _ in range(k if len(eligible) else 0):
        it = eligible[rng.integers(len(eligible))]
        nt = nrm[it]
        # across: samples facing the thumb (normals opposed) on the far side, near the thumb's line
        rel = pts_e - pts[it]
        depth = -(rel @ nt)
        lateral_sq = np.einsum("ij,ij->i", rel, rel) - depth * depth  # |rel|^2 = depth^2 + lateral^2
        opposed = (nrm_e @ nt < -0.7) & (depth > 0.01) & (depth < 0.10) & (lateral_sq < 0.02 ** 2)
        if not opposed.any():
            cell.stats["seed_projection"] += 1
            continue
        ii = eligible[rng.choice(np.flatnonzero(opposed))]
        u = rng.normal(size=3)
        u -= (u @ nt) * nt
        u /= np.linalg.norm(u)
        row = [ii]
        # fingers crowd together on small objects: space them by the object's span along u
        span = np.ptp(pts @ u)
        spacing = float(np.clip(span / 4.0, MIN_CONTACT_SPACING_M + 0.001, FINGER_SPACING_M))
        for j in (1, 2, 3):  # middle, ring, little beside the index finger along u
            target = pts[ii] + j * spacing * u
            _, near = cell.tree.query(target, k=8)
            ok = [m for m in near if cell.clear_of_obstacles[m] and nrm[m] @ nt < -0.3]
            if not ok:
                break
            row.append(ok[0])
        if len(row) < 4:
            cell.stats["seed_projection"] += 1
            continue
        idx = np.array([it, *row])
        c = cell.to_world(pts[idx])
        s_axis = cell.to_world(-nt[None], vec=True)[0]  # thumb pushes along -n_t
        u_w = cell.to_world(u[None], vec=True)[0]
        made = 0
        across = cross3(s_axis, u_w)
        centroid = c.mean(0)
        for _ in range(3 * restarts):
            if made == restarts:
                break
            a = across * rng.choice([-1.0, 1.0]) + 0.3 * rng.normal(size=3)
            a -= (a @ s_axis) * s_axis
            if a[2] > 0:
                a[2] = -a[2]
            a /= np.sqrt(a @ a)
            y = -a
            x = -u_w + 0.2 * rng.normal(size=3)  # index (+x on the palm) first, little last
            x -= (x @ y) * y
            x /= np.sqrt(x @ x)
            R = np.array([x, y, cross3(x, y)]).T
            origin = centroid - R @ PALM_GRASP_POINT
            palm_pts = origin + PALM_PROBES @ R.T
            if not clear_of_boxes(palm_pts, cell.ctx.boxes, PALM_CLEARANCE_M).all():
                cell.stats["palm_blocked"] += 1  # the palm would sit in an obstacle: skip the IK
                continue
            made += 1
            q = np.zeros(hand.nq)
            q[:6] = palm_pose_to_wrist_q(origin, R)
            lo, hi = hand.meta.lower_np[6:], hand.meta.upper_np[6:]
            q[6:] = lo + rng.uniform(0.3, 0.6, size=hand.nq - 6) * (hi - lo)
            idx_out.append(idx)
            q_out.append(q)
            a_out.append(a)
    if not idx_out:
        return np.zeros((0, 5), np.int64), np.zeros((0, hand.nq)), np.zeros((0, 3))
    return np.array(idx_out), np.array(q_out), np.array(a_out)


def distinct_approach(a: np.ndarray, chosen: list[np.ndarray], min_angle_deg: float) -> bool:
    return all(np.degrees(np.arccos(np.clip(a @ b, -1, 1))) >= min_angle_deg for b in chosen)


ROUNDS_PER_CALL = 4
"""Seed rounds certified in one batch: the IK costs about 2.1 ms per row at a round's 30-60
rows and 1.5 ms at four times that. The rounds are still judged one after another, so the seeds
are those of a round-by-round search; a batch only wastes the rounds after the last one needed."""


def find_seeds(cell: PreparedCell, n_seeds: int, max_rounds: int = 90, batch: int = 64,
               min_seed_angle_deg: float = 30.0, settle_rounds: int = 30) -> tuple[list, int]:
    """Up to ``n_seeds`` distinct certified seeds; returns (accepted tuples, candidates certified).

    Searches at most ``max_rounds`` rounds of ``batch`` candidates, and stops after
    ``settle_rounds`` once it has at least one seed (the walk then explores from it). Counts the
    rounds searched (``seed_rounds``) and the round of the first seed (``first_seed_round``) in
    ``cell.stats``.
    """
    seeds, approaches, tried = [], [], 0
    r = 0
    while r < max_rounds and not (seeds and r >= settle_rounds):
        rounds = []
        for rr in range(r, min(r + ROUNDS_PER_CALL, max_rounds)):
            if rr % 3 == 0:
                rounds.append((rr, *_seed_candidates(cell, batch)))
            else:  # contact-first sampling certifies more often; it gets two rounds in three
                rounds.append((rr, *_opposition_candidates(cell, batch // 8, restarts=8)))
        r += len(rounds)
        cell.stats["seed_rounds"] = r
        rounds = [x for x in rounds if len(x[1])]
        if not rounds:
            continue
        idx = np.concatenate([x[1] for x in rounds])
        q0 = np.concatenate([x[2] for x in rounds])
        a = np.concatenate([x[3] for x in rounds])
        which = np.concatenate([np.full(len(x[1]), x[0]) for x in rounds])
        tried += len(idx)
        accepted = cell.certify(idx, q0)
        rows = [int(np.flatnonzero((idx == acc[0]).all(1))[0]) for acc in accepted]
        for acc, j in sorted(zip(accepted, rows), key=lambda t: t[1]):
            rr = int(which[j])
            if seeds and rr >= settle_rounds:
                return seeds, tried
            if distinct_approach(a[j], approaches, min_seed_angle_deg):
                cell.stats["seeds_hand_first" if rr % 3 == 0 else "seeds_contact_first"] += 1
                if not seeds:
                    cell.stats["first_seed_round"] = rr
                seeds.append(acc)
                approaches.append(a[j])
                if len(seeds) == n_seeds:
                    return seeds, tried
    return seeds, tried
