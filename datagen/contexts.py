"""Environmental contexts: where an object sits and which boxes surround it.

A context places the object at rest on a table (its lowest point on the table top, z = 0) and
adds obstacle boxes relative to its scaled bounding box: a wall behind it, neighbours beside
it, a shelf above it, or the table edge under it. Most contexts keep the object upright (its
frame's axes aligned with the world); ``lying`` and ``lying_edge`` lay it on its largest face,
as a box, board or book lies before a slide over a table edge. The context is stored with
every grasp, so training can recompute occlusion and the per-point distance to the environment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pregrasp.errors import StageError, UnknownNameError
from pregrasp.hand.hand_geometry import Box

TABLE_HALF = np.array([0.6, 0.6, 0.05])
"""Half extents of the table slab (m); its top face is z = 0."""


@dataclass(frozen=True)
class ContextGeometry:
    """Object pose and obstacle boxes of one context, world frame."""

    context_id: str
    object_pose: np.ndarray  # (4, 4) object -> world
    boxes: list[Box]


def _box(center, half) -> Box:
    T = np.eye(4)
    T[:3, 3] = center
    return Box(pose=T, half_extents_m=np.asarray(half, float))


def _table(center_xy=(0.0, 0.0)) -> Box:
    return _box([center_xy[0], center_xy[1], -TABLE_HALF[2]], TABLE_HALF)


def _place(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Object pose putting the mesh's lowest point on z = 0 above the origin; its world bounds."""
    lo, hi = vertices.min(0), vertices.max(0)
    T = np.eye(4)
    T[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]
    return T, lo + T[:3, 3], hi + T[:3, 3]


GAP_M = 0.005
"""Clearance between the object and a neighbour or wall (the paper's bookshelf has about 5 mm)."""


def table(v):
    T, lo, hi = _place(v)
    return T, [_table()]


def wall(v):
    T, lo, hi = _place(v)
    h = hi[2] + 0.15
    return T, [_table(), _box([0.0, hi[1] + GAP_M + 0.01, h / 2], [0.4, 0.01, h / 2])]


def slot(v):
    T, lo, hi = _place(v)
    h = hi[2]
    half = [0.03, (hi[1] - lo[1]) / 2 + 0.02, h / 2]
    left = _box([lo[0] - GAP_M - 0.03, 0.0, h / 2], half)
    right = _box([hi[0] + GAP_M + 0.03, 0.0, h / 2], half)
    return T, [_table(), left, right]


def edge(v):
    """The object overhangs a table edge at x = 0 by a third of its length along x."""
    T, lo, hi = _place(v)
    edge_x = hi[0] - (hi[0] - lo[0]) / 3.0  # the object spans [lo, hi] in x, centred on 0
    return T, [_table(center_xy=(edge_x - TABLE_HALF[0], 0.0))]


def shelf(v):
    T, lo, hi = _place(v)
    clearance = 0.04
    return T, [_table(), _box([0.0, 0.0, hi[2] + clearance + 0.01], [0.4, 0.4, 0.01])]


def lay_flat(v) -> np.ndarray:
    """Rotation (3, 3), object -> world, laying the object on its largest face: its thinnest
    bounding-box axis vertical, its longest along x (ties keep the frame's order)."""
    v = np.asarray(v, float)
    order = np.argsort(v.max(0) - v.min(0), kind="stable")  # thin, middle, long
    R = np.zeros((3, 3))
    R[0, order[2]], R[1, order[1]], R[2, order[0]] = 1.0, 1.0, 1.0
    if np.linalg.det(R) < 0:
        R[1] *= -1.0
    return R


def lying_placed(v, place: Callable):
    """``place`` (one of the upright contexts) applied to the object laid on its largest face."""
    R = lay_flat(v)
    T, boxes = place(np.asarray(v, float) @ R.T)
    turn = np.eye(4)
    turn[:3, :3] = R
    return T @ turn, boxes


def lying(v):
    """On its largest face on the table: a lying box is often too wide to grasp from above."""
    return lying_placed(v, table)


def lying_edge(v):
    """On its largest face, its longest axis over a table edge at x = 0 by a third of that length:
    where a slide over the edge leaves a box or board (the ruler, cardboard and keyboard scenes)."""
    return lying_placed(v, edge)


def free(v):
    """No environment at all: the score function's context-free input (paper Eq. 1, s_n)."""
    T, lo, hi = _place(v)
    return T, []


CONTEXTS: dict[str, Callable] = {"free": free, "table": table, "wall": wall, "slot": slot, "edge": edge, "shelf": shelf,
                                  "lying": lying, "lying_edge": lying_edge}


def make_context(context_id: str, vertices: np.ndarray, parts=None) -> ContextGeometry:
    """Context geometry for an object given its scaled surface vertices (V, 3), object frame.

    ``parts``: the object's convex collision parts (list of (V_k, 3) arrays); when given, the
    object must not start inside an obstacle (more than 1 mm of overlap is an error).
    """
    if context_id not in CONTEXTS:
        raise UnknownNameError("context", context_id, CONTEXTS, field="datagen.contexts")
    # place by everything that collides: convex parts (CoACD hulls) may reach past the surface
    solid = np.vstack([np.asarray(vertices), *[np.asarray(p) for p in (parts or [])]])
    T, boxes = CONTEXTS[context_id](solid)
    if parts is not None:
        from pregrasp.hand.hand_geometry import convex_from_points, signed_distance

        for b in boxes:
            for pv in parts:
                d = signed_distance(convex_from_points(pv), T, b.shape(), b.pose)
                if d < -1e-3:
                    raise StageError(f"context '{context_id}' places the object {-d * 1e3:.1f} mm inside an obstacle")
    return ContextGeometry(context_id=context_id, object_pose=T, boxes=boxes)
