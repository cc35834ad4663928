"""Object clouds for training and inference, one per (object, scale), from the processed-object
cache (the same processing parameters as datagen, so the same surface samples)."""

from __future__ import annotations

import numpy as np

from pregrasp.geometry.processed_object import ProcessedObject, ProcessingConfig, process_object
from pregrasp.manifest.object_registry import ObjectRegistry
from train.clouds import object_cloud


def scale_key(object_id: str, scale) -> str:
    return f"{object_id}@{'-'.join(f'{float(v):.3f}' for v in np.asarray(scale).ravel())}"


class ObjectBank:
    """Processed objects by (object id, scale), loaded once each."""

    def __init__(self, params: dict, manifests_root=None):
        self.cfg = ProcessingConfig.from_dict(params.get("processing"))
        self.reg = ObjectRegistry(manifests_root)
        self._objs: dict[str, ProcessedObject] = {}

    def get(self, object_id: str, scale) -> ProcessedObject:
        k = scale_key(object_id, scale)
        if k not in self._objs:
            self._objs[k] = process_object(self.reg.get(object_id), np.asarray(scale, float), self.cfg,
                                           manifest_path=self.reg.path(object_id))
        return self._objs[k]

    def cloud(self, object_id: str, scale, n: int, seed: int = 0) -> np.ndarray:
        """(n, 3) object-frame surface points of the scaled object."""
        return object_cloud(self.get(object_id, scale).points, n, seed)
