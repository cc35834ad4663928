"""Grasp-and-lift in simulation: the strongest evidence that a grasp holds (beyond the paper,
whose success rate is analytic).

The articulated Shadow Hand is loaded in SAPIEN at the grasp with its fingers opened part way
(so that it starts clear of the object), the fingers close, then the wrist is driven 10 cm up and
held. The grasp holds when the object rose with the wrist (at least ``min_rise_fraction`` of the
lift) and did not slip relative to it by more than ``max_slip_m``.

Every result also carries a static figure: ``holding_force_N``, the largest fingertip force the
touching fingers need to hold the object's weight at the grasp (friction pyramids at the scene's
mu, each finger pressing ``grip_N`` at least; :mod:`pregrasp.feasibility.holding_forces`), and
``holding_balanced``, whether any forces do. Section 3's test bounds no force (wrench closure
scales), so a certified grasp may need more than a hand has: on the dataset's own certified
grasps (ten a cell, ``pregrasp plan-lift``) the foam brick (28 g) needs 3.3-3.9 N, the sugar box
(0.51 kg) 6.3-25 N, the 30 x 22 x 7 cm box (0.6 kg) held over a table edge 27-103 N, the 1 kg
board held by its overhang 61-775 N; 7 of the cracker box's 10 no forces balance at all (a
thumb on a rounded edge, where the normal turns within a millimetre).

Two finger controllers (``controller``):

- ``squeeze`` (default): every closing joint is driven ``squeeze_rad`` past the grasp (stiffness
  ``finger_stiffness_nm_rad``), the forces left to the joints.
- ``force``: the touching fingers push with the forces that hold the weight times
  ``load_factor`` (friction ``friction_margin`` times the scene's, each fingertip at most
  ``max_tip_force_N``: scaled down where the grasp needs more), as joint forces ``J(q)^T f``
  set every step from the current configuration, while soft drives (``hold_stiffness_nm_rad``)
  bring the tips to the surface (``touching_configuration``: the grasp's IK leaves a tip up to
  its tolerance off it).

On the same grasps (held with squeeze / force): foam brick 7 / 10, sugar box 8 / 5, cracker box,
wide box and board 0 / 0. Every grasp that needs at most 10 N held under the force controller,
none that needs more than 25 N (or that no forces balance) held under either: the verdict
follows how much a grasp asks of the hand more than the controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.config_dict import config_from_dict
from pregrasp.sim.hand_articulation import N_WRIST, HandDriveConfig
from pregrasp.sim.physics_config import PhysicsConfig
from pregrasp.sim.scene_builder import build_scene

CONTROLLERS = ("squeeze", "force")

FLEXION = ("joint2", "joint3", "joint4", "joint5")
"""Finger joints whose positive direction closes the hand (thumb_joint5, *_joint2-4 and the
little finger's joint3-5); abduction joints are left where the grasp has them."""


@dataclass(frozen=True)
class LiftConfig:
    preopen_fraction: float = 0.4  # start this far from the grasp towards straight fingers
    squeeze_rad: float = 0.25  # drive targets this far past the grasp on every closing joint
    close_s: float = 0.5
    lift_m: float = 0.10
    lift_s: float = 1.0
    hold_s: float = 0.5
    min_rise_fraction: float = 0.8
    max_slip_m: float = 0.02
    finger_stiffness_nm_rad: float = 20.0  # squeeze: the closing drives' stiffness
    controller: str = "squeeze"  # squeeze | force (module docstring)
    grip_N: float = 1.0  # minimum normal force per touching finger (the holding figure and force)
    contact_tol_m: float = 0.006  # a fingertip this close to the surface at the grasp touches
    pad_radius_m: float = 0.005  # contact normals are averaged over this radius
    load_factor: float = 1.5  # force: the weight the forces hold, times this (the lift's acceleration)
    friction_margin: float = 0.7  # force: the forces' friction pyramid is this times the scene's mu
    max_tip_force_N: float = 15.0  # force: the most one fingertip applies
    hold_stiffness_nm_rad: float = 2.0  # force: the finger drives' stiffness
    press_m: float = 0.001  # force: the drives' targets lie this far inside the surface

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            from pregrasp.errors import ManifestError

            raise ManifestError(f"expected one of {', '.join(CONTROLLERS)}, got {self.controller!r}",
                                field="plan.lift_test.controller")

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


def touching_configuration(hand, q: np.ndarray, fingers: np.ndarray, targets_w: np.ndarray,
                           iterations: int = 20, damping: float = 1e-4) -> np.ndarray:
    """(nq,) ``q`` with the finger joints moved (damped least squares, the wrist fixed) so that
    the tips of ``fingers`` (m,) reach ``targets_w`` (m, 3), world frame: the grasp's IK leaves a
    tip up to its tolerance (5 mm) off the surface, where soft drives would hold it."""
    q = np.asarray(q, float).copy()
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    for _ in range(iterations):
        p, J = hand.kinematics.jacobians(q[None])
        err = (targets_w - p[0, fingers]).ravel()
        A = J[0, fingers].reshape(-1, hand.nq)[:, N_WRIST:]
        q[N_WRIST:] += A.T @ np.linalg.solve(A @ A.T + damping * np.eye(len(err)), err)
        q = np.clip(q, lo, hi)
    return q


def lift_test(hand, obj, object_pose: np.ndarray, boxes, q_grasp: np.ndarray, friction_mu: float,
              cfg: LiftConfig = LiftConfig(), open_fingers: bool = False) -> dict:
    """Simulate closing and lifting the object (at ``object_pose`` (4, 4), world <- object) from
    the grasp ``q_grasp`` (nq,); returns the figures and ``held``. The grasp's contacts are where
    its fingertips touch the surface (:func:`grasp_contacts`). ``open_fingers`` drives the
    fingers straight instead of closing them (a grasp that must not hold)."""
    from pregrasp.feasibility.holding_forces import holding_forces

    sim = build_scene(PhysicsConfig(static_friction=friction_mu, dynamic_friction=friction_mu), boxes=boxes,
                      ground=False)
    sim.add_object(obj, object_pose, "object")
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    close = closing_mask(hand)
    q_open = q_grasp.copy()
    q_open[close] = lo[close]
    q_pre = q_grasp + cfg.preopen_fraction * (q_open - q_grasp)
    fingers, pts, nrm = grasp_contacts(hand, obj, object_pose, q_grasp, cfg.contact_tol_m, cfg.pad_radius_m)
    R, t = object_pose[:3, :3], object_pose[:3, 3]
    weight = float(obj.mass_kg) * (R.T @ np.asarray(sim.cfg.gravity_m_s2, float))  # object frame, N
    out = {"controller": cfg.controller, "touching": [int(f) for f in fingers], "holding_balanced": False,
           "holding_force_N": None}
    if len(fingers):
        hold = holding_forces(pts, nrm, obj.center_of_mass, weight, friction_mu, cfg.grip_N)
        out.update(holding_balanced=hold.balanced,
                   holding_force_N=round(float(np.linalg.norm(hold.forces, axis=1).max()), 3))
    force = cfg.controller == "force" and not open_fingers and len(fingers) > 0
    if force:
        hf = holding_forces(pts, nrm, obj.center_of_mass, cfg.load_factor * weight,
                            cfg.friction_margin * friction_mu, cfg.grip_N)
        need = float(np.linalg.norm(hf.forces, axis=1).max(initial=0.0))
        f_obj = hf.forces * min(1.0, cfg.max_tip_force_N / max(need, 1e-9))  # the hand's best where it needs more
        q_touch = touching_configuration(hand, q_grasp, fingers, pts @ R.T + t - cfg.press_m * (nrm @ R.T))
        out.update(force_balanced=hf.balanced, force_needed_N=round(need, 3),
                   force_capped=bool(need > cfg.max_tip_force_N))
        stiffness, target = cfg.hold_stiffness_nm_rad, q_touch
    else:
        stiffness = cfg.finger_stiffness_nm_rad
        target = q_open.copy() if open_fingers else np.clip(q_grasp + np.where(close, cfg.squeeze_rad, 0.0), lo, hi)
    sim.add_hand(hand, q_pre, fix_root=True, drive=HandDriveConfig(finger_stiffness_nm_rad=stiffness))
    dt = sim.cfg.timestep_s

    def step(targets: np.ndarray, push: float) -> None:
        sim.set_hand_targets(targets)
        if force:
            # J(q)^T f: the joint forces with which the touching tips push with f (world frame at
            # the object's current orientation); the wrist is held by its drives
            _, J = hand.kinematics.jacobians(sim.hand_q()[None])
            tau = np.einsum("fkq,fk->q", J[0, fingers], f_obj @ sim.object_pose("object")[:3, :3].T) * push
            tau[:N_WRIST] = 0.0
            sim.set_hand_joint_forces(tau)
        sim.step(1)

    n_close = int(cfg.close_s / dt)
    for i in range(n_close):
        # squeeze: the targets at once; force: the tips to the surface over the first half of
        # the closing, the forces coming on over the second
        a = min(1.0, 2.0 * (i + 1) / n_close) if force else 1.0
        step(q_pre + a * (target - q_pre) if force else target, max(0.0, 2.0 * (i + 1) / n_close - 1.0))
    z0_obj = sim.object_pose("object")[2, 3]
    rel0 = sim.object_pose("object")[:3, 3] - sim.hand_q()[:3]
    n_lift = int(cfg.lift_s / dt)
    lifted = target.copy()
    for i in range(n_lift):
        lifted = target.copy()
        lifted[2] += cfg.lift_m * (i + 1) / n_lift
        step(lifted, 1.0)
    for _ in range(int(cfg.hold_s / dt)):
        step(lifted, 1.0)
    T = sim.object_pose("object")
    rise = float(T[2, 3] - z0_obj)
    slip = float(np.linalg.norm(T[:3, 3] - sim.hand_q()[:3] - rel0))
    held = rise >= cfg.min_rise_fraction * cfg.lift_m and slip <= cfg.max_slip_m
    out.update({"held": bool(held), "rise_m": rise, "slip_m": slip, "wrist_rise_m": float(sim.hand_q()[2] - q_pre[2]),
                "open_fingers": bool(open_fingers)})
    return out
