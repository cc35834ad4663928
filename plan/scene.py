"""A scenario made concrete: the processed object at its world pose among its boxes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pregrasp.errors import ManifestError
from pregrasp.geometry.processed_object import ProcessedObject, ProcessingConfig, process_object
from pregrasp.hand.hand_geometry import Box
from pregrasp.manifest.object_registry import ObjectRegistry
from pregrasp.manifest.scenario_manifest import ScenarioManifest, rpy_matrix
from pregrasp.manifest.scenario_registry import load_scenario

OVERLAP_TOLERANCE_M = 1e-3


@dataclass
class Scene:
    path: Path
    manifest: ScenarioManifest
    obj: ProcessedObject
    object_pose: np.ndarray  # (4, 4) object -> world at the start
    boxes: list[Box]

    @property
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) the object's contact-graph mesh as triangles, object frame, metres (the order
        of :attr:`~pregrasp.geometry.processed_object.ProcessedObject.graph_faces`: the ids of a
        contact path's triangles)."""
        return self.obj.graph_vertices[self.obj.graph_faces]

    @property
    def box_poses(self) -> np.ndarray:
        return np.stack([b.pose for b in self.boxes])

    @property
    def box_half_extents(self) -> np.ndarray:
        return np.stack([b.half_extents_m for b in self.boxes])


def load_scene(ref: str | Path, params: dict, manifests_root: Path | None = None, scale=None) -> Scene:
    """The scenario ``ref`` (name or path) with its object processed and placed. ``scale``: optional
    per-axis factors (3,) in the object frame, multiplied with the manifest's own ``scale`` (the
    object still rests on ``rest_on_m``). Raises ManifestError / UnknownNameError naming the file
    and field for bad manifests, an unknown object, or an object that starts inside a box."""
    path, m = load_scenario(ref, manifests_root)
    if scale is not None:
        m = m.model_copy(update={"scale": tuple(float(a) * float(b) for a, b in zip(m.scale, scale))})
    reg = ObjectRegistry(manifests_root)
    if m.object not in reg.ids():
        from pregrasp.errors import UnknownNameError

        raise UnknownNameError("object", m.object, reg.ids(), path=path, field="object")
    obj = process_object(reg.get(m.object), np.asarray(m.scale, float),
                         ProcessingConfig.from_dict(params.get("processing")), manifest_path=reg.path(m.object))
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(m.rpy_deg)
    T[:3, 3] = m.position_m
    solid = np.vstack([obj.vertices, *[v for v, _ in obj.parts]])
    if m.rest_on_m is not None:
        T[2, 3] += m.rest_on_m - (solid @ T[:3, :3].T + T[:3, 3])[:, 2].min()
    boxes = [Box(pose=b.pose(), half_extents_m=np.asarray(b.size_m, float) / 2) for b in m.boxes]
    for i, depth in enumerate(box_overlaps(obj, T, boxes)):
        if depth > OVERLAP_TOLERANCE_M:
            raise ManifestError(f"the object starts {depth * 1e3:.1f} mm inside box '{m.boxes[i].name}'",
                                path=path, field=f"boxes[{i}]")
    return Scene(path=path, manifest=m, obj=obj, object_pose=T, boxes=boxes)


def box_overlaps(obj: ProcessedObject, pose: np.ndarray, boxes) -> np.ndarray:
    """(len(boxes),) metres, >= 0: how deep the object's collision parts at ``pose`` (4, 4) reach
    into each box (0 where clear)."""
    from pregrasp.hand.hand_geometry import convex_from_points, signed_distance

    parts = [convex_from_points(pv) for pv, _ in obj.parts]
    return np.array([max([0.0] + [-signed_distance(c, pose, b.shape(), b.pose) for c in parts]) for b in boxes])
