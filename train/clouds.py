"""Model inputs built from an object and its context: point clouds in the object frame, with the
environment-distance channel and occluded points removed (paper Eq. 1).

Cloud layout (N, 4): xyz metres (object frame), then the distance from the point to the nearest
environment box divided by ``d_max`` and clipped to [0, 1] (1: at least ``d_max`` away, or no
environment at all, the paper's S = empty set).
"""

from __future__ import annotations

import numpy as np

from pregrasp.geometry.environment_distance import OCCLUSION_M, box_distance, visible_mask

D_MAX_M = 0.1
"""Distances beyond this carry no information for a fingertip and are clipped."""


def object_cloud(points: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` rows of ``points`` (P, C) chosen by a seeded permutation (with replacement when P < n)."""
    rng = np.random.default_rng(seed)
    pts = np.asarray(points, np.float64)
    idx = rng.permutation(len(pts))[:n] if len(pts) >= n else rng.integers(len(pts), size=n)
    return pts[idx]


def context_cloud(points_obj: np.ndarray, object_pose: np.ndarray | None, box_poses: np.ndarray | None,
                  box_half_extents: np.ndarray | None, n: int, seed: int, *, remove_occluded: bool = True,
                  occlusion_m: float = OCCLUSION_M) -> np.ndarray:
    """Cloud (n, 4) of an object in a context: surface points (P, 3) object frame, the object's
    pose (4, 4) object -> world and the boxes ((K, 4, 4), (K, 3)); ``object_pose=None`` or no boxes
    means no environment. Occluded points are removed, then the rest resampled to ``n``."""
    pts = np.asarray(points_obj, np.float64)
    if object_pose is None or box_poses is None or len(box_poses) == 0:
        d = np.full(len(pts), np.inf)
    else:
        T = np.asarray(object_pose, float)
        d = box_distance(pts @ T[:3, :3].T + T[:3, 3], box_poses, box_half_extents)
    if remove_occluded:
        keep = visible_mask(d, occlusion_m)
        if keep.sum() >= 8:  # an object buried everywhere keeps its points rather than none
            pts, d = pts[keep], d[keep]
    chan = np.clip(d / D_MAX_M, 0.0, 1.0)
    cloud = np.concatenate([pts, chan[:, None]], axis=1)
    return object_cloud(cloud, n, seed)
