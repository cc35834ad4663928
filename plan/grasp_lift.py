"""Grasp-and-lift in simulation: the strongest evidence that a grasp holds (beyond the paper,
whose success rate is analytic).

The articulated Shadow Hand is loaded in SAPIEN at the grasp with its fingers opened part way
(so that it starts clear of the object), the finger drives close towards the solved grasp and a
little beyond it (so that they press), then the wrist is driven 10 cm up and held. The grasp
holds when the object rose with the wrist (at least ``min_rise_fraction`` of the lift) and did not
slip relative to it by more than ``max_slip_m``.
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
    squeeze_rad: float = 0.25  # drive targets this far past the grasp on every closing joint
    close_s: float = 0.5
    lift_m: float = 0.10
    lift_s: float = 1.0
    hold_s: float = 0.5
    min_rise_fraction: float = 0.8
    max_slip_m: float = 0.02
    finger_stiffness_nm_rad: float = 20.0

    @classmethod
    def from_dict(cls, d: dict | None) -> "LiftConfig":
        return config_from_dict(cls, d, "plan.lift_test")


def closing_mask(hand) -> np.ndarray:
    """(nq,) True for the joints that close the fingers."""
    names = hand.meta.joint_names
    return np.array([any(n.endswith(s) for s in FLEXION) and not n.startswith("wrist")
                     and not (n.startswith("little") and n.endswith("joint2")) for n in names])


def lift_test(hand, obj, object_pose: np.ndarray, boxes, q_grasp: np.ndarray, friction_mu: float,
              cfg: LiftConfig = LiftConfig(), open_fingers: bool = False) -> dict:
    """Simulate closing and lifting; returns the figures and ``held``. ``open_fingers`` drives
    the fingers straight instead of closing them (a grasp that must not hold)."""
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
    target = q_open.copy() if open_fingers else np.clip(q_grasp + np.where(close, cfg.squeeze_rad, 0.0), lo, hi)
    dt = sim.cfg.timestep_s
    sim.set_hand_targets(target)
    sim.step(int(cfg.close_s / dt))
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
    return {"held": bool(held), "rise_m": rise, "slip_m": slip, "wrist_rise_m": float(sim.hand_q()[2] - q_pre[2]),
            "open_fingers": bool(open_fingers)}
