"""A frame at the given finger's contact, in which a generator with ``train.cvae.contact_frame``
takes its condition and gives its fingertips.

The generator does not re-encode the cloud in each grasp's frame (one PointNet++ pass per grasp
costs 50 times the training time); it keeps the object's encoding and adds what the hand needs
from the frame, a depth map of the object seen from the contact (:func:`depth_grid`).

Origin at the thumb (the index finger for the index-only generator), z along the inward surface
normal there, x along the index finger's tangential direction from the thumb (two fingers given)
or else along a direction of the object (its principal axis, or with ``train.cvae.frame_axis: z``
the object frame's z, up in the upright contexts), projected onto the tangent plane. In this frame a grasp
reads the same on every object: the other fingers sit across the object at a depth the depth
map shows directly, and beside the thumb along the surface. In the
object frame the same grasp sits wherever the mesh author put the object, and on an unseen object
the generator answers with positions of objects it has seen.

Ambiguities: the normal comes from the spread of the 16 cloud points nearest the contact and
points towards the cloud's mean; the principal axis takes its sign from the cloud's skew along it
(:func:`train.principal_frame.principal_frame`), and is replaced by a fixed perpendicular of the
normal where it is (nearly) the normal itself. The frame is always a proper rotation. A nearly
round cloud (a sphere or a cube at an even scale) has no steady principal axis: its sign and
direction follow the cloud's sampling, so one grasp takes a different frame from one cloud of the
object to the next, which the object's z does not (the generators' default, README: Models).
"""

from __future__ import annotations

import torch

from train.point_ops import ball_query, gather
from train.principal_frame import principal_frame

NORMAL_NEIGHBOURS = 16


def principal_axis(clouds: torch.Tensor) -> torch.Tensor:
    """(U, 3) float64 the largest-spread axis of each cloud (U, N, 3), signed by its skew: what
    :func:`contact_frames` takes x from with one finger given. One per distinct cloud; callers
    index it per condition rather than decompose the same cloud once per grasp."""
    return principal_frame(clouds[..., :3].double())[1][..., 0]


def _inward_normals(xyz: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """(B, 3) float64 unit normals at points p (B, 3) of clouds xyz (B, N, 3) (both float64): the
    least-spread direction of the nearest cloud points, towards the cloud's mean."""
    nb = gather(xyz, ball_query(xyz, p[:, None], float("inf"), NORMAL_NEIGHBOURS)[:, 0])  # the nearest
    c = nb - nb.mean(1, keepdim=True)
    _, vec = torch.linalg.eigh(c.transpose(1, 2) @ c)
    n = vec[..., 0]
    inward = ((xyz.mean(1) - p) * n).sum(-1, keepdim=True)
    return torch.where(inward < 0, -n, n)


def inward_normals(clouds: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """(B, 3) the inward surface normal that :func:`contact_frames` takes as z, at contacts
    ``points`` (B, 3) of clouds (B, N, 3), in the clouds' dtype."""
    return _inward_normals(clouds[..., :3].double(), points.double()).to(clouds.dtype)


def contact_frames(clouds: torch.Tensor, primary: torch.Tensor, secondary: torch.Tensor | None,
                   axis: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(origin (B, 3), R (B, 3, 3)) for clouds (B, N, 3), contacts ``primary`` (B, 3) (the
    origin) and ``secondary`` (B, 3) or None (the second given finger), and the clouds'
    :func:`principal_axis` (B, 3) (used when ``secondary`` is None): coordinates are
    ``(x - origin) @ R`` (:func:`train.principal_frame.to_frame`); the columns of R are x, y and
    the inward normal."""
    xyz = clouds[..., :3].double()
    p = primary.double()
    n = _inward_normals(xyz, p)
    x0 = axis.double() if secondary is None else secondary.double() - p
    x = x0 - (x0 * n).sum(-1, keepdim=True) * n
    # a fixed perpendicular where the axis (nearly) is the normal: the basis vector least along n
    e = torch.eye(3, dtype=xyz.dtype)[n.abs().argmin(-1)]
    alt = e - (e * n).sum(-1, keepdim=True) * n
    x = torch.where(x.norm(dim=-1, keepdim=True) < 1e-3 * x0.norm(dim=-1, keepdim=True).clamp(min=1e-12), alt, x)
    x = x / x.norm(dim=-1, keepdim=True)
    y = torch.linalg.cross(n, x)
    return primary, torch.stack([x, y, n], -1).to(clouds.dtype)


GRID_CELLS = 7
"""Depth map cells per side, centred on the contact (:func:`depth_grid`)."""
GRID_CELL_M = 0.025
GRID_FEATURES = 3 * GRID_CELLS * GRID_CELLS
DEPTH_SCALE_M = 0.1


def depth_grid(xyz_f: torch.Tensor, cell_m: float = GRID_CELL_M) -> torch.Tensor:
    """(B, GRID_FEATURES) for clouds (B, N, 3) in contact frames: per cell of a GRID_CELLS x
    GRID_CELLS grid of ``cell_m`` cells in the tangent plane, centred on the contact, the
    deepest and the shallowest point along the inward normal (/ DEPTH_SCALE_M) and whether any
    point falls there. The deepest point of the cell under a finger is where it meets the far
    side of the object: a 9 cm block and a 6 cm box read 0.9 and 0.6 whatever their frames."""
    B = xyz_f.shape[0]
    half = GRID_CELLS * cell_m / 2
    ij = torch.floor((xyz_f[..., :2] + half) / cell_m).long()
    inside = ((ij >= 0) & (ij < GRID_CELLS)).all(-1)
    cell = torch.where(inside, ij[..., 0] * GRID_CELLS + ij[..., 1], GRID_CELLS * GRID_CELLS)  # last: outside
    z = xyz_f[..., 2] / DEPTH_SCALE_M
    M = GRID_CELLS * GRID_CELLS + 1
    deep = torch.full((B, M), -1e3, dtype=z.dtype).scatter_reduce(1, cell, z, "amax")
    shallow = torch.full((B, M), 1e3, dtype=z.dtype).scatter_reduce(1, cell, z, "amin")
    occ = torch.zeros(B, M, dtype=z.dtype).scatter_add(1, cell, torch.ones_like(z)) > 0
    occf = occ.to(z.dtype)
    deep, shallow = deep * occf, shallow * occf
    return torch.cat([deep[:, :-1], shallow[:, :-1], occf[:, :-1]], -1)
