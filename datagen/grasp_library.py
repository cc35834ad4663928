"""Known feasible grasps as IK warm starts for grasps proposed elsewhere.

A hand pose that certified one grasp is a far better IK start for a similar grasp than any
analytic palm placement: random and opposition starts re-certify only 5-80% of the dataset's own
grasps (object-dependent), because the palm has to thread between the object and the
obstacles. The library keeps, per grasp, its contacts centred on their centroid (object frame),
the palm pose in the object frame and the finger joints; a query finds the grasps whose centred
contacts are nearest (over the contacting fingers) and moves their palm so that their contact
centroid lands on the query's.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pregrasp.feasibility.hand_ik import palm_pose_to_wrist_q


def _first_k(d: np.ndarray, k: int) -> np.ndarray:
    """``np.argsort(d, kind="stable")[:k]`` without sorting all of ``d``: the rows at most the k-th
    smallest value, sorted stably (they are in index order, so ties keep it)."""
    if k >= len(d):
        return np.argsort(d, kind="stable")[:k]
    cand = np.flatnonzero(d <= np.partition(d, k - 1)[k - 1])
    if len(cand) < k:  # NaNs among the k smallest: sorting all puts them last, as it should
        return np.argsort(d, kind="stable")[:k]
    return cand[np.argsort(d[cand], kind="stable")[:k]]


class GraspLibrary:
    """Warm starts from certified grasps. ``contacts`` (n, 5, 3) object frame, ``hand_q`` (n, nq),
    ``object_pose`` (n, 4, 4) object -> world; ``object_id`` (n,) optional, for same-object
    preference."""

    def __init__(self, contacts: np.ndarray, hand_q: np.ndarray, object_pose: np.ndarray,
                 object_id: np.ndarray | None = None):
        contacts = np.asarray(contacts, float)
        self.centroid = contacts.mean(1)  # (n, 3)
        self.centred = contacts - self.centroid[:, None]
        hand_q = np.asarray(hand_q, float)
        Rw = Rotation.from_euler("XYZ", hand_q[:, 3:6]).as_matrix()  # palm -> world
        Rinv = np.swapaxes(np.asarray(object_pose)[:, :3, :3], 1, 2)
        self.palm_R = Rinv @ Rw  # palm -> object
        self.palm_p = np.einsum("nij,nj->ni", Rinv, hand_q[:, :3] - np.asarray(object_pose)[:, :3, 3])
        self.fingers = hand_q[:, 6:]
        self.object_id = None if object_id is None else np.asarray(object_id, str)
        self._by_mask: dict = {}  # see _relative

    def _relative(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(centroids (n, 1, 3), centred contacts relative to them (n, A, 3)) of the library over
        the contacting fingers ``a`` (5,) bool: the same arrays every query with that mask
        computes, kept per mask (of 32 at most). With the full sort they were most of a query's
        23 ms on the 50,304 grasps of the paper profile's dataset; now 10 ms, the same values."""
        key = a.tobytes()
        hit = self._by_mask.get(key)
        if hit is None:
            sub = self.centred[:, a]
            lib_cen = sub.mean(1, keepdims=True)  # the library's centroid over the same fingers
            hit = self._by_mask[key] = (lib_cen, sub - lib_cen)
        return hit
    def __len__(self) -> int:
        return len(self.fingers)

    def warm_starts(self, contacts_obj: np.ndarray, active: np.ndarray, object_pose: np.ndarray, k: int,
                    object_id: str | None = None) -> np.ndarray:
        """Up to ``k`` configurations (k', nq) for one proposed grasp (contacts (5, 3) object frame,
        ``active`` (5,) bool) in a cell whose object sits at ``object_pose`` (4, 4)."""
        if len(self) == 0 or k <= 0:
            return np.zeros((0, 6 + self.fingers.shape[1] if len(self) else 0))
        a = np.asarray(active, bool)
        c = np.asarray(contacts_obj, float)
        cen = c[a].mean(0)
        lib_cen, lib_rel = self._relative(a)
        d = np.linalg.norm(lib_rel - (c[a] - cen), axis=-1).mean(1)
        if self.object_id is not None and object_id is not None:
            d = d + np.where(self.object_id == object_id, 0.0, 0.01)  # same object first
        pick = _first_k(d, k)
        shift = cen - (self.centroid[pick] + lib_cen[pick, 0])  # object frame
        R = object_pose[:3, :3] @ self.palm_R[pick]
        p = (self.palm_p[pick] + shift) @ object_pose[:3, :3].T + object_pose[:3, 3]
        return np.concatenate([palm_pose_to_wrist_q(p, R), self.fingers[pick]], axis=1)
