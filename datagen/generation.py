"""Certified grasps for one (object, context, scale) cell: seeds, then a perturbation walk.

Seeds: when the stage hands the cell grasps of the same object at the same scale certified in
another context (the table cell, see :mod:`datagen.stage`), those that also pass in this context
are the seeds (the paper defines seeds per object, by hand, and reuses them in every context; a
grasp from the open side of a box on the table often survives a wall or a shelf). Only when none
survives, the seed library's grasps of other objects (``library``, see :mod:`datagen.seed_library`)
are turned and stretched onto this one; only when none of those certifies either does the
automatic search of :mod:`datagen.seed_search` run.

The perturbation walk (paper 4.3) picks a grasp from the pool, moves one or two of its contacts
to random surface samples within ``perturb_radius_m``, and re-certifies (wrench closure, IK
warm-started from the parent's joints, kinematic check in context); an accepted grasp joins the
dataset and the pool. It repeats until the target count or the attempt cap.

A walk from one seed stays near it: the paper profile's grasps covered a median 12 % of each
object's surface with thumbs (the foam brick's in one 4 x 2 cm patch), and the generator
trained on them completed nothing beyond 5 mm of a dataset thumb. So a fraction
(``datagen.symmetry_fraction``) of each step's candidates are pool grasps turned by one of the
axis rotations that map the object's bounding box onto itself or close to it (a box's 180-degree
turns exactly, its 90-degree turns stretched; :mod:`datagen.seed_library`), the hand carried
along. About half of these certify (the walk's own candidates: 4 %), on faces the walk had not
reached; the walk then perturbs around them.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from datagen.cell import PreparedCell
from datagen.grasp_batch import GraspBatch
from datagen.seed_library import SeedLibrary, library_seeds
from datagen.seed_search import find_seeds
from pregrasp.feasibility.kinematic_check import check_grasp
from pregrasp.feasibility.wrench_batched import wrench_closure_batched


def _code_version() -> str:
    """Hash of the source that decides what a cell contains (this generator, the contexts, the
    feasibility checks, the hand model), so shards made by other code are recomputed, not resumed."""
    import hashlib

    here = Path(__file__).resolve().parent
    core = here.parent / "pregrasp"
    files = [*(here / n for n in ("generation.py", "cell.py", "seed_search.py", "seed_library.py", "contexts.py")),
             *sorted((core / "feasibility").glob("*.py")),
             *sorted((core / "hand").glob("*.py"))]
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


GENERATOR_VERSION = _code_version()
"""Part of the datagen params hash (see :mod:`datagen.stage`)."""

def perturb(cell: PreparedCell, parents: np.ndarray, radius: float, max_fingers: int = 2) -> np.ndarray:
    """New contact index sets (K, 5): one to ``max_fingers`` randomly chosen fingers each move to
    a random surface sample within ``radius`` of their contact (moving all five at once mostly
    breaks the grasp; many small steps still travel far)."""
    out = parents.copy()
    for k in range(parents.shape[0]):
        moved = cell.rng.choice(5, size=cell.rng.integers(1, max_fingers + 1), replace=False)
        for f in moved:
            near = [i for i in cell.tree.query_ball_point(cell.pts[parents[k, f]], radius)
                    if cell.clear_of_obstacles[i]]
            if near:
                out[k, f] = near[cell.rng.integers(len(near))]
    return out


WALK_BATCH_MIN, WALK_BATCH_MAX = 32, 128
"""Candidates certified together per walk step (measured IK cost per row: 2.1 ms at 32, 1.4 ms
at 128 and 1.5 ms at 512; a bigger step also draws its parents from an older pool)."""

TRANSFER_MAX = 64
"""Grasps of the source cell tried as seeds of another context (evenly spread over its dataset)."""


def transferred_seeds(cell: PreparedCell, source, n_max: int = TRANSFER_MAX) -> tuple[list, int]:
    """(accepted tuples, candidates tried): grasps of ``source`` (object-frame ``contacts``
    (n, 5, 3), ``hand_q`` (n, nq) and ``object_pose`` (4, 4) or (n, 4, 4) of the same object and scale in
    another context) re-certified in ``cell``: contacts snapped to this cell's surface samples,
    the hand carried rigidly from the source pose to this cell's object pose as the IK start."""
    from pregrasp.feasibility.hand_ik import move_wrist

    n = len(source.contacts)
    if n == 0:
        return [], 0
    pick = np.unique(np.linspace(0, n - 1, min(n, n_max)).round().astype(int))
    _, idx = cell.tree.query(source.contacts[pick].reshape(-1, 3))
    idx = idx.reshape(len(pick), 5)
    clear = cell.clear_of_obstacles[idx].all(1)
    cell.stats["transfer_occluded"] += int((~clear).sum())
    if not clear.any():
        return [], len(pick)
    poses = np.broadcast_to(np.asarray(source.object_pose, float), (n, 4, 4))  # one per batch or per grasp
    q0 = np.stack([move_wrist(source.hand_q[k], cell.T @ np.linalg.inv(poses[k])) for k in pick[clear]])
    idx = idx[clear]
    # the carried configuration itself first: a grasp the move leaves valid is kept as it is (a
    # fresh IK solve from it would pull the pads onto the exact normals and can press them in)
    c, nrm = cell.pts[idx], cell.nrm[idx]
    w = wrench_closure_batched(c, nrm, cell.wcfg)
    p, R = cell.hand.kinematics.forward(q0)
    err = np.linalg.norm(cell.to_world(c.reshape(-1, 3)).reshape(-1, 5, 3) - p, axis=-1)
    inward = -cell.to_world(nrm.reshape(-1, 3), vec=True).reshape(-1, 5, 3)
    ang = np.degrees(np.arccos(np.clip((R[..., :, 2] * inward).sum(-1), -1.0, 1.0)))
    direct = {j: (idx[j], q0[j], float(w.residual[j]), float(w.margin[j]), float(err[j].max()))
              for j in range(len(idx))
              if w.feasible[j] and check_grasp(cell.hand, q0[j], err[j], ang[j], cell.scene, cell.ikcfg) is None}
    rest = np.array([j for j in range(len(idx)) if j not in direct], dtype=int)
    solved = cell.certify(idx[rest], q0[rest]) if len(rest) else []
    out, seen = [], set()
    position = {tuple(ix): j for j, ix in reversed(list(enumerate(idx)))}  # candidate order
    for acc in sorted([*direct.values(), *solved], key=lambda a: position[tuple(a[0])]):
        if tuple(acc[0]) not in seen:
            seen.add(tuple(acc[0]))
            out.append(acc)
    return out, len(pick)


