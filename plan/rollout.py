"""One candidate trajectory along a contact path, simulated in the fingertip world.

Decision variables of a path of N stages (paper 4.2): per stage the contact mode (thumb only,
index only, both: the flags b^1, b^2), barycentric coordinates of each finger's contact on its
triangle of the stage's node, and K control knots per finger: world-frame offsets of the finger's
target from the contact point it started the stage on (targets are interpolated linearly between
knots over the stage's steps).

The relocation rule: a finger that was in contact in stage i-1 keeps its contact in stage i (it
starts where it is; its barycentric variables are ignored), and it may only change triangle if it
was detached in stage i-1. :func:`repair_modes` enforces this on sampled modes. A finger whose
new contact would put its sphere inside an obstacle (a face pressed against a neighbour or the
table) is not placed: it stays detached for the stage, which counts as lost.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from plan.contact_graph import triangle_normals
from plan.fingertip_world import contact_summary
from pregrasp.errors import ManifestError, SimulationError
from train.cvae import INVALID_TOKEN

MODE_ACTIVE = np.array([[True, False], [False, True], [True, True]])
"""Mode (0 thumb only, 1 index only, 2 both) -> active (thumb, index)."""
MODE_NAMES = ("thumb", "index", "both")
LOST_GAP_FRACTION = 0.5
"""A fingertip whose surface is farther than this fraction of its radius from the object has
lost contact."""
BLOCKED_OVERLAP_M = 1e-3
"""A fingertip put on a contact where its sphere reaches deeper than this into an obstacle cannot
be there: it stays detached for the stage (and the stage counts as lost)."""


def repair_modes(modes: np.ndarray, tri_pairs: np.ndarray) -> tuple[np.ndarray, bool]:
    """Modes (N,) made to obey the relocation rule for the path's triangle pairs (N, 2); returns
    (modes, valid). Walking back from the last stage, a finger whose triangle changes at stage i
    is detached in stage i-1; if that would leave stage i-1 without a finger, the finger that
    keeps its triangle takes over."""
    m = np.array(modes, dtype=np.int64)
    for i in range(len(m) - 1, 0, -1):
        moves = tri_pairs[i] != tri_pairs[i - 1]  # (2,) which fingers change triangle
        act = MODE_ACTIVE[m[i - 1]] & ~moves
        if not act.any():
            act = ~moves
        if not act.any():
            return m, False
        m[i - 1] = int(np.flatnonzero((MODE_ACTIVE == act).all(1))[0])
    return m, valid_modes(m, tri_pairs)


def valid_modes(modes: np.ndarray, tri_pairs: np.ndarray) -> bool:
    """True if no finger changes triangle while it stays in contact from one stage to the next."""
    for i in range(1, len(modes)):
        for f in (0, 1):
            if MODE_ACTIVE[modes[i - 1]][f] and tri_pairs[i, f] != tri_pairs[i - 1, f]:
                return False
    return True


@functools.lru_cache(maxsize=16)
def _knot_weights(K: int, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower knot (steps,), its weight (1, steps, 1), the upper knot's weight (1, steps, 1)) of
    :func:`knot_offsets`: the same for every stage of every rollout, so made once (read-only)."""
    s = np.linspace(0.0, K - 1, steps)
    lo = np.minimum(np.floor(s).astype(int), K - 2)
    frac = (s - lo)[:, None, None].transpose(1, 0, 2)
    out = (lo, 1 - frac, frac)
    for a in out:
        a.flags.writeable = False
    return out


def knot_offsets(knots: np.ndarray, steps: int) -> np.ndarray:
    """Offsets (steps, 2, 3) interpolated linearly through K knots (2, K, 3) over a stage."""
    K = knots.shape[1]
    if K == 1:
        return np.repeat(knots[None, :, 0], steps, axis=0)
    lo, w_lo, w_hi = _knot_weights(int(K), int(steps))
    return np.swapaxes(knots[:, lo] * w_lo + knots[:, lo + 1] * w_hi, 0, 1)


def stage_starts(stage: np.ndarray, n_stages: int) -> np.ndarray:
    """(N,) first step of each stage, from a recorded per-step stage index (T,)."""
    return np.array([int(np.argmax(np.asarray(stage) == i)) for i in range(n_stages)])


