"""One more placement at the state a path reaches (``plan.final_placement``; our addition, off by
default, so the paper's planner is the default).

Why: the path's last node is chosen by its score at the scene's start, before the object has
moved, and the grasp is completed from that node's contacts. Measured on the ladder board
(`ladder_slab_edge`, the pose-labelled score, drag noise 0.08): paths slid the board 5.5 and 7.4
cm over the table edge, where the index contact the score ranks highest completes 20 of 20, while
the path's final thumb contact, on a triangle picked at the start, completes none.

The placement is the paper's relocation rule (4.2) applied to one more stage, with the object at
rest where the path left it:

- a finger in contact at the end may stay where it is, or lift off (only when the object rests
  on its environment alone: :func:`rests_unheld`);
- a finger detached at the end may be placed anywhere on the exposed surface;
- at least one finger is on afterwards, and the placement differs from the path's own contacts.

The score ranks the candidates (:data:`plan.pose_probe.TOP_SCORED_POOL` random placements per
candidate mode, in context at the final pose), the ``k`` best at least 1 cm apart are completed
with selection seeds of their own, and the best of those (if any completes) is completed again
with the path's seed: that fresh draw is the path's r_suc, as with ``plan.verify_rollouts``. The
placement stage is not simulated: a pad put on a resting object adds no push the static
completion check would not also see, and lifting a finger is allowed only when nothing else
holds the object up.
"""

from __future__ import annotations

import numpy as np

SUPPORT_TOLERANCE_M = 0.002
"""Object surface samples this close to a box (or inside it) are where the environment holds it."""
SUPPORT_MARGIN_M = 0.005
"""The centre of mass must lie this far inside the support points' hull (horizontal projection)."""
PLACEMENT_SEED_OFFSET = 7_919
"""Selection draws of the j-th candidate use ``seed + this x (j + 1)``; the report's draw uses ``seed``."""


def rests_unheld(scene, pose: np.ndarray) -> bool:
    """Whether the object at ``pose`` (4, 4) stands on the scene's boxes without a finger: gravity
    along world -z, and its centre of mass projects at least :data:`SUPPORT_MARGIN_M` inside the
    convex hull (xy) of the surface samples within :data:`SUPPORT_TOLERANCE_M` of a box that lie
    below the centre of mass. Quasi-static and conservative: an object leaning on a wall counts as
    held."""
    from scipy.spatial import ConvexHull, QhullError

    from pregrasp.geometry.environment_distance import box_distance

    obj = scene.obj
    pts = obj.points @ pose[:3, :3].T + pose[:3, 3]
    com = pose[:3, :3] @ np.asarray(obj.center_of_mass, float) + pose[:3, 3]
    touch = pts[(box_distance(pts, scene.box_poses, scene.box_half_extents) <= SUPPORT_TOLERANCE_M)
                & (pts[:, 2] < com[2])]
    if len(touch) < 3:
        return False
    xy = touch[:, :2]
    try:
        hull = ConvexHull(xy)
    except QhullError:  # the support points are on a line: a knife edge holds nothing up
        return False
    # hull.equations: (n, 3) rows [a, b, c] with a x + b y + c <= 0 inside, (a, b) unit
    inside = hull.equations[:, :2] @ com[:2] + hull.equations[:, 2]
    return bool(np.all(inside <= -SUPPORT_MARGIN_M))


def placement_candidates(scene, sf, cell, pose: np.ndarray, contacts: np.ndarray, active: np.ndarray, k: int,
                         reach_m: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(conditions (k', 2, 3) object frame, invalid token for an absent finger; their active
    fingers (k', 2) bool), best score first: the placements the rule (module docstring) allows
    from the final ``contacts`` (2, 3) and ``active`` (2,) at ``pose``, :func:`spaced_top` of the
    score's ranking over random exposed placements."""
    from plan.pose_probe import TOP_SCORED_POOL, condition_scores, exposed_contacts
    from plan.state_labels import spaced_top
    from train.cvae import INVALID_TOKEN

    active = np.asarray(active, bool)
    may_lift = rests_unheld(scene, pose)
    pools = []
    # each finger: kept (attached, stays), lifted (attached, lifts off), placed (detached, new) or off
    for keep in ((True, True), (True, False), (False, True), (False, False)):
        keep = np.array(keep)
        if (keep & ~active).any() or ((active & ~keep).any() and not may_lift):
            continue
        free = ~active  # detached at the end: these may be placed
        for place in ((True, True), (True, False), (False, True), (False, False)):
            place = np.array(place) & free
            on = keep | place
            if not on.any() or (not place.any() and (keep == active).all()):
                continue  # nothing on, or the path's own contacts
            if not place.any():  # a finger lifts off, the rest stay: one candidate
                c = np.where(keep[:, None], contacts, INVALID_TOKEN)[None]
            else:
                mode = "both" if place.all() else ("thumb" if place[0] else "index")
                c = exposed_contacts(cell.pts, cell.nrm, pose, scene.boxes, TOP_SCORED_POOL * max(k, 1), reach_m,
                                     rng, mode)
                c[:, keep] = contacts[keep]
                c[:, ~on] = INVALID_TOKEN
            pools.append((c, np.broadcast_to(on, (len(c), 2))))
    if not pools:
        return np.zeros((0, 2, 3)), np.zeros((0, 2), bool)
    conds = np.concatenate([c for c, _ in pools])
    on = np.concatenate([a for _, a in pools])
    top = spaced_top(condition_scores(scene, sf, conds, pose), conds, k)
    return conds[top], on[top]


__all__ = ["placement_candidates", "rests_unheld"]