def generate_cell(object_id: str, context_id: str, scale, n_target: int, max_attempts: int, seed: int,
                  params: dict, manifests_root: str | None = None, seed_grasps=None,
                  library: SeedLibrary | None = None) -> GraspBatch:
    """Certified grasps of one cell (see the module docstring). ``seed_grasps``: grasps of the
    same object and scale from another context (anything with ``contacts``, ``hand_q`` and
    ``object_pose`` arrays, e.g. a loaded shard), tried as seeds first; ``library``: grasps of
    other objects, mapped onto this one when those give no seed."""
    t0 = time.perf_counter()
    dg = params.get("datagen", {})
    cell = PreparedCell(object_id, context_id, scale, seed, params, manifests_root)
    t1 = time.perf_counter()
    seeds, seed_candidates = transferred_seeds(cell, seed_grasps) if seed_grasps is not None else ([], 0)
    cell.stats["transferred"] = len(seeds)
    seeds = seeds[:n_target]
    if not seeds and library is not None and len(library):
        n_lib = int((dg.get("seed_library") or {}).get("seeds", 3))
        seeds, tried = library_seeds(cell, library, n_lib)
        seed_candidates += tried
    if not seeds:
        found, tried = find_seeds(cell, int(dg.get("n_seeds", 3)), max_rounds=int(dg.get("seed_rounds", 90)))
        seeds, seed_candidates = found, seed_candidates + tried
    t2 = time.perf_counter()
    attempts = 0  # the walk's budget; seed candidates are counted apart
    pool = list(seeds)
    accepted = list(seeds)
    seen = {tuple(s[0]) for s in seeds}
    radius = float(dg.get("perturb_radius_m", 0.015))
    turned = float(dg.get("symmetry_fraction", 0.0))
    while pool and len(accepted) < n_target and attempts < max_attempts:
        # as many candidates as the acceptance so far says the rest of the target needs, within
        # [WALK_BATCH_MIN, WALK_BATCH_MAX]: the IK costs less per row in bigger batches
        rate = (len(accepted) - len(seeds) + 1) / (attempts + 10)
        batch = int(np.clip(1.2 * (n_target - len(accepted)) / rate, WALK_BATCH_MIN, WALK_BATCH_MAX))
        pick = cell.rng.integers(len(pool), size=batch)
        parents = np.stack([pool[i][0] for i in pick])
        q0 = np.stack([pool[i][1] for i in pick])
        cand = perturb(cell, parents, radius)
        n_turn = int(round(turned * batch))
        if n_turn:
            # the first n_turn parents are turned instead of perturbed (their IK starts come along)
            t_idx, t_q, _ = SeedLibrary.of_cell(cell, parents[:n_turn], q0[:n_turn]).candidates(
                cell, n_turn, moved_only=True)
            cell.stats["turned"] += len(t_idx)
            cand = np.concatenate([t_idx, cand[n_turn:]])
            q0 = np.concatenate([t_q, q0[n_turn:]])
        attempts += len(cand)
        fresh = np.array([tuple(c) not in seen for c in cand])
        cell.stats["duplicate"] += int((~fresh).sum())
        if not fresh.any():
            continue
        for acc in cell.certify(cand[fresh], q0[fresh], walk=True):
            key = tuple(acc[0])
            if key in seen or len(accepted) >= n_target:
                continue
            seen.add(key)
            pool.append(acc)
            accepted.append(acc)
    t3 = time.perf_counter()
    n = len(accepted)
    idx = np.array([a[0] for a in accepted], dtype=np.int64).reshape(n, 5)
    boxes = cell.ctx.boxes
    return GraspBatch(
        object_id=object_id, context_id=context_id, scale=np.asarray(cell.obj.scale, float),
        object_pose=cell.T.copy(),
        env_box_poses=np.stack([b.pose for b in boxes]) if boxes else np.zeros((0, 4, 4)),
        env_box_half_extents=np.stack([b.half_extents_m for b in boxes]) if boxes else np.zeros((0, 3)),
        contacts=cell.pts[idx].reshape(n, 5, 3), normals=cell.nrm[idx].reshape(n, 5, 3),
        hand_q=np.array([a[1] for a in accepted]).reshape(n, cell.hand.nq),
        wrench_residual=np.array([a[2] for a in accepted]), margin=np.array([a[3] for a in accepted]),
        tip_error_m=np.array([a[4] for a in accepted]),
        attempted=attempts + seed_candidates, accepted=n, seeds_found=len(seeds),
        stats={**dict(sorted(cell.stats.items())), "seed_candidates": seed_candidates, "walk_attempts": attempts},
        timings_s={"setup": t1 - t0, "seeds": t2 - t1, "walk": t3 - t2, "total": t3 - t0},
    )
