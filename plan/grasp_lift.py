"""Grasp-and-lift in simulation: the strongest evidence that a grasp holds (beyond the paper,
whose success rate is analytic).

The articulated Shadow Hand is loaded in SAPIEN at the grasp with its fingers opened part way
(so that it starts clear of the object), the fingers close with every closing joint driven some
angle past the grasp (the grip), then the wrist is driven 10 cm up and held. A lift holds when
the object rose with the wrist (at least ``min_rise_fraction`` of the lift) and did not slip
relative to it by more than ``max_slip_m``; the grasp holds when some grip of
``squeeze_levels_rad`` (0.1, 0.25, 0.4 rad) holds it. One grip judges the grip as much as the
grasp: on the dataset's certified grasps (ten a cell) 0.1 rad held the foam brick 10 of 10 and
the sugar box 5, 0.25 rad 7 and 8, 0.4 rad 4 and 10.

Every result also carries a static figure: ``holding_force_N``, the largest fingertip force the
touching fingers need to hold the object's weight at the grasp (friction pyramids at the scene's
mu, each finger pressing ``grip_N`` at least; :mod:`pregrasp.feasibility.holding_forces`), and
``holding_balanced``, whether any forces do (else the figure is None). Section 3's test bounds
no force (wrench closure scales), so a certified grasp may need more than a hand has: on the
dataset's own certified grasps (ten a cell, ``pregrasp plan-lift``) the foam brick (28 g) needs
3.3-3.9 N, the sugar box (0.51 kg) 6.3-25 N, the 30 x 22 x 7 cm box (0.6 kg) held over a table
edge 27-104 N, the 1 kg board held by its overhang 61-775 N; for 7 of the cracker box's 10 no
forces balance at all (a thumb on a rounded edge, where the normal turns within a millimetre).
The grip a grasp needs grows with it; none needing 45 N or more held at any grip.

The fingers' contacts move while they close: on the sanity sugar box (seed 0, 0.25 rad) the
thumb slid 2 cm up the box to oppose the index and the little finger came off, and the grasp
held with 16 N at the thumb where the certified contacts need 54 N. So ``held`` judges the grasp the fingers
settle into, ``holding_force_N`` the certified one; ``settle_drift_m`` says how far apart they are
(the largest distance, object frame, between a touching fingertip after the closing and its
contact at the grasp). A controller that applies the certified contacts' holding forces as
joint forces (``J(q)^T f`` every step, soft drives bringing the tips to the surface) was tried
and dropped: 15 of 50 dataset grasps held against the 0.25 rad grip's 15, 3 of the 8 sanity
grasps against 6 (``docs/history.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.config_dict import config_from_dict
from pregrasp.sim.hand_articulation import HandDriveConfig
from pregrasp.sim.physics_config import PhysicsConfig
from pregrasp.sim.scene_builder import build_scene

FLEXION = ("joint2", "joint3", "joint4", "joint5")
"""Finger joints whose positive direction closes the hand (thumb_joint5, *_joint2-4 and the
little finger's joint3-5); abduction joints are left where the grasp has them."""


@dataclass(frozen=True)
class LiftConfig:
    preopen_fraction: float = 0.4  # start this far from the grasp towards straight fingers
    squeeze_levels_rad: tuple = (0.1, 0.25, 0.4)  # grips tried: closing joints driven this far past the grasp
    close_s: float = 0.5
    lift_m: float = 0.10
    lift_s: float = 1.0
    hold_s: float = 0.5
    min_rise_fraction: float = 0.8
    max_slip_m: float = 0.02
    finger_stiffness_nm_rad: float = 20.0
    grip_N: float = 1.0  # the holding figure: minimum normal force per touching finger
    contact_tol_m: float = 0.006  # a fingertip this close to the surface at the grasp touches
    pad_radius_m: float = 0.005  # contact normals are averaged over this radius

    def __post_init__(self):
        levels = self.squeeze_levels_rad
        if not levels or not all(isinstance(v, (int, float)) and 0.0 < v <= 1.5 for v in levels):
            from pregrasp.errors import ManifestError

            raise ManifestError(f"expected one or more angles in (0, 1.5] rad, got {levels!r}",
                                field="plan.lift_test.squeeze_levels_rad")

    @classmethod
    def from_dict(cls, d: dict | None) -> "LiftConfig":
        return config_from_dict(cls, d, "plan.lift_test")


def closing_mask(hand) -> np.ndarray:
    """(nq,) True for the joints that close the fingers."""
    names = hand.meta.joint_names
    return np.array([any(n.endswith(s) for s in FLEXION) and not n.startswith("wrist")
                     and not (n.startswith("little") and n.endswith("joint2")) for n in names])


def grasp_contacts(hand, obj, object_pose: np.ndarray, q: np.ndarray, tol_m: float, pad_radius_m: float):
    """The fingers touching the object at ``q``: (finger indices (m,), contact points (m, 3) and
    outward unit normals (m, 3), object frame), each fingertip's closest point on the mesh,
    within ``tol_m`` of it, its normal averaged over ``pad_radius_m``."""
    import trimesh

    tips_w = hand.kinematics.forward(np.asarray(q, float)[None])[0][0]  # (5, 3) world
    R, t = object_pose[:3, :3], object_pose[:3, 3]
    tips = (tips_w - t) @ R
    mesh = obj.mesh
    closest, dist, tri = trimesh.proximity.closest_point(mesh, tips)
    touching = np.flatnonzero(dist <= tol_m)
    tris = mesh.triangles
    normals = []
    for c in closest[touching]:
        # the pad presses a patch, not a point: on a rounded edge the closest triangle's normal
        # turns by tens of degrees within a millimetre, so average the normals of the faces
        # within the pad's radius, weighted by area
        d = np.linalg.norm(trimesh.triangles.closest_point(tris, np.repeat(c[None], len(tris), 0)) - c, axis=1)
        near = d <= pad_radius_m
        v = (mesh.face_normals[near] * mesh.area_faces[near, None]).sum(0)
        normals.append(v / np.linalg.norm(v))
    return touching, closest[touching], np.array(normals).reshape(-1, 3)


def lift_test(hand, obj, object_pose: np.ndarray, boxes, q_grasp: np.ndarray, friction_mu: float,
              cfg: LiftConfig = LiftConfig(), open_fingers: bool = False) -> dict:
    """Simulate closing and lifting the object (at ``object_pose`` (4, 4), world <- object) from
    the grasp ``q_grasp`` (nq,), once per grip in ``cfg.squeeze_levels_rad``, each in a fresh
    scene; ``held`` when some grip holds it (a hand would choose its grip), the figures of the
    first grip that holds (else of the one that lifted the object highest) beside the holding
    figure, and ``by_squeeze`` every grip's. The grasp's contacts are where its fingertips touch
    the surface (:func:`grasp_contacts`). ``open_fingers`` drives the fingers straight instead
    of closing them (a grasp that must not hold)."""
    from pregrasp.feasibility.holding_forces import holding_force_needed

    fingers, pts, nrm = grasp_contacts(hand, obj, object_pose, q_grasp, cfg.contact_tol_m, cfg.pad_radius_m)
    out = {"touching": [int(f) for f in fingers], "holding_balanced": False, "holding_force_N": None}
    if len(fingers):
        need, balanced = holding_force_needed(pts, nrm, obj, object_pose, friction_mu, cfg.grip_N)
        out.update(holding_balanced=balanced, holding_force_N=round(need, 3) if balanced else None)
    levels = (0.0,) if open_fingers else cfg.squeeze_levels_rad  # open fingers: one run, no grip to choose
    runs = [lift_once(hand, obj, object_pose, boxes, q_grasp, friction_mu, cfg, squeeze, open_fingers, fingers, pts)
            for squeeze in levels]
    best = next((r for r in runs if r["held"]), max(runs, key=lambda r: r["rise_m"]))
    out.update(best, by_squeeze=runs, open_fingers=bool(open_fingers))
    return out


def lift_once(hand, obj, object_pose: np.ndarray, boxes, q_grasp: np.ndarray, friction_mu: float, cfg: LiftConfig,
              squeeze_rad: float, open_fingers: bool, fingers: np.ndarray, contacts: np.ndarray) -> dict:
    """One close-and-lift with every closing joint driven ``squeeze_rad`` past the grasp;
    ``fingers`` (m,) and their ``contacts`` (m, 3, object frame) give ``settle_drift_m``."""
    sim = build_scene(PhysicsConfig(static_friction=friction_mu, dynamic_friction=friction_mu), boxes=boxes,
                      ground=False)
    sim.add_object(obj, object_pose, "object")
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    close = closing_mask(hand)
    q_open = q_grasp.copy()
    q_open[close] = lo[close]
    q_pre = q_grasp + cfg.preopen_fraction * (q_open - q_grasp)
    drive = HandDriveConfig(finger_stiffness_nm_rad=cfg.finger_stiffness_nm_rad)
    sim.add_hand(hand, q_pre, fix_root=True, drive=drive)
    target = q_open.copy() if open_fingers else np.clip(q_grasp + np.where(close, squeeze_rad, 0.0), lo, hi)
    dt = sim.cfg.timestep_s
    sim.set_hand_targets(target)
    sim.step(int(cfg.close_s / dt))
    out = {"squeeze_rad": float(squeeze_rad)}
    if len(fingers):  # how far the closed fingers' tips are from the grasp's contacts, object frame
        P = sim.object_pose("object")
        tips = (sim.fingertip_positions()[fingers] - P[:3, 3]) @ P[:3, :3]
        out["settle_drift_m"] = round(float(np.linalg.norm(tips - contacts, axis=1).max()), 5)
    z0_obj = sim.object_pose("object")[2, 3]
    rel0 = sim.object_pose("object")[:3, 3] - sim.hand_q()[:3]
    n_lift = int(cfg.lift_s / dt)
    for i in range(n_lift):
        t = target.copy()
        t[2] += cfg.lift_m * (i + 1) / n_lift
        sim.set_hand_targets(t)
        sim.step(1)
    sim.step(int(cfg.hold_s / dt))
    T = sim.object_pose("object")
    rise = float(T[2, 3] - z0_obj)
    slip = float(np.linalg.norm(T[:3, 3] - sim.hand_q()[:3] - rel0))
    held = rise >= cfg.min_rise_fraction * cfg.lift_m and slip <= cfg.max_slip_m
    out.update({"held": bool(held), "rise_m": rise, "slip_m": slip, "wrist_rise_m": float(sim.hand_q()[2] - q_pre[2])})
    return out
