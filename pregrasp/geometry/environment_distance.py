"""Per-point distance from an object's points to its environment boxes (the paper's "SDF"
channel), and the occlusion rule that removes points a fingertip cannot reach (paper Eq. 1).

The public implementation measures, for each object point, the distance to the environment
meshes; our environments are boxes, so the distance is exact and closed-form (one vectorised
pass over the boxes is faster than any mesh query, and needs no library).
"""

from __future__ import annotations

import numpy as np

OCCLUSION_M = 0.008
"""A point closer than this to an obstacle cannot take a fingertip pad (the datagen contact
clearance): it counts as occluded."""


def box_arrays(boxes) -> tuple[np.ndarray, np.ndarray]:
    """(poses (K, 4, 4), half extents (K, 3)) of boxes with ``pose`` and ``half_extents_m`` (a
    list of :class:`~pregrasp.hand.hand_geometry.Box`), the form the functions here take; empty
    arrays for none."""
    if not boxes:
        return np.zeros((0, 4, 4)), np.zeros((0, 3))
    return np.stack([b.pose for b in boxes]), np.stack([b.half_extents_m for b in boxes])


def box_distance(points_w: np.ndarray, box_poses: np.ndarray, box_half_extents: np.ndarray) -> np.ndarray:
    """Signed distance (N,) metres from world points (N, 3) to the nearest of K boxes.

    ``box_poses`` (K, 4, 4) world <- box, ``box_half_extents`` (K, 3); boxes whose half extents
    are all zero are padding and ignored. Negative inside a box. With no boxes: +inf.

    All boxes in one pass: a loop over the boxes cost its array calls once per box, most of the
    time for a single point (a placed fingertip, every rollout stage: about 270 us against 36 us
    for five boxes) and still more than this for a 512-point cloud (670 us against 410 us). The
    values are the loop's to the bit (checked on 900 random cases, rotated boxes and padding
    included).
    """
    points_w = np.asarray(points_w, float)
    h = np.asarray(box_half_extents, float)
    T = np.asarray(box_poses, float)
    keep = (h > 0).any(1) if len(h) else np.zeros(0, bool)
    if not keep.any():
        return np.full(len(points_w), np.inf)
    if not keep.all():
        T, h = T[keep], h[keep]
    local = (points_w[None] - T[:, None, :3, 3]) @ T[:, :3, :3]  # (K, N, 3) in each box's frame
    q = np.abs(local) - h[:, None]
    m = np.maximum(q, 0.0)
    # np.linalg.norm(m, axis=-1) is this sum's square root (the same values, fewer calls)
    return (np.sqrt((m * m).sum(-1)) + np.minimum(q.max(-1), 0.0)).min(0)


def point_box_distance(point_w, box_poses: np.ndarray, box_half_extents: np.ndarray) -> float:
    """:func:`box_distance` of one world point (3,), as a float."""
    return float(box_distance(np.asarray(point_w, float)[None], box_poses, box_half_extents)[0])


def visible_mask(distance: np.ndarray, occlusion_m: float = OCCLUSION_M) -> np.ndarray:
    """(N,) True where a point is not occluded (farther than ``occlusion_m`` from every box)."""
    return np.asarray(distance) > occlusion_m


def ray_clearance(points_w: np.ndarray, dirs_w: np.ndarray, box_poses: np.ndarray, box_half_extents: np.ndarray,
                  t_max: float) -> np.ndarray:
    """Free length (N,) metres along unit rays from world points (N, 3) in directions (N, 3) before
    they enter a box, capped at ``t_max`` (slab test per box; a ray starting inside a box: 0)."""
    p = np.asarray(points_w, float)
    d = np.asarray(dirs_w, float)
    best = np.full(len(p), float(t_max))
    for T, h in zip(np.asarray(box_poses, float), np.asarray(box_half_extents, float)):
        if not np.any(h > 0):
            continue
        lp = (p - T[:3, 3]) @ T[:3, :3]
        ld = d @ T[:3, :3]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / ld
            t1, t2 = (-h - lp) * inv, (h - lp) * inv
        t1 = np.where(np.isnan(t1), -np.inf, t1)
        t2 = np.where(np.isnan(t2), np.inf, t2)
        t_near = np.minimum(t1, t2).max(axis=1)
        t_far = np.maximum(t1, t2).min(axis=1)
        hit = (t_far >= np.maximum(t_near, 0.0))
        t_enter = np.where(t_near > 0, t_near, 0.0)
        best = np.where(hit, np.minimum(best, t_enter), best)
    return best
