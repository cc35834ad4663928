"""What each animation frame asks of the hand: contact points, pad directions, contacting fingers.

Frames are physics steps of the planned trajectory, every ``stride`` steps plus the keyframes
(paper 4.4: the first step of each contact stage and the last step). On a simulated frame the
thumb and index pads go where the fingertip spheres touch the object: the sphere centre is
projected onto the nearest surface sample of the object at that frame's pose (a sphere that has
drifted off the surface, the planner's lost-contact rule, makes that finger non-contacting).
The last frame holds the completed five-finger grasp at the final object pose instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

LOST_GAP_FRACTION = 0.5
"""As in the planner: a sphere whose surface is farther than this fraction of its radius from
the object is not touching it."""


@dataclass
class FrameTargets:
    """F animation frames; world frame, metres."""

    steps: np.ndarray  # (F,) physics step of each frame
    object_pose: np.ndarray  # (F, 4, 4) object -> world
    targets: np.ndarray  # (F, 5, 3) contact points (zeros where not contacting)
    inward: np.ndarray  # (F, 5, 3) inward surface normals (zeros where not contacting)
    contacting: np.ndarray  # (F, 5) bool
    keyframe: np.ndarray  # (F,) bool

    def __len__(self) -> int:
        return len(self.steps)


def frame_steps(n_steps: int, stage_starts: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(steps (F,), keyframe (F,)) for a trajectory of ``n_steps`` physics steps."""
    keys = sorted({int(s) for s in stage_starts} | {n_steps - 1})
    steps = np.array(sorted(set(range(0, n_steps, max(1, int(stride)))) | set(keys)))
    return steps, np.isin(steps, keys)


class SurfaceProjector:
    """Nearest surface samples of an object (object frame points (N, 3), outward normals (N, 3))."""

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        self.points, self.normals, self.tree = points, normals, cKDTree(points)

    def project(self, p_world: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points (..., 3) -> (surface points (..., 3) world, outward normals (..., 3) world,
        distances (...) from the point to its surface sample)."""
        local = (np.asarray(p_world) - T[:3, 3]) @ T[:3, :3]
        d, j = self.tree.query(local.reshape(-1, 3))
        s = self.points[j] @ T[:3, :3].T + T[:3, 3]
        n = self.normals[j] @ T[:3, :3].T
        shp = np.shape(p_world)
        return s.reshape(shp), n.reshape(shp), d.reshape(shp[:-1])


def frame_targets(record: dict, stage_starts: np.ndarray, projector: SurfaceProjector, tip_radius_m: float,
                  grasp_obj: np.ndarray, grasp_contacting: np.ndarray, stride: int) -> FrameTargets:
    """Targets of every animation frame of a recorded rollout.

    ``record``: the planner's per-step arrays (``object_pose`` (T, 4, 4), ``tips`` (T, 2, 3),
    ``active`` (T, 2)); ``grasp_obj`` (5, 3) the completed grasp in the object frame and
    ``grasp_contacting`` (5,) its contacting fingers (the last frame's targets).
    """
    T_all = np.asarray(record["object_pose"])
    steps, key = frame_steps(len(T_all), stage_starts, stride)
    F = len(steps)
    tg, inn = np.zeros((F, 5, 3)), np.zeros((F, 5, 3))
    con = np.zeros((F, 5), bool)
    for i, t in enumerate(steps):
        T = T_all[t]
        if i == F - 1:
            c = np.asarray(grasp_contacting, bool)
            pw = np.asarray(grasp_obj) @ T[:3, :3].T + T[:3, 3]
            s, n, _ = projector.project(pw, T)
            con[i] = c
        else:
            s, n, d = projector.project(record["tips"][t], T)
            touching = np.asarray(record["active"][t], bool) & (d - tip_radius_m <= LOST_GAP_FRACTION * tip_radius_m)
            s, n = np.vstack([s, np.zeros((3, 3))]), np.vstack([n, np.zeros((3, 3))])
            con[i, :2] = touching
        tg[i] = np.where(con[i, :, None], s, 0.0)
        inn[i] = np.where(con[i, :, None], -n, 0.0)
    return FrameTargets(steps=steps, object_pose=T_all[steps], targets=tg, inward=inn, contacting=con, keyframe=key)


__all__ = ["FrameTargets", "SurfaceProjector", "frame_steps", "frame_targets"]
