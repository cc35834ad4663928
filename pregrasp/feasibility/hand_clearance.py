"""How far a hand configuration violates the collision rules, as numbers rather than a verdict.

:func:`pregrasp.feasibility.kinematic_check.check_grasp` answers yes or no for a grasp. Motion
synthesis needs the sizes instead (to pick the least bad of several attempts, to loosen a
tolerance step by step, and to report the worst frame of an animation), and it needs one rule
the grasp check does not have: a finger that is not in contact keeps its pad out of the object
too. Both use the same convex hulls and the same pad-less distal pieces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.feasibility.kinematic_check import SceneGeometry
from pregrasp.hand.hand_geometry import placed_distance, transform

FINGER_PREFIXES = ("thumb", "index_finger", "middle_finger", "ring_finger", "little_finger")
"""Link-name prefix per finger, in the fingertip order thumb, index, middle, ring, little."""


@dataclass(frozen=True)
class Violations:
    """Depths in metres (0 when clear) for one configuration."""

    object_penetration_m: float  # deepest hand link inside the object (contacting pads excluded)
    environment_penetration_m: float  # deepest hand link inside an obstacle box
    self_collision: bool  # a non-filtered pair of hand links overlaps


def finger_of_link(name: str) -> int:
    """Finger index (0 thumb .. 4 little) of a link, or -1 for the palm."""
    for f, p in enumerate(FINGER_PREFIXES):
        if name.startswith(p):
            return f
    return -1


def violations(hand, q: np.ndarray, scene: SceneGeometry, contacting: np.ndarray,
               poses: np.ndarray | None = None) -> Violations:
    """Violation depths of configuration ``q`` (nq,) in ``scene``.

    ``contacting`` (5,) bool: fingers whose pads press on the object; their distal links count
    without the pad (as in the grasp check), every other link counts whole.
    """
    col = hand.collision
    poses = col.link_poses(q[None])[0] if poses is None else poses
    placed = [transform(T) for T in poses]
    to = scene.placed_object
    env = obj = 0.0
    for i, name in enumerate(col.links):
        for bs, tb in scene.placed_boxes:
            env = max(env, -placed_distance(col.shapes[name], placed[i], bs, tb))
        f = finger_of_link(name)
        shapes = col.contact_shapes[name] if f >= 0 and contacting[f] else [col.shapes[name]]
        for shape in shapes:
            for part in scene.object_parts:
                obj = max(obj, -placed_distance(shape, placed[i], part, to))
    return Violations(object_penetration_m=obj, environment_penetration_m=env,
                      self_collision=bool(col.self_collisions(q, placed=placed)))


__all__ = ["FINGER_PREFIXES", "Violations", "finger_of_link", "violations"]