KNOT_FRAMES = ("world", "object")
"""What a stage's knot offsets are measured in (``plan.knot_frame``, :class:`PathSimulator`)."""


def check_knot_frame(frame: str) -> str:
    """``frame`` if it is one of :data:`KNOT_FRAMES`, else a :class:`~pregrasp.errors.ManifestError`."""
    if frame not in KNOT_FRAMES:
        raise ManifestError(f"expected one of {', '.join(KNOT_FRAMES)}, got {frame!r}", field="plan.knot_frame")
    return frame


@dataclass
class Controls:
    """Decision variables of one rollout (N stages, K knots)."""

    modes: np.ndarray  # (N,) int
    bary: np.ndarray  # (N, 2, 3) barycentric, rows sum to 1
    knots: np.ndarray  # (N, 2, K, 3) world offsets, metres


@dataclass
class Rollout:
    stage_poses: np.ndarray  # (N, 4, 4) object pose at the start of each stage
    stage_contacts: np.ndarray  # (N, 2, 3) object frame; invalid token where inactive
    final_pose: np.ndarray  # (4, 4)
    final_contacts: np.ndarray  # (2, 3) object frame; token where inactive or lost
    final_active: np.ndarray  # (2,) bool (in contact at the end)
    lost: int  # stages in which an active finger ended out of contact or could not be placed
    record: dict = field(default_factory=dict)  # per-step arrays when recorded
    final_speed: float = 0.0  # m/s, the object's at the end
    blocked: int = 0  # placements refused because the fingertip would sit inside an obstacle


