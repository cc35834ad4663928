"""Where a proposed fingertip lands on a cell's object, and whether a pad may press there.

The check of grasps proposed from outside the dataset (:mod:`datagen.grasp_check`) projects each
contacting fingertip onto the object's surface first. Two ways (:data:`PROJECTIONS`): onto the
closest point of the mesh, or onto the nearest of the cell's random surface samples. Kept out of
:mod:`datagen.cell`, whose source is part of the dataset's hash (:func:`datagen.generation._code_version`):
nothing here changes what a datagen cell contains.
"""

from __future__ import annotations

import hashlib

import numpy as np
import trimesh

from datagen.cell import CONTACT_CLEARANCE_M, PreparedCell, clear_of_boxes, pad_clear_of_boxes

PROJECTIONS = ("mesh", "samples")
"""Where a proposed fingertip lands on the object (``train.completion_check.projection``).

``mesh``: the closest point of the object's mesh, with its triangle's outward normal; a function
of the fingertip alone. ``samples``: the nearest of the cell's dense random surface samples
(:data:`datagen.cell.SURFACE_SAMPLES`), with its triangle's normal. Measured on the sanity
cracker box (a final state whose thumb sits on the box's rounded bottom edge): with ``samples``
the thumb's normal came out 2 to 34 degrees below the horizontal depending only on the cell's
sampling seed, and its 20 completions passed 0 of 20 under five of eight seeds and 11 to 19 of
20 under the other three; the check of one grasp should not depend on a random draw. A dataset
grasp, whose contacts are samples, lands on itself either way.

At an edge of the mesh the closest point is on the edge and the normal is that of one of its
triangles (trimesh's choice, the same every time), not a blend of the two."""


CLEAR_EDGE_M = 0.004
"""Longest triangle edge of the clear part of the mesh (:class:`CellSurface`): a fingertip moved
off an occluded face lands within about this of the clear region's true border."""


def contact_rule(cell: PreparedCell) -> str:
    """The rule (:data:`datagen.cell.CONTACT_RULES`) the cell judged its samples by: every
    :class:`~datagen.cell.PreparedCell` records its own; a stand-in without the attribute is
    taken to use ``distance``."""
    return getattr(cell, "contact_rule", "distance")


def pressable(points_w: np.ndarray, normals_w: np.ndarray, boxes, rule: str) -> np.ndarray:
    """(N,) True where a pad may press world surface points (N, 3) with outward normals (N, 3)
    among ``boxes`` under ``rule`` (:data:`datagen.cell.CONTACT_RULES`): the rule
    :class:`PreparedCell` applies to its samples, for any points (the closure prior's too)."""
    if rule == "pad":
        return pad_clear_of_boxes(points_w, normals_w, boxes, CONTACT_CLEARANCE_M)
    return clear_of_boxes(points_w, boxes, CONTACT_CLEARANCE_M)


def clear_at(cell: PreparedCell, points_obj: np.ndarray, normals_obj: np.ndarray) -> np.ndarray:
    """(N,) :func:`pressable` for object-frame points and normals (N, 3) in the cell's context."""
    return pressable(cell.to_world(points_obj), cell.to_world(normals_obj, vec=True), cell.ctx.boxes,
                     contact_rule(cell))


class ObjectMesh:
    """One object's mesh (object frame) for exact projection, and the mesh cut to
    :data:`CLEAR_EDGE_M`: what a :class:`CellSurface` needs that does not depend on the cell's
    pose. ``PreparedCell.obj.mesh`` builds a new Trimesh on every access, and trimesh its
    query structures on the first query of each: on a 16k-triangle YCB mesh the tree and the
    cut took about 0.5 s of a planner's 1.1 s completion check (the keyboard), for every final
    pose of the same object. Kept per mesh (:func:`object_mesh`), the same arrays and the same
    trimesh calls give the same projections."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.mesh = trimesh.Trimesh(vertices, faces, process=False)
        self.normals = np.asarray(self.mesh.face_normals, float)
        v, f, parent = trimesh.remesh.subdivide_to_size(self.mesh.vertices, self.mesh.faces, CLEAR_EDGE_M,
                                                        max_iter=20, return_index=True)
        self.cut_vertices, self.cut_faces, self.cut_parent = np.asarray(v, float), np.asarray(f), np.asarray(parent)
        for a in (self.cut_vertices, self.cut_faces, self.cut_parent):
            a.flags.writeable = False


_MESHES_KEPT = 4
_OBJECT_MESHES: dict[bytes, ObjectMesh] = {}


def object_mesh(obj) -> ObjectMesh:
    """The :class:`ObjectMesh` of a processed object, built once per distinct mesh in this
    process (keyed by its vertices and faces; the :data:`_MESHES_KEPT` latest are kept)."""
    v, f = np.ascontiguousarray(obj.vertices, float), np.ascontiguousarray(obj.faces, np.int64)
    key = hashlib.sha1(np.asarray(v.shape + f.shape).tobytes() + v.tobytes() + f.tobytes()).digest()
    m = _OBJECT_MESHES.get(key)
    if m is None:
        if len(_OBJECT_MESHES) >= _MESHES_KEPT:
            del _OBJECT_MESHES[next(iter(_OBJECT_MESHES))]
        m = _OBJECT_MESHES[key] = ObjectMesh(v, f)
    return m


class CellSurface:
    """A cell's mesh for exact projection (the object's :class:`ObjectMesh`), and the part of it
    a pad may press."""

    def __init__(self, cell: PreparedCell):
        if not np.array_equal(clear_at(cell, cell.pts, cell.nrm), cell.clear_of_obstacles):
            raise ValueError("the cell's samples were judged by another contact rule than "
                             f"{contact_rule(cell)!r}: set cell.contact_rule")
        om = object_mesh(cell.obj)
        self.mesh, self.normals = om.mesh, om.normals
        # the clear part: triangles of the mesh cut to CLEAR_EDGE_M whose three corners are clear
        # (a procedural box's side is two triangles with corners on the table; cut, the side's
        # clear band above the table is kept)
        v, f, parent = om.cut_vertices, om.cut_faces, om.cut_parent
        nf = self.normals[parent]
        if contact_rule(cell) == "distance":  # a function of the point alone: each corner judged once
            ok = clear_at(cell, v, np.zeros_like(v))[f].all(1)
        else:  # the pad rule also reads the normal, which is each face's own
            ok = clear_at(cell, v[f].reshape(-1, 3), np.repeat(nf, 3, axis=0)).reshape(-1, 3).all(1)
        self.clear_normals = nf[ok]
        self.clear_mesh = trimesh.Trimesh(v, f[ok], process=False) if ok.any() else None


def cell_surface(cell: PreparedCell) -> CellSurface:
    """The cell's :class:`CellSurface`, built on first use."""
    s = cell.__dict__.get("_surface")
    if s is None:
        s = cell._surface = CellSurface(cell)
    return s


