"""One (object, context, scale) cell prepared for certification: the processed object in its
context, the hand, the checks' settings, a dense surface sample to pick contacts from, and the
batched certification of candidate grasps (wrench closure, IK, kinematic check)."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from datagen.contexts import make_context
from pregrasp.feasibility.hand_ik import solve_ik_staged, within_tolerance
from pregrasp.feasibility.ik_config import IKConfig
from pregrasp.feasibility.kinematic_check import HOPELESS, SceneGeometry, beyond_hope, check_grasp
from pregrasp.feasibility.wrench_batched import wrench_closure_batched
from pregrasp.feasibility.wrench_config import WrenchConfig
from pregrasp.geometry.point_cloud import surface_points
from pregrasp.geometry.processed_object import ProcessingConfig, process_object
from pregrasp.hand.hand_model import load_hand
from pregrasp.manifest.object_registry import ObjectRegistry

SURFACE_SAMPLES = 8192
"""Dense surface samples that contacts are chosen from."""
MIN_CONTACT_SPACING_M = 0.012
"""Two fingertips' contacts closer than this are one contact, not two, unless they press from
opposite sides (:data:`OPPOSED_COS`)."""
OPPOSED_COS = -0.5
"""Two contacts whose outward normals are more than 120 degrees apart press from opposite sides:
a pinch across a part thinner than :data:`MIN_CONTACT_SPACING_M` (a 2 mm ruler held between
thumb and index) is two contacts, one pad on each face."""
MAX_PROJECTION_M = 0.04
"""A sampled fingertip farther than this from the surface does not make a seed candidate."""
PALM_FACE_Y = -0.03
"""The palm's front face in the palm frame (palm collision mesh reaches y = -0.022)."""


FACING_COS = -0.2
"""A contact sample is eligible for a fingertip when the pad's normal and the surface's inward
normal are within about 80 degrees at the sampled hand pose."""
CONTACT_CLEARANCE_M = 0.008
"""A fingertip pad cannot press on a surface point this close to an obstacle (a face lying on the
table, or flush against a wall): such samples are never chosen as contacts."""


CONTACT_RULES = ("distance", "pad")
"""How a surface sample is judged clear of obstacles (:func:`pad_clear_of_boxes`)."""


def pad_clear_of_boxes(points_w: np.ndarray, normals_w: np.ndarray, boxes, radius: float) -> np.ndarray:
    """(N,) True where a fingertip pad of ``radius`` pressing the world point along its outward
    unit normal (sphere centre at ``p + radius n``) stays clear of every box.

    The ``distance`` rule (:func:`clear_of_boxes` on the point itself) calls the top face of a
    2 mm ruler lying on a table occluded, because every point of it is within the clearance of the
    table, though a pad presses it from above without touching the table; this rule does not,
    and still rejects the face the ruler lies on and its 2 mm edges (the pad would hit the table)."""
    return clear_of_boxes(points_w + radius * normals_w, boxes, radius * (1.0 - 1e-6))