class PathSimulator:
    """Runs :class:`Controls` along one path in a :class:`~plan.fingertip_world.FingertipWorld`.

    ``knot_frame``: what the knots' offsets are measured in (:data:`KNOT_FRAMES`). ``world``: the
    world frame, in every stage. ``object``: the world frame in the first stage, and in a later
    stage the same offsets turned by the object's rotation since the start, so that an offset
    that pressed into a face in the first stage still presses into it once the object has turned
    (MPPI's mean offsets push along the faces' inward normals at the start pose). Measured on the
    spice rack: with ``world``, a thumb placed on the top of the toppled bottle was pushed along
    the direction its face had before the fall, sideways, and rolled the bottle away.

    ``settle_steps``: after the last stage the fingers still in contact hold their last targets
    for this many more steps (recorded as part of the last stage), so that the final state, where
    the grasp is completed and the object must be at rest, is one the fingers can hold rather than
    a snapshot of the object in mid-push (measured on the sanity scene without it: final object
    speeds of 0.07-0.36 m/s on every successful run)."""

    def __init__(self, world, triangles: np.ndarray, tri_pairs: np.ndarray, steps_per_stage: int,
                 settle_steps: int = 0, knot_frame: str = "world"):
        self.w, self.tri, self.pairs, self.steps = world, triangles, np.asarray(tri_pairs), int(steps_per_stage)
        self.settle_steps = int(settle_steps)
        self.knot_frame = check_knot_frame(knot_frame)
        obj = world.scene_def.obj
        self.pts, self.tree = obj.points, cKDTree(obj.points)
        self.tri_normals = triangle_normals(triangles)

    def _project(self, tips_w: list, T: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Per fingertip centre of ``tips_w`` ((3,) world each): the object-frame contact under
        it, and the gap (m) between pad and surface. One tree query for all of them: a query
        costs about 40 us however few points it asks for (measured with one and two), and each
        point's answer is the one it would get alone."""
        local = np.stack([(tip - T[:3, 3]) @ T[:3, :3] for tip in tips_w])
        d, j = self.tree.query(local)
        r = self.w.tip.radius_m
        return [(self.pts[jj], float(dd) - r) for dd, jj in zip(d, j)]

    def run(self, c: Controls, record: bool = False) -> Rollout:
        w = self.w
        w.restore(w.initial)
        N = c.knots.shape[0]
        prev_active = np.zeros(2, bool)
        contacts = np.full((2, 3), INVALID_TOKEN)
        stage_poses, stage_contacts, lost, blocked = [], [], 0, 0
        keys = ("object_pose", "tips", "targets", "active", "forces", "stage", "object_velocity",
                "object_angular_velocity", "pen_tip", "pen_env", "touching")
        rec = {k: [] for k in keys} if record else {}
        T_start = w.object_pose()
        for i in range(N):
            T = T_start if i == 0 else w.object_pose()
            act = MODE_ACTIVE[c.modes[i]].copy()
            anchors = np.zeros((2, 3))
            for f in (0, 1):
                if act[f] and prev_active[f] and contacts[f, 0] != INVALID_TOKEN:
                    p_obj = contacts[f]  # keeps its contact (relocation rule)
                elif act[f]:
                    tri = self.tri[self.pairs[i, f]]
                    p_obj = c.bary[i, f] @ tri
                    n_w = T[:3, :3] @ self.tri_normals[self.pairs[i, f]]
                    w.place(f, T[:3, :3] @ p_obj + T[:3, 3], n_w, T)
                    if w.environment_overlap(f) > BLOCKED_OVERLAP_M:  # e.g. a book's face against its neighbour
                        w.park(f)
                        act[f] = False
                        contacts[f] = INVALID_TOKEN
                        blocked += 1
                        lost += 1
                        continue
                else:
                    w.park(f)
                    contacts[f] = INVALID_TOKEN
                    continue
                contacts[f] = p_obj
                anchors[f] = T[:3, :3] @ p_obj + T[:3, 3]
            stage_poses.append(T)
            stage_contacts.append(np.where(act[:, None], contacts, INVALID_TOKEN))
            offsets = knot_offsets(c.knots[i], self.steps)  # (steps, 2, 3)
            if i > 0 and self.knot_frame == "object":
                offsets = offsets @ (T[:3, :3] @ T_start[:3, :3].T).T
            all_targets = anchors[None] + offsets
            if i == N - 1 and self.settle_steps:  # the hold: the last targets kept
                all_targets = np.concatenate([all_targets, np.repeat(all_targets[-1:], self.settle_steps, 0)])
            step_targets = all_targets.tolist()  # the step's arithmetic is on floats (FingertipWorld.steps)
            act_flags = act.tolist()
            if record:
                for t in range(len(all_targets)):
                    w.step(step_targets[t], act_flags)
                    cs = contact_summary(w)
                    for k in ("pen_tip", "pen_env", "touching"):
                        rec[k].append(cs[k])
                    rec["object_velocity"].append(np.asarray(w.obj_body.linear_velocity, float))
                    rec["object_angular_velocity"].append(np.asarray(w.obj_body.angular_velocity, float))
                    rec["object_pose"].append(w.object_pose())
                    rec["tips"].append(w.tip_positions())
                    rec["targets"].append(np.where(act[:, None], all_targets[t], np.nan))
                    rec["active"].append(act.copy())
                    rec["forces"].append(w.applied_forces())
                    rec["stage"].append(i)
            else:
                w.steps(step_targets, act_flags)
            # where the active fingers are now; one that drifted off has lost contact
            on = [f for f in (0, 1) if act[f]]
            hits = []
            if on:
                tips = w.tip_positions()
                hits = self._project([tips[f] for f in on], w.object_pose())
            for f, (p_obj, gap) in zip(on, hits):
                if gap > LOST_GAP_FRACTION * w.tip.radius_m:
                    lost += 1
                    act = act.copy()
                    act[f] = False
                    contacts[f] = INVALID_TOKEN
                else:
                    contacts[f] = p_obj
            prev_active = act
        final_active = prev_active.copy()
        final = np.where(final_active[:, None], contacts, INVALID_TOKEN)
        out = Rollout(stage_poses=np.stack(stage_poses), stage_contacts=np.stack(stage_contacts),
                      final_pose=w.object_pose(), final_contacts=final, final_active=final_active, lost=lost,
                      final_speed=float(np.linalg.norm(np.asarray(w.obj_body.linear_velocity, float))),
                      blocked=blocked)
        if record:
            out.record = {k: np.asarray(v) for k, v in rec.items()}
        return out


def run_or_none(sim: PathSimulator, c: Controls) -> Rollout | None:
    """``sim.run(c)``, or None when its simulation exploded (:class:`SimulationError`): the next
    rollout restores the saved initial state, so nothing carries over."""
    try:
        return sim.run(c)
    except SimulationError:
        return None
