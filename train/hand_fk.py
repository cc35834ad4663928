"""Differentiable fingertip forward kinematics of the hand's fingers, in torch, for a generator
that decodes a hand configuration instead of free fingertip positions (``train.cvae.hand_decoder``).

:mod:`pregrasp.hand.fingertip_kinematics` walks the same tree in numpy for batches; the generator
needs gradients through it, so this module rebuilds the walk with torch operations from that
module's joint table (read from the pinocchio model, so the three cannot drift apart; the tests
check this one against pinocchio). Only the finger joints are walked: the floating base's six
joints (translations x, y, z, then rotations about x, y, z, all with identity placements) are
replaced by a wrist pose (R, t) the generator gives directly, in whatever frame it works in.

Shapes: finger joints ``j`` (..., J) radians, J = nq - 6 in the URDF order after the base;
fingertips (..., 5, 3) metres, thumb..little, in the wrist frame (the frame after the base joints).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from torch import nn

BASE_JOINTS = 6
"""The floating base: wrist_tx, wrist_ty, wrist_tz, wrist_rx, wrist_ry, wrist_rz."""


@dataclass
class HandPose:
    """A decoded hand, leading shape (...): wrist ``rot`` (..., 3, 3) and ``pos`` (..., 3) (frame
    <- wrist, metres), finger ``joints`` (..., J) radians, its ``tips`` (..., 5, 3) metres, all in
    the frame the generator works in."""

    rot: torch.Tensor
    pos: torch.Tensor
    joints: torch.Tensor
    tips: torch.Tensor


class HandFK(nn.Module):
    """Fingertips in the wrist frame for finger joint values; constants are buffers (float32)."""

    def __init__(self, kinematics, lower: np.ndarray, upper: np.ndarray):
        """``kinematics``: a :class:`~pregrasp.hand.fingertip_kinematics.FingertipKinematics`;
        ``lower``/``upper`` (nq,) the joint limits (the base's are ignored)."""
        super().__init__()
        joints = kinematics.joints[BASE_JOINTS:]
        if any(jt.prismatic for jt in joints) or any(jt.parent < BASE_JOINTS - 1 for jt in joints):
            raise ValueError("expected revolute finger joints below a six-joint floating base")
        self.parents = [jt.parent - BASE_JOINTS for jt in joints]  # -1: the wrist
        self.tip_parents = [p - BASE_JOINTS for p in kinematics.tip_parent]
        f = torch.float32
        self.register_buffer("P", torch.as_tensor(kinematics._placement_R[BASE_JOINTS:], dtype=f))
        self.register_buffer("PK", torch.as_tensor(kinematics._PK[BASE_JOINTS:], dtype=f))
        self.register_buffer("PK2", torch.as_tensor(kinematics._PK2[BASE_JOINTS:], dtype=f))
        self.register_buffer("Pt", torch.as_tensor(kinematics._placement_t[BASE_JOINTS:], dtype=f))
        self.register_buffer("tip_t", torch.as_tensor(kinematics.tip_placement[:, :3, 3], dtype=f))
        self.register_buffer("lower", torch.as_tensor(np.asarray(lower)[BASE_JOINTS:], dtype=f))
        self.register_buffer("upper", torch.as_tensor(np.asarray(upper)[BASE_JOINTS:], dtype=f))

    @property
    def n_joints(self) -> int:
        return len(self.parents)

    def joints_from_unit(self, u: torch.Tensor) -> torch.Tensor:
        """Joint values (..., J) inside the limits for unconstrained network outputs (..., J)."""
        return self.lower + (self.upper - self.lower) * torch.sigmoid(u)

    def forward(self, j: torch.Tensor) -> torch.Tensor:
        """Fingertips (..., 5, 3) in the wrist frame for joint values (..., J)."""
        shape = j.shape[:-1]
        j = j.reshape(-1, self.n_joints)
        s, c = torch.sin(j)[..., None, None], torch.cos(j)[..., None, None]
        local = self.P + s * self.PK + (1 - c) * self.PK2  # (B, J, 3, 3) parent <- joint (Rodrigues)
        rot, pos = [], []
        for k, p in enumerate(self.parents):
            if p < 0:
                rot.append(local[:, k])
                pos.append(self.Pt[k].expand(len(j), 3))
            else:
                rot.append(rot[p] @ local[:, k])
                pos.append((rot[p] @ self.Pt[k][:, None])[..., 0] + pos[p])
        tips = torch.stack([(rot[p] @ self.tip_t[f][:, None])[..., 0] + pos[p]
                            for f, p in enumerate(self.tip_parents)], -2)
        return tips.reshape(*shape, len(self.tip_parents), 3)


def rotation_6d(x: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations from (..., 6) network outputs: the first two columns by Gram-Schmidt
    (a continuous parametrisation; Euler angles jump, which a regression cannot follow)."""
    a, b = x[..., :3], x[..., 3:]
    e1 = a / a.norm(dim=-1, keepdim=True).clamp(min=1e-8)
    b = b - (e1 * b).sum(-1, keepdim=True) * e1
    e2 = b / b.norm(dim=-1, keepdim=True).clamp(min=1e-8)
    return torch.stack([e1, e2, torch.linalg.cross(e1, e2)], -1)


def wrist_poses(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (n, 3, 3), t (n, 3)) world <- wrist for hand configurations q (n, nq): the base joints
    are translations then rotations about x, y and z in turn (R = Rx Ry Rz)."""
    q = np.asarray(q, float).reshape(-1, q.shape[-1])
    return Rotation.from_euler("XYZ", q[:, 3:6]).as_matrix(), q[:, :3].copy()


def base_joints(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(n, 6) base joint values for wrist poses R (n, 3, 3), t (n, 3): the inverse of
    :func:`wrist_poses`."""
    return np.concatenate([np.asarray(t, float).reshape(-1, 3),
                           Rotation.from_matrix(np.asarray(R, float).reshape(-1, 3, 3)).as_euler("XYZ")], -1)


def wrist_points(hands: torch.Tensor) -> torch.Tensor:
    """(B, 4, 3) the wrist's origin and the tips of its unit axes for hand rows (B, J + 12):
    finger joints, then the wrist rotation (9, row-major) and position (3) (the layout of
    :func:`hand_rows`). As points, the wrist goes through any change of frame the fingertips
    take (:func:`wrist_pose` reads it back)."""
    rot = hands[:, -12:-3].reshape(-1, 3, 3)
    pos = hands[:, -3:]
    return torch.cat([pos[:, None], pos[:, None] + rot.transpose(1, 2)], 1)


def wrist_pose(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(R (B, 3, 3), t (B, 3)) from :func:`wrist_points` (B, 4, 3), after any rigid change of frame."""
    return (points[:, 1:] - points[:, :1]).transpose(1, 2), points[:, 0]


def hand_rows(hand_q: np.ndarray, object_pose: np.ndarray) -> np.ndarray:
    """(n, J + 12) per certified hand (n, nq) in the world and its object's pose (n, 4, 4) object
    -> world: the finger joints, then the wrist rotation (row-major) and position in the object
    frame."""
    R, t = wrist_poses(hand_q)
    Ro, to = object_pose[:, :3, :3], object_pose[:, :3, 3]
    R_obj = np.swapaxes(Ro, 1, 2) @ R
    t_obj = np.einsum("nji,nj->ni", Ro, t - to)
    return np.concatenate([np.asarray(hand_q, float)[:, BASE_JOINTS:], R_obj.reshape(-1, 9), t_obj], -1)


def hand_rows_from(hand: HandPose, origin: torch.Tensor | None = None, rot: torch.Tensor | None = None) -> torch.Tensor:
    """(B, n, J + 12) :func:`hand_rows` layout for decoded hands of leading shape (B, n), taken out
    of the frames (origin (B, 3), rot (B, 3, 3)) they were decoded in (:func:`rows_from_frame`);
    None: they are in the object frame already."""
    rows = torch.cat([hand.joints, hand.rot.flatten(-2), hand.pos], -1)
    return rows if origin is None else rows_from_frame(rows, origin, rot)


def rows_from_frame(rows: torch.Tensor, origin: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """Hand rows (B, n, J + 12) given in frames (origin (B, 3), rot (B, 3, 3)), coordinates
    ``(x - origin) @ rot`` (:func:`train.principal_frame.to_frame`), in the outer frame."""
    R = rot[:, None] @ rows[..., -12:-3].unflatten(-1, (3, 3))
    t = rows[..., -3:] @ rot.transpose(1, 2) + origin[:, None]
    return torch.cat([rows[..., :-12], R.flatten(-2), t], -1)


def hand_starts(hands: np.ndarray, object_pose: np.ndarray) -> np.ndarray:
    """(K, nq) hand configurations in the world for hand rows (K, J + 12) in the object frame of
    an object at ``object_pose`` (4, 4) object -> world: IK starts from the decoded hands."""
    hands = np.asarray(hands, float).reshape(-1, hands.shape[-1])
    Ro, to = object_pose[:3, :3], object_pose[:3, 3]
    R = Ro @ hands[:, -12:-3].reshape(-1, 3, 3)
    t = hands[:, -3:] @ Ro.T + to
    return np.concatenate([base_joints(R, t), hands[:, :-12]], -1)
