"""An object's principal frame: its cloud's mean and principal axes, as a proper rotation.

Why the generator can use it: it sees the object cloud and the fingertips and nothing of the
environment, and a floating-wrist hand grasps a turned object the same way turned, so a grasp
expressed in the principal frame of its cloud is as valid as in the object frame. What the frame
removes is the mesh author's convention: the YCB meshes stand upright with their longest side
mostly along z, a book in a scene lies with its thin side along z. In principal coordinates both
have their longest side along x and their thinnest along z.

Ambiguities and why they do no harm: an axis's sign is taken from the skew of the cloud along it,
and an object whose skew is near zero there is (near) mirror-symmetric about that plane, so either
choice shows the generator (nearly) the same cloud; likewise axes with equal spread (a cylinder's
cross-section, a square book) are fixed arbitrarily only where any choice is a symmetry. The third
axis is the cross product of the first two, so the frame is never a reflection (the hand is a
right hand). Objects close to, but not at, such a symmetry may flip between two clouds of the same
object; that is the cost of this choice.
"""

from __future__ import annotations

import torch


def principal_frame(xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(centre (U, 3), R (U, 3, 3)) for clouds (U, N, 3): the columns of R are the principal axes,
    largest spread first, so principal coordinates are ``(x - centre) @ R`` and back
    ``p @ R.T + centre``; det R = +1."""
    centre = xyz.mean(1)
    d = (xyz - centre[:, None]).double()
    cov = d.transpose(1, 2) @ d / d.shape[1]
    _, vec = torch.linalg.eigh(cov)  # ascending eigenvalues
    axes = vec.flip(-1)  # largest first
    skew = ((d @ axes) ** 3).sum(1)  # (U, 3): make each axis point to the heavier tail
    sign = torch.where(skew < 0, -1.0, 1.0).to(axes.dtype)
    axes = axes * sign[:, None, :]
    axes[..., 2] = torch.linalg.cross(axes[..., 0], axes[..., 1])
    return centre, axes.to(xyz.dtype)


def to_frame(x: torch.Tensor, centre: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """Points x (U, ..., 3) in frames (centre (U, 3), rot (U, 3, 3)) of :func:`principal_frame`."""
    shape = x.shape
    x = x.reshape(shape[0], -1, 3)
    return ((x - centre[:, None]) @ rot).reshape(shape)


def from_frame(p: torch.Tensor, centre: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`to_frame`."""
    shape = p.shape
    p = p.reshape(shape[0], -1, 3)
    return (p @ rot.transpose(1, 2) + centre[:, None]).reshape(shape)