def crowded(contacts: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(...,) bool: some two of the contacts (..., m, 3) with outward normals (..., m, 3) lie
    closer than :data:`MIN_CONTACT_SPACING_M` and do not press from opposite sides."""
    c, n = np.asarray(contacts, float), np.asarray(normals, float)
    gap = np.linalg.norm(c[..., :, None, :] - c[..., None, :, :], axis=-1)
    opposed = np.einsum("...id,...jd->...ij", n, n) < OPPOSED_COS
    near = (gap < MIN_CONTACT_SPACING_M) & ~opposed & ~np.eye(c.shape[-2], dtype=bool)
    return near.any(axis=(-1, -2))


def clear_of_boxes(points_w: np.ndarray, boxes, clearance: float) -> np.ndarray:
    """(N,) True where a world point is farther than ``clearance`` from every box."""
    ok = np.ones(len(points_w), bool)
    for b in boxes:
        local = (points_w - b.pose[:3, 3]) @ b.pose[:3, :3]
        outside = np.maximum(np.abs(local) - b.half_extents_m, 0.0)
        ok &= np.einsum("ij,ij->i", outside, outside) > clearance * abs(clearance)  # |outside| > clearance
    return ok


class PreparedCell:
    """Everything about one cell that the certification steps share."""

    def __init__(self, object_id, context_id, scale, seed, params, manifests_root, *, geometry=None,
                 contact_rule: str | None = None):
        """``geometry``: a ready :class:`~datagen.contexts.ContextGeometry` (a planning scene)
        used instead of building ``context_id``'s. ``contact_rule``: which samples a pad may
        press (:data:`CONTACT_RULES`; None: ``datagen.contact_rule``, absent ``distance``, the
        rule the paper profile's dataset was certified with)."""
        dg = params.get("datagen", {})
        contact_rule = contact_rule or str(dg.get("contact_rule", "distance"))
        reg = ObjectRegistry(Path(manifests_root) if manifests_root else None)
        self.manifest = reg.get(object_id)
        self.obj = process_object(self.manifest, scale, ProcessingConfig.from_dict(params.get("processing")),
                                  manifest_path=reg.path(object_id))
        parts = [v for v, _ in self.obj.parts]
        self.ctx = geometry if geometry is not None else make_context(context_id, self.obj.vertices, parts)
        self.T = self.ctx.object_pose
        self.hand = load_hand()
        self.wcfg = WrenchConfig(mu=float(dg.get("mu", 0.5)), f_min_N=float(dg.get("f_min_N", 0.5)))
        self.ikcfg = IKConfig.from_dict(dg.get("ik"))
        self.scene = SceneGeometry.build(self.ctx.boxes, parts, self.T)
        self.rng = np.random.default_rng(seed)
        self.pts, self.nrm = surface_points(self.obj.mesh, SURFACE_SAMPLES, seed)
        self.tree = cKDTree(self.pts)
        if contact_rule not in CONTACT_RULES:
            raise ValueError(f"contact_rule must be one of {CONTACT_RULES}, got {contact_rule!r}")
        self.contact_rule = contact_rule  # the check's projection follows it (datagen.surface_projection.contact_rule)
        if contact_rule == "pad":
            self.clear_of_obstacles = pad_clear_of_boxes(self.to_world(self.pts), self.to_world(self.nrm, vec=True),
                                                         self.ctx.boxes, CONTACT_CLEARANCE_M)
        else:
            self.clear_of_obstacles = clear_of_boxes(self.to_world(self.pts), self.ctx.boxes, CONTACT_CLEARANCE_M)
        self.center = self.obj.vertices.mean(0)
        self.stats: Counter = Counter()

    @property
    def exposed(self) -> tuple[cKDTree, np.ndarray] | None:
        """Tree over the surface samples clear of obstacles (where a pad can press), and their
        indices into ``pts``; built on first use. None when no sample is clear (a 2 mm ruler on a
        table: every sample is within the clearance of the table)."""
        if not hasattr(self, "_exposed"):
            ok = np.flatnonzero(self.clear_of_obstacles)
            self._exposed = (cKDTree(self.pts[ok]), ok) if len(ok) else None
        return self._exposed

    def to_world(self, p: np.ndarray, vec: bool = False) -> np.ndarray:
        R, t = self.T[:3, :3], self.T[:3, 3]
        return p @ R.T if vec else p @ R.T + t

    def certify(self, idx: np.ndarray, q0: np.ndarray, walk: bool = False
                ) -> list[tuple[np.ndarray, np.ndarray, float, float, float]]:
        """Certify candidate contact sets (K, 5) of surface-sample indices, IK from q0 (K, nq);
        ``walk``: candidates of the perturbation walk (``IKConfig.walk_penetration_factor``).

        Returns accepted (indices, q, residual, margin, tip_error) tuples, in candidate order.
        """
        c, n = self.pts[idx], self.nrm[idx]
        w = wrench_closure_batched(c, n, self.wcfg)
        keep = np.flatnonzero(w.feasible)
        self.stats["wrench"] += len(idx) - len(keep)
        if len(keep) == 0:
            return []
        tw = self.to_world(c[keep])
        inward = -self.to_world(n[keep], vec=True)
        found: dict[int, tuple] = {}
        cfg = self.ikcfg
        if walk:
            cfg = replace(cfg, hopeless_penetration_factor=cfg.walk_penetration_factor)

        def decide(rows, q, err, ang, done_its, final):
            # a settled row (IKConfig.settled_tip_m) gets the full check and is done once it passes; one that
            # fails keeps iterating (aligning the pads often clears a penetration) unless it is
            # beyond hope; every row left is judged, tip error and all, after the last stage
            near = np.ones(len(rows), bool) if final else within_tolerance(err, ang, cfg, cfg.settled_tip_m,
                                                                       cfg.settled_pad_angle_deg)
            late = done_its >= cfg.hopeless_after
            lost = np.full(len(rows), "", dtype=object)
            if late and not near.all():
                lost[~near] = beyond_hope(self.hand, q[~near], err[~near], self.scene, cfg, done_its)
            done = np.zeros(len(rows), bool)
            for i in range(len(rows)):
                if near[i]:
                    why = check_grasp(self.hand, q[i], err[i], ang[i], self.scene, cfg)
                elif lost[i]:
                    why = str(lost[i])
                else:
                    continue
                j, k = rows[i], keep[rows[i]]
                if why is None:
                    found[j] = (idx[k], q[i], float(w.residual[k]), float(w.margin[k]), float(err[i].max()))
                    done[i] = True
                elif final or lost[i] or (late and why in HOPELESS):
                    self.stats[why] += 1
                    done[i] = True
            return done

        solve_ik_staged(self.hand, tw, inward, q0[keep], cfg, decide)
        return [found[j] for j in sorted(found)]