def project(cell: PreparedCell, points_obj: np.ndarray, exposed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Nearest surface samples of object-frame points (..., 3): (indices (...), distances (...)).
    ``exposed``: only among the samples clear of obstacles (a face lying on the table is no
    candidate; :attr:`PreparedCell.exposed`)."""
    pts = np.asarray(points_obj, float)
    if exposed and cell.exposed is not None:  # with nothing exposed, the nearest (occluded) sample
        tree, ok = cell.exposed
        d, j = tree.query(pts.reshape(-1, 3))
        idx = ok[j]
    else:
        d, idx = cell.tree.query(pts.reshape(-1, 3))
    return idx.reshape(pts.shape[:-1]), d.reshape(pts.shape[:-1])


def project_to_mesh(cell: PreparedCell, points_obj: np.ndarray, exposed: bool = False
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of the object's mesh to object-frame points (N, 3): (points (N, 3), outward
    normals (N, 3), clear (N,) bool: a pad may press there, :func:`clear_at`).

    ``exposed``: a point whose closest mesh point is not clear (a face lying on the table) moves
    to the closest point of the clear part of the mesh (:class:`CellSurface`); where even
    that is not clear (a triangle's inside can come nearer a box than its corners), to the
    nearest clear surface sample. With no clear sample nothing moves (every contact occluded)."""
    pts = np.asarray(points_obj, float).reshape(-1, 3)
    if len(pts) == 0:
        return pts.copy(), pts.copy(), np.zeros(0, bool)
    surf = cell_surface(cell)
    # trimesh's exact query (about 0.2 ms a point on a 16k-triangle YCB mesh): a small share of a
    # completion's IK, and not worth a hand-written bounding-volume tree
    c, _, tri = trimesh.proximity.closest_point(surf.mesh, pts)
    n = surf.normals[tri]
    clear = clear_at(cell, c, n)
    if exposed and cell.exposed is not None and not clear.all():
        hid = np.flatnonzero(~clear)
        if surf.clear_mesh is not None:
            c2, _, t2 = trimesh.proximity.closest_point(surf.clear_mesh, pts[hid])
            n2 = surf.clear_normals[t2]
            c[hid], n[hid], clear[hid] = c2, n2, clear_at(cell, c2, n2)
            hid = hid[~clear[hid]]
        if len(hid):
            j, _ = project(cell, pts[hid], exposed=True)
            c[hid], n[hid], clear[hid] = cell.pts[j], cell.nrm[j], cell.clear_of_obstacles[j]
    return c, n, clear


def projected_contacts(cell: PreparedCell, tips: np.ndarray, active: np.ndarray, exposed: bool = False,
                       projection: str = "mesh") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fingertips (K, 5, 3) object frame projected onto the object (:data:`PROJECTIONS`), the
    ``active`` (K, 5) ones only: (contacts (K, 5, 3), outward normals (K, 5, 3), clear (K, 5) bool);
    inactive fingers get zeros and count as clear."""
    if projection not in PROJECTIONS:
        raise ValueError(f"projection must be one of {PROJECTIONS}, got {projection!r}")
    tips = np.asarray(tips, float).reshape(-1, 5, 3)
    active = np.broadcast_to(np.asarray(active, bool), tips.shape[:2])
    K = len(tips)
    c, n, clear = np.zeros((K, 5, 3)), np.zeros((K, 5, 3)), np.ones((K, 5), bool)
    if projection == "mesh":
        c[active], n[active], clear[active] = project_to_mesh(cell, tips[active], exposed)
    else:
        idx, _ = project(cell, tips[active], exposed)
        c[active], n[active], clear[active] = cell.pts[idx], cell.nrm[idx], cell.clear_of_obstacles[idx]
    return c, n, clear


__all__ = ["PROJECTIONS", "CellSurface", "ObjectMesh", "cell_surface", "clear_at", "contact_rule", "object_mesh",
           "pressable", "project", "project_to_mesh", "projected_contacts"]
