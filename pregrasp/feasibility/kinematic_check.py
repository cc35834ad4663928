"""Kinematic feasibility of a five-finger grasp in its context (paper Section 3, with the
environment): the hand reaches every contact with the pad facing the surface, within joint
limits, touching no obstacle, sinking into the object no deeper than a pad's compliance, and
without self-collision (except the filtered link pairs).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pregrasp.feasibility.ik_config import IKConfig
from pregrasp.hand.hand_geometry import Box, convex_from_points, placed_distance, transform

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

    @cached_property
    def placed_boxes(self) -> list:
        """(coal.Box, coal.Transform3s) per obstacle box."""
        return [(s, transform(b.pose)) for b, s in zip(self.boxes, self.box_shapes)]

    @cached_property
    def placed_object(self):
        """coal.Transform3s of ``object_pose``."""
        return transform(self.object_pose)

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
    placed = [transform(T) for T in col.link_poses(q[None])[0]]
    if touches_environment(hand, placed, scene, cfg):
        return "environment"
    to = scene.placed_object
    for i, name in enumerate(col.links):
        for shape in col.contact_shapes[name]:  # distal links without their pads
            for part in scene.object_parts:
                if placed_distance(shape, placed[i], part, to) < -cfg.penetration_tolerance_m:
                    return "object_penetration"
    if col.self_collisions(q, placed=placed):
        return "self_collision"
    return None


def touches_environment(hand, placed: list, scene: SceneGeometry, cfg: IKConfig) -> bool:
    """Whether a hand link, placed by the coal transforms ``placed`` (one per link, world
    frame), comes closer than ``cfg.env_clearance_m`` to an obstacle box."""
    col = hand.collision
    for i, name in enumerate(col.links):
        shape = col.shapes[name]
        for bs, tb in scene.placed_boxes:
            if placed_distance(shape, placed[i], bs, tb) < cfg.env_clearance_m:
                return True
    return False


def penetration_depth(hand, placed: list, scene: SceneGeometry, enough_m: float = np.inf) -> float:
    """How deep (m, 0 when clear) the hand's links outside the fingertip pads, placed by the
    coal transforms ``placed`` (one per link, world frame), reach into the object; the first
    depth beyond ``enough_m`` is returned as soon as it is found."""
    col = hand.collision
    to = scene.placed_object
    d = 0.0
    for i, name in enumerate(col.links):
        for shape in col.contact_shapes[name]:
            for part in scene.object_parts:
                d = min(d, placed_distance(shape, placed[i], part, to))
                if -d > enough_m:
                    return -d
    return -d


def beyond_hope(hand, q: np.ndarray, tip_error: np.ndarray, scene: SceneGeometry, cfg: IKConfig,
                done_its: int) -> np.ndarray:
    """Why each row of an IK batch is not worth more iterations after ``done_its`` of them, ""
    where it is (configurations ``q`` (N, nq), tip errors (N, 5) m; returns (N,) str). From
    ``cfg.hopeless_after`` iterations on:

    - "tip_error": a fingertip farther than ``cfg.hopeless_tip_factor`` tip tolerances from its contact;
    - "environment" (at the first such stage only): a link in an obstacle while some fingertip
      is still more than ``cfg.settled_tip_m`` from its contact;
    - "object_penetration" (at the stage ending ``cfg.hopeless_penetration_after`` iterations
      in): a link outside the pads deeper in the object than ``cfg.hopeless_penetration_factor``
      penetration tolerances.

    Measured on the seed search and the walk of eleven cells, every open row checked after every
    20 iterations (about 18,000 rows, 1,180 accepted in the end): after 20 iterations, of the
    rows with a tip more than 5 mm off none of 3,536 passed later, of those in an obstacle one of
    1,500 (its tips within 1 mm of the contacts, which is why such rows go on); after 40, of those
    more than 5 mm in the object none of 1,240. Rows deeper than 8 mm after 20 iterations mostly
    stay there (none of 662 passed), but a seed of the foam brick came back from there, so the
    object test waits for 40. A pad turned past ``cfg.pad_angle_deg`` is no reason: one of 1,676
    such rows passed later in that sample, but on the whole paper dataset giving them up lost
    the only seed of five cells, all balls (lemon, orange, baseball, tennis ball twice)."""
    why = np.full(len(q), "", dtype=object)
    if done_its < cfg.hopeless_after:
        return why.astype(str)
    why[tip_error.max(axis=1) > cfg.hopeless_tip_factor * cfg.tip_tolerance_m] = "tip_error"
    stage = max(1, cfg.stage_iterations)
    environment = bool(scene.boxes) and done_its - stage < cfg.hopeless_after
    penetration = cfg.hopeless_penetration_after <= done_its < cfg.hopeless_penetration_after + stage
    rest = np.flatnonzero(why == "")
    if (environment or penetration) and len(rest):
        poses = hand.collision.link_poses(q[rest])
        deep = cfg.hopeless_penetration_factor * cfg.penetration_tolerance_m
        on_contacts = tip_error[rest].max(axis=1) <= cfg.settled_tip_m
        for i, r in enumerate(rest):
            placed = [transform(T) for T in poses[i]]
            if environment and not on_contacts[i] and touches_environment(hand, placed, scene, cfg):
                why[r] = "environment"
            elif penetration and penetration_depth(hand, placed, scene, deep) > deep:
                why[r] = "object_penetration"
    return why.astype(str)
