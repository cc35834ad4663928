"""Collision geometry of the hand for signed-distance queries (coal, the collision library that
ships with pinocchio).

Each link with collision geometry is represented by the convex hull of its collision mesh (the
Shadow meshes are nearly convex, 28-210 triangles); coal's GJK/EPA then gives signed distances
(negative = penetration depth) between hand links, boxes and convex object parts.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import coal
import numpy as np


def convex_from_points(points: np.ndarray) -> coal.Convex:
    """coal convex hull of points (N, 3)."""
    v = coal.StdVec_Vec3s()
    v.extend([np.asarray(p, float) for p in points])
    return coal.Convex.convexHull(v, False, None)


def transform(T: np.ndarray) -> coal.Transform3s:
    """coal transform from a (4, 4) homogeneous matrix."""
    out = coal.Transform3s()
    out.setRotation(np.ascontiguousarray(T[:3, :3]))
    out.setTranslation(np.ascontiguousarray(T[:3, 3]))
    return out


_REQ = coal.DistanceRequest()


def signed_distance(a, Ta: np.ndarray, b, Tb: np.ndarray) -> float:
    """Signed distance in metres between two coal shapes placed by (4, 4) world transforms."""
    return placed_distance(a, transform(Ta), b, transform(Tb))


def placed_distance(a, ta: coal.Transform3s, b, tb: coal.Transform3s) -> float:
    """:func:`signed_distance` for shapes already placed by coal transforms (building the two
    transforms took half of each query; callers that test one link against several shapes, or
    one obstacle against many configurations, build each once)."""
    return float(coal.distance(a, ta, b, tb, _REQ, coal.DistanceResult()))


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in its own frame, placed in the world by ``pose``."""

    pose: np.ndarray  # (4, 4) world <- box
    half_extents_m: np.ndarray  # (3,)

    def shape(self) -> coal.Box:
        return coal.Box(*(2.0 * np.asarray(self.half_extents_m, float)))


class HandCollisionModel:
    """Convex collision hulls per hand link and the queries datagen, IK and checks need.

    Link poses come from the pinocchio model's body frames and the batched joint frames of
    :class:`~pregrasp.hand.fingertip_kinematics.FingertipKinematics`, so all three agree.
    """

    PAD_RADIUS_M = 0.008
    """Half-length of a pad along the finger. The pad presses on (and into) the object, so the
    object-penetration check sees a distal link as three convex pieces that leave the pad out:
    the tip end and the base end (mesh vertices more than this beyond the pad centre along the
    finger) and the back (vertices more than ``PAD_DEPTH_M`` behind the pad surface)."""
    PAD_DEPTH_M = 0.006

    def __init__(self, urdf: Path, pin_model, kinematics, excluded_pairs: list[list[str]],
                 pads: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None):
        from pregrasp.assets.floating_hand import link_collision_mesh

        root = ET.parse(urdf).getroot()
        self.links: list[str] = []
        self.hull_points: dict[str, np.ndarray] = {}
        self.shapes: dict[str, coal.Convex] = {}
        self.contact_shapes: dict[str, list] = {}  # for object penetration: distal pads left out
        pads = pads or {}
        self._frame_parent = []
        self._frame_placement = []
        import pinocchio as pin

        for link in root.findall("link"):
            mesh = link_collision_mesh(link, urdf.parent)
            if mesh is None:
                continue
            name = link.get("name")
            hull = mesh.convex_hull
            self.links.append(name)
            self.hull_points[name] = np.asarray(hull.vertices)
            self.shapes[name] = convex_from_points(hull.vertices)
            if name in pads:
                centre, normal, along = pads[name]
                v = np.asarray(mesh.vertices)
                s_along, s_normal = (v - centre) @ along, (v - centre) @ normal
                pieces = [v[s_along > self.PAD_RADIUS_M], v[s_along < -self.PAD_RADIUS_M],
                          v[s_normal < -self.PAD_DEPTH_M]]
                self.contact_shapes[name] = [convex_from_points(p) for p in pieces if len(p) >= 4]
            else:
                self.contact_shapes[name] = [self.shapes[name]]
            f = pin_model.frames[pin_model.getFrameId(name, pin.FrameType.BODY)]
            self._frame_parent.append(f.parentJoint - 1)
            self._frame_placement.append(f.placement.homogeneous)
        self._frame_placement = np.stack(self._frame_placement)
        self.kinematics = kinematics
        excl = {frozenset(p) for p in excluded_pairs}
        self.self_pairs = [(a, b) for a, b in combinations(self.links, 2) if frozenset((a, b)) not in excl]
        self._link_index = {n: i for i, n in enumerate(self.links)}

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """(B, L, 4, 4) world <- link frames for the links in ``self.links``."""
        J = self.kinematics.joint_frames(q)
        return J[:, self._frame_parent] @ self._frame_placement

    def pair_distances(self, q: np.ndarray, pairs, poses: np.ndarray | None = None,
                       placed: list | None = None) -> np.ndarray:
        """Signed distances (P,) between link pairs at one configuration ``q`` (nq,); ``poses``
        (L, 4, 4) are its link poses, ``placed`` their coal transforms, when the caller already has them."""
        if placed is None:
            placed = [transform(T) for T in (self.link_poses(np.asarray(q)[None])[0] if poses is None else poses)]
        idx = self._link_index
        return np.array([placed_distance(self.shapes[a], placed[idx[a]], self.shapes[b], placed[idx[b]])
                         for a, b in pairs])

    def self_collisions(self, q: np.ndarray, margin_m: float = 0.0, poses: np.ndarray | None = None,
                        placed: list | None = None) -> list[tuple[str, str, float]]:
        """Non-excluded link pairs closer than ``margin_m`` (negative distance = overlap)."""
        d = self.pair_distances(q, self.self_pairs, poses, placed)
        return [(a, b, float(x)) for (a, b), x in zip(self.self_pairs, d) if x < margin_m]

    def distances_to_shapes(self, q: np.ndarray, shapes: list, poses: list[np.ndarray]) -> np.ndarray:
        """Signed distances (L, S) from every hand link to each coal shape placed at ``poses``."""
        link_T = self.link_poses(np.asarray(q)[None])[0]
        out = np.empty((len(self.links), len(shapes)))
        for i, name in enumerate(self.links):
            for j, (s, T) in enumerate(zip(shapes, poses)):
                out[i, j] = signed_distance(self.shapes[name], link_T[i], s, T)
        return out

    def distances_to_boxes(self, q: np.ndarray, boxes: list[Box]) -> np.ndarray:
        """Signed distances (L, nbox) from every hand link to every box."""
        return self.distances_to_shapes(q, [b.shape() for b in boxes], [b.pose for b in boxes])
