"""Scenario manifests: ``manifests/scenarios/<id>.yaml``, one planning problem each.

A scenario names the object (an object manifest id), its per-axis scale and pose, and the static
environment boxes, all in the world frame (z up, metres, angles in degrees as roll-pitch-yaw,
applied as R = Rz(yaw) Ry(pitch) Rx(roll)). ``rest_on_m`` places the object's lowest point at that
height (so a manifest does not need the mesh's origin); without it ``position_m`` is used as is.
Friction is one coefficient for every contact of the scene, the same across scenes unless a
manifest gives a physical reason in its note. Example::

    id: food_container
    object: food_container
    position_m: [0.0, 0.0, 0.0]
    rest_on_m: 0.0
    boxes:
      - {name: table, center_m: [0.0, 0.0, -0.05], size_m: [1.0, 1.0, 0.1]}
    note: box 0.2 x 0.4 x 0.1 on a table.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field, field_validator

from pregrasp.manifest.strict_model import StrictModel

Vec3 = Annotated[tuple[float, float, float], Field(description="x, y, z")]


def rpy_matrix(rpy_deg) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for roll, pitch, yaw in degrees: (3, 3)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", np.asarray(rpy_deg, float), degrees=True).as_matrix()


class BoxSpec(StrictModel):
    """A static box of the environment."""

    name: str
    center_m: Vec3
    size_m: Vec3
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)

    @field_validator("size_m")
    @classmethod
    def _positive(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("every size must be positive")
        return v

    def pose(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(self.rpy_deg)
        T[:3, 3] = self.center_m
        return T


class ScenarioManifest(StrictModel):
    id: str
    object: str = Field(description="object manifest id")
    scale: Vec3 = (1.0, 1.0, 1.0)
    position_m: Vec3
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    rest_on_m: float | None = Field(None, description="put the object's lowest point at this height")
    friction_mu: float = Field(0.5, gt=0)
    boxes: list[BoxSpec] = Field(min_length=1)
    note: str = ""

    @field_validator("scale")
    @classmethod
    def _scale(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("every scale must be positive")
        return v
