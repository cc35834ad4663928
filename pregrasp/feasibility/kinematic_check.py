"""Kinematic feasibility of a five-finger grasp in its context (paper Section 3, with the
environment): the hand reaches every contact with the pad facing the surface, within joint
limits, touching no obstacle, sinking into the object no deeper than a pad's compliance, and
without self-collision (except the filtered link pairs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.feasibility.ik_config import IKConfig
from pregrasp.hand.hand_geometry import Box, convex_from_points, signed_distance

REASONS = ("tip_error", "pad_angle", "joint_limits", "environment", "object_penetration", "self_collision")
HOPELESS = ("tip_error", "environment", "self_collision", "joint_limits")
"""Failures that further IK iterations did not repair (see ``IKConfig.hopeless_after``)."""


@dataclass
class SceneGeometry:
    """Obstacles and the object, world frame, prepared for repeated distance queries."""

    boxes: list[Box]
    box_shapes: list  # coal.Box, one per box
    object_parts: list  # coal.Convex in the object frame
    object_pose: np.ndarray  # (4, 4) object -> world

    @classmethod
    def build(cls, boxes: list[Box], part_vertices: list[np.ndarray], object_pose: np.ndarray) -> "SceneGeometry":
        return cls(boxes=list(boxes), box_shapes=[b.shape() for b in boxes],
                   object_parts=[convex_from_points(v) for v in part_vertices],
                   object_pose=np.asarray(object_pose, float))


def check_grasp(hand, q: np.ndarray, tip_error: np.ndarray, pad_angle: np.ndarray, scene: SceneGeometry,
                cfg: IKConfig = IKConfig()) -> str | None:
    """None if the configuration ``q`` (nq,) is a kinematically feasible grasp, else the first
    failed criterion (one of :data:`REASONS`). ``tip_error`` (5,) m and ``pad_angle`` (5,) deg
    come from the IK; the collision criteria are computed here."""
    if tip_error.max() > cfg.tip_tolerance_m:
        return "tip_error"
    if pad_angle.max() > cfg.pad_angle_deg:
        return "pad_angle"
    lo, hi = hand.meta.lower_np, hand.meta.upper_np
    if (q < lo - 1e-9).any() or (q > hi + 1e-9).any():
        return "joint_limits"
    col = hand.collision
    poses = col.link_poses(q[None])[0]
    for i, name in enumerate(col.links):
        shape = col.shapes[name]
        for b, bs in zip(scene.boxes, scene.box_shapes):
            if signed_distance(shape, poses[i], bs, b.pose) < cfg.env_clearance_m:
                return "environment"
    for i, name in enumerate(col.links):
        for shape in col.contact_shapes[name]:  # distal links without their pads
            for part in scene.object_parts:
                if signed_distance(shape, poses[i], part, scene.object_pose) < -cfg.penetration_tolerance_m:
                    return "object_penetration"
    if col.self_collisions(q, poses=poses):
        return "self_collision"
    return None
