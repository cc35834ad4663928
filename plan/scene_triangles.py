"""The triangles a contact path is made of, listed for a person choosing one (``plan.path``,
``pregrasp plan --path``): for each triangle of the object's decimated mesh, where it is and which
way it faces in the scene at the start pose, and whether a fingertip put on its centre would sit
inside an obstacle (the rollout would not place it there)."""

from __future__ import annotations

from plan.contact_graph import placements_clear, triangle_normals
from plan.rollout import BLOCKED_OVERLAP_M


def scene_triangles(scene, tip_radius_m: float) -> list[dict]:
    """One row per triangle of ``scene``'s object mesh (:attr:`graph_faces` order, the ids of
    ``plan.path``): ``id``, ``centre_m`` and ``normal`` in the world frame at the start pose,
    and ``clear``: a fingertip of ``tip_radius_m`` on the centre stays out of every box."""
    tri = scene.triangles
    T = scene.object_pose
    centre = tri.mean(1)
    clear = placements_clear(tri, centre[:, None], T, scene.boxes, tip_radius_m, BLOCKED_OVERLAP_M)[:, 0]
    cw = centre @ T[:3, :3].T + T[:3, 3]
    nw = triangle_normals(tri) @ T[:3, :3].T
    return [{"id": i, "centre_m": [round(float(x), 4) for x in cw[i]], "normal": [round(float(x), 3) for x in nw[i]],
             "clear": bool(clear[i])} for i in range(len(tri))]


__all__ = ["scene_triangles"]
