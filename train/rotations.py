"""Random rigid rotations for data augmentation of the grasp generator.

The generator sees the object cloud and the fingertips in the object frame, and nothing of the
environment. A hand with a floating wrist that grasps an object can grasp it turned by any
rotation, fingertips turned with it, so a grasp rotated with its cloud is as valid a training
example as the original. What the rotation removes is the object frame's convention: the YCB
meshes stand upright on z = 0 with their longest side mostly along z, while a book or a keyboard in
a scene lies with its thin side along z. A generator trained without rotations has only ever seen
each shape in its YCB pose.
"""

from __future__ import annotations

import math

import torch

ROTATION_KINDS = ("none", "z", "so3")
"""``none``: the identity; ``z``: uniform about the object's z axis; ``so3``: uniform over all
rotations (Haar measure)."""


def random_rotation(kind: str, generator: torch.Generator | None = None) -> torch.Tensor:
    """One rotation matrix (3, 3) float32 of the given kind (:data:`ROTATION_KINDS`); a point
    x (3,) maps to ``R @ x``."""
    if kind == "none":
        return torch.eye(3)
    if kind == "z":
        a = float(torch.rand((), generator=generator)) * 2.0 * math.pi
        c, s = math.cos(a), math.sin(a)
        return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if kind == "so3":  # a unit quaternion from a 4-D Gaussian is uniform on S^3, hence Haar on SO(3)
        w, x, y, z = torch.nn.functional.normalize(torch.randn(4, generator=generator), dim=0).tolist()
        return torch.tensor([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])
    raise ValueError(f"unknown rotation kind {kind!r}; expected one of {', '.join(ROTATION_KINDS)}")
