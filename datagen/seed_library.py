"""Seeds mapped from certified grasps of other objects (the seed library).

The automatic seed search (:mod:`datagen.seed_search`) certifies one candidate in a few
thousand on many objects, and most cells of the paper profile found no seed at all (335 of 500,
including every cell of the banana, the marker and the Rubik's cube). A certified grasp of a
similar-sized object is a far better start: its finger joints and palm placement already thread
a real five-finger grasp. The library holds certified grasps of a few objects the search does
well on (``params.yaml: datagen.seed_library``, computed first by the stage), and maps them onto
the cell's object:

- a rotation G of the 24 that map the axes onto signed axes (boxes and cans are grasped square;
  a grasp across x of one object is a grasp across y of another);
- a per-axis stretch S that takes the source's bounding box, turned by G, onto the target's;
- each contact moves to ``c_t + S G (x - c_s)`` (bounding-box centres c) and snaps to the
  nearest surface sample clear of obstacles whose normal agrees with the turned source normal;
- the palm keeps its pose relative to the contact centroid, turned by G (its offset is not
  stretched: the hand does not grow with the object); fingers keep their joints, as the IK start.

(source grasp, G) pairs are drawn with weight ``exp(-sum |log S| / STRETCH_SCALE)``: pairs that
barely stretch map onto near-feasible grasps. Candidates whose palm would start inside an
obstacle are dropped before the IK. Accepted seeds must differ in palm approach by
``min_seed_angle_deg`` (as the search's do), so the walk starts from several grasp families.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial.transform import Rotation

from datagen.cell import PreparedCell, clear_of_boxes, crowded
from datagen.seed_search import PALM_CLEARANCE_M, PALM_PROBES, distinct_approach
from pregrasp.feasibility.hand_ik import palm_pose_to_wrist_q


def axis_rotations() -> np.ndarray:
    """The 24 proper rotations (24, 3, 3) that permute the axes with signs (the cube's group)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            G = np.zeros((3, 3))
            G[np.arange(3), perm] = signs
            if np.linalg.det(G) > 0:
                out.append(G)
    return np.array(out)


AXIS_ROTATIONS = axis_rotations()


def bounding_box(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre (3,), extent (3,)) of the axis-aligned bounding box of ``vertices`` (n, 3)."""
    lo, hi = vertices.min(0), vertices.max(0)
    return (lo + hi) / 2, hi - lo


STRETCH_SCALE = 0.15
"""Sampling temperature of the summed absolute log stretch (0.15: a pair stretching one axis by
16 % is drawn a third as often as an exact fit)."""
MAX_STRETCH = 1.6
"""Pairs stretching any axis by more than this factor (or shrinking it below its inverse) are never drawn."""
NORMAL_AGREEMENT = 0.3
"""A snapped contact's outward normal and the turned source normal: cosine at least this."""
SNAP_NEIGHBOURS = 16


class SeedLibrary:
    """Certified grasps of other objects. ``contacts``/``normals`` (n, 5, 3) source object frame,
    ``hand_q`` (n, nq), ``object_pose`` (n, 4, 4) source object -> world, ``box_centre`` and
    ``box_extent`` (n, 3): the source object's bounding box in its frame (m)."""

    def __init__(self, contacts, normals, hand_q, object_pose, box_centre, box_extent):
        self.contacts = np.asarray(contacts, float)
        self.normals = np.asarray(normals, float)
        self.hand_q = np.asarray(hand_q, float)
        T = np.asarray(object_pose, float)
        self.box_centre = np.asarray(box_centre, float)
        self.box_extent = np.asarray(box_extent, float)
        Rw = Rotation.from_euler("XYZ", self.hand_q[:, 3:6]).as_matrix()  # palm -> world
        Rinv = np.swapaxes(T[:, :3, :3], 1, 2)
        self.palm_R = Rinv @ Rw  # palm -> source object
        palm_p = np.einsum("nij,nj->ni", Rinv, self.hand_q[:, :3] - T[:, :3, 3])
        self.palm_offset = palm_p - self.contacts.mean(1)  # palm origin from the contact centroid

    def __len__(self) -> int:
        return len(self.contacts)

    def pair_weights(self, extent: np.ndarray, G: np.ndarray, moved_only: bool = False) -> np.ndarray:
        """(n, 24) sampling weights of (grasp, rotation) pairs onto a target box of ``extent`` (3,);
        ``moved_only``: the identity never drawn (a grasp mapped onto its own object)."""
        turned = np.abs(np.einsum("gij,nj->ngi", G, self.box_extent))  # (n, 24, 3)
        log_s = np.log(np.maximum(extent, 1e-6) / np.maximum(turned, 1e-6))
        w = np.exp(-np.abs(log_s).sum(-1) / STRETCH_SCALE)
        w[(np.abs(log_s) > np.log(MAX_STRETCH)).any(-1)] = 0.0
        if moved_only:
            w[:, np.all(np.abs(G - np.eye(3)) < 1e-9, axis=(1, 2))] = 0.0
        return w

    @classmethod
    def of_cell(cls, cell: PreparedCell, idx: np.ndarray, q: np.ndarray) -> "SeedLibrary":
        """The cell's own grasps (contact indices (n, 5), configurations (n, nq)) as a library."""
        n = len(idx)
        centre, extent = bounding_box(cell.obj.vertices)
        return cls(cell.pts[idx], cell.nrm[idx], q, np.broadcast_to(cell.T, (n, 4, 4)),
                   np.tile(centre, (n, 1)), np.tile(extent, (n, 1)))

    def candidates(self, cell: PreparedCell, k: int, moved_only: bool = False
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``k`` mapped candidates for ``cell``: (contact indices (k', 5), IK starts (k', nq),
        palm approach directions (k', 3) world). Fewer when pairs map off the exposed surface,
        crowd two fingers onto one contact, or start the palm in an obstacle. ``moved_only``:
        see :meth:`pair_weights`."""
        nq = self.hand_q.shape[1]
        empty = (np.zeros((0, 5), np.int64), np.zeros((0, nq)), np.zeros((0, 3)))
        exposed = cell.exposed
        if len(self) == 0 or k <= 0 or exposed is None:
            return empty
        G = AXIS_ROTATIONS
        centre, extent = bounding_box(cell.obj.vertices)
        w = self.pair_weights(extent, G, moved_only).ravel()
        if w.sum() <= 0:
            return empty
        pick = cell.rng.choice(len(w), size=k, p=w / w.sum())
        n_idx, g_idx = np.divmod(pick, len(G))
        Gk = G[g_idx]  # (k, 3, 3)
        S = extent / np.abs(np.einsum("kij,kj->ki", Gk, self.box_extent[n_idx]))  # (k, 3)
        rel = self.contacts[n_idx] - self.box_centre[n_idx, None]
        target = centre + S[:, None] * np.einsum("kij,kfj->kfi", Gk, rel)  # (k, 5, 3)
        want_n = np.einsum("kij,kfj->kfi", Gk, self.normals[n_idx])
        idx, q, a = carry_grasps(cell, target, want_n, Gk @ self.palm_R[n_idx],
                                 np.einsum("kij,kj->ki", Gk, self.palm_offset[n_idx]), self.hand_q[n_idx, 6:])
        return idx, q, a


def carry_grasps(cell: PreparedCell, target: np.ndarray, want_n: np.ndarray, palm_R: np.ndarray,
                 palm_offset: np.ndarray, fingers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasps moved onto ``cell``'s object: contact targets (k, 5, 3) and wanted outward normals
    (k, 5, 3), palm rotations (k, 3, 3) and palm offsets from the contact centroid (k, 3), all in
    the cell's object frame, finger joints (k, nq - 6). Each target snaps to the nearest exposed
    surface sample whose normal agrees (``NORMAL_AGREEMENT``); the palm follows the snapped
    centroid. Returns (contact indices (k', 5), IK starts (k', nq), palm approach (k', 3) world)
    for the candidates that snapped, keep their fingers apart and start the palm clear of obstacles."""
    k = len(target)
    tree, ok_idx = cell.exposed
    _, near = tree.query(target.reshape(-1, 3), k=SNAP_NEIGHBOURS)
    near = ok_idx[near].reshape(k, 5, SNAP_NEIGHBOURS)
    agree = np.einsum("kfmd,kfd->kfm", cell.nrm[near], want_n) >= NORMAL_AGREEMENT
    first = np.argmax(agree, axis=-1)
    idx = np.take_along_axis(near, first[..., None], -1)[..., 0]  # (k, 5)
    snapped = agree.any(-1).all(-1)
    c = cell.pts[idx]
    snapped &= ~crowded(c, cell.nrm[idx])
    R_w = cell.T[:3, :3] @ palm_R
    p_w = (c.mean(1) + palm_offset) @ cell.T[:3, :3].T + cell.T[:3, 3]
    probes = p_w[:, None] + np.einsum("kij,mj->kmi", R_w, PALM_PROBES)
    clear = clear_of_boxes(probes.reshape(-1, 3), cell.ctx.boxes, PALM_CLEARANCE_M).reshape(k, -1).all(1)
    cell.stats["carry_unsnapped"] += int((~snapped).sum())
    cell.stats["palm_blocked"] += int((snapped & ~clear).sum())
    keep = np.flatnonzero(snapped & clear)
    q = np.concatenate([palm_pose_to_wrist_q(p_w[keep], R_w[keep]), fingers[keep]], axis=1)
    return idx[keep], q, -R_w[keep, :, 1]


def library_seeds(cell: PreparedCell, library: SeedLibrary, n_seeds: int, rounds: int = 4, batch: int = 128,
                  min_seed_angle_deg: float = 30.0) -> tuple[list, int]:
    """Up to ``n_seeds`` certified seeds mapped from ``library``, distinct in palm approach;
    returns (accepted tuples, candidates certified). Counts ``seeds_library`` in ``cell.stats``."""
    chosen, seeds, tried = [], [], 0
    for _ in range(rounds):
        idx, q0, a = library.candidates(cell, batch)
        if not len(idx):
            continue
        tried += len(idx)
        accepted = cell.certify(idx, q0)
        rows = {tuple(ix): j for j, ix in reversed(list(enumerate(idx)))}
        for acc in accepted:
            j = rows[tuple(acc[0])]
            if distinct_approach(a[j], chosen, min_seed_angle_deg):
                seeds.append(acc)
                chosen.append(a[j])
                cell.stats["seeds_library"] += 1
                if len(seeds) == n_seeds:
                    return seeds, tried
    return seeds, tried
