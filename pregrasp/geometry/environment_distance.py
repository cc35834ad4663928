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


def box_distance(points_w: np.ndarray, box_poses: np.ndarray, box_half_extents: np.ndarray) -> np.ndarray:
    """Signed distance (N,) metres from world points (N, 3) to the nearest of K boxes.

    ``box_poses`` (K, 4, 4) world <- box, ``box_half_extents`` (K, 3); boxes whose half extents
    are all zero are padding and ignored. Negative inside a box. With no boxes: +inf.
    """
    points_w = np.asarray(points_w, float)
    best = np.full(len(points_w), np.inf)
    for T, h in zip(np.asarray(box_poses, float), np.asarray(box_half_extents, float)):
        if not np.any(h > 0):
            continue
        local = (points_w - T[:3, 3]) @ T[:3, :3]
        q = np.abs(local) - h
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        best = np.minimum(best, outside + inside)
    return best


def visible_mask(distance: np.ndarray, occlusion_m: float = OCCLUSION_M) -> np.ndarray:
    """(N,) True where a point is not occluded (farther than ``occlusion_m`` from every box)."""
    return np.asarray(distance) > occlusion_m
