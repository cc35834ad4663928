"""Batched fingertip forward kinematics and Jacobians, vectorized over configurations.

Pinocchio evaluates one configuration per call; from Python that costs tens of microseconds
each, which dominates when datagen or IK evaluates thousands of hands at once. This module walks
the same kinematic tree (read from the pinocchio model, so the two cannot drift apart) with numpy
over a batch; the tests check it against pinocchio to 1e-9 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_ALIGNED = {"X": 0, "Y": 1, "Z": 2}


@dataclass(frozen=True)
class _Joint:
    parent: int  # index into the joint list, -1 for the root
    placement: np.ndarray  # (4, 4) parent joint frame <- this joint frame at q = 0
    axis: np.ndarray  # (3,) unit axis in this joint's frame
    prismatic: bool


class FingertipKinematics:
    """Fingertip positions, orientations and Jacobians for a batch of hand configurations.

    Shapes: ``q`` (B, nq) in the pinocchio joint order; positions (B, F, 3) metres, world frame;
    rotations (B, F, 3, 3) world <- fingertip frame (z = pad outward normal); Jacobians
    (B, F, 3, nq), d position / d q, world frame.
    """

    def __init__(self, pin_model, frame_names: list[str]):
        self.nq = pin_model.nq
        self.frame_names = list(frame_names)
        self.joints: list[_Joint] = []
        for i in range(1, pin_model.njoints):
            jm = pin_model.joints[i]
            short = jm.shortname()
            if jm.nq != 1:
                raise ValueError(f"joint '{pin_model.names[i]}' has nq={jm.nq}; only 1-DoF joints supported")
            if short.startswith("JointModelR") or short.startswith("JointModelP"):
                prismatic = short.startswith("JointModelP")
                if short.endswith("Unaligned"):
                    axis = np.asarray(jm.extract().axis, float)
                else:
                    axis = np.eye(3)[_ALIGNED[short[-1]]]
            else:
                raise ValueError(f"unsupported joint type {short}")
            self.joints.append(_Joint(pin_model.parents[i] - 1, pin_model.jointPlacements[i].homogeneous,
                                      axis / np.linalg.norm(axis), prismatic))
        self._parents = [jt.parent for jt in self.joints]
        self._axis_table = np.stack([jt.axis for jt in self.joints])  # (nj, 3)
        self._prismatic = np.array([jt.prismatic for jt in self.joints])  # (nj,)
        self._placement_R = np.stack([jt.placement[:3, :3] for jt in self.joints])
        self._placement_t = np.stack([jt.placement[:3, 3] for jt in self.joints])
        # Rodrigues, R(a) = I + sin(a) K + (1 - cos(a)) K^2 with K the axis' cross-product matrix,
        # premultiplied by the placement: parent <- joint = P + sin(a) PK + (1 - cos(a)) PK^2,
        # three array operations per batch instead of nine entries and a 3x3 product (the
        # forward kinematics is a third of the IK's time)
        K = np.zeros((len(self.joints), 3, 3))
        x, y, z = self._axis_table.T
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -z, y, -x
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = z, -y, x
        K[self._prismatic] = 0.0
        self._PK = self._placement_R @ K
        self._PK2 = self._placement_R @ K @ K
        slide = (self._placement_R @ self._axis_table[..., None])[..., 0]  # parent-frame axis per unit of q
        self._P_axis = np.where(self._prismatic[:, None], slide, 0.0)
        self.tip_parent = []
        self.tip_placement = []
        for name in frame_names:
            f = pin_model.frames[pin_model.getFrameId(name)]
            self.tip_parent.append(f.parentJoint - 1)
            self.tip_placement.append(f.placement.homogeneous)
        self.tip_placement = np.stack(self.tip_placement)
        # joints that move each tip: walk up the tree
        self.tip_chain = []
        for j in self.tip_parent:
            chain = []
            while j >= 0:
                chain.append(j)
                j = self.joints[j].parent
            self.tip_chain.append(chain[::-1])

        # Levels of the tree (joints at the same depth), so that one array operation composes
        # the five fingers' joints at a depth together: 11 steps instead of 28 for the hand.
        depth = []
        for jt in self.joints:
            depth.append(0 if jt.parent < 0 else depth[jt.parent] + 1)
        self._levels = []
        for d in range(max(depth) + 1):
            js = np.flatnonzero(np.asarray(depth) == d)
            ps = np.asarray([self._parents[j] for j in js])
            # a single joint (the floating wrist's chain) is indexed by a slice: no copies
            self._levels.append((slice(js[0], js[0] + 1) if len(js) == 1 else js,
                                 None if d == 0 else (slice(ps[0], ps[0] + 1) if len(ps) == 1 else ps)))
        self._tip_R = self.tip_placement[:, :3, :3]
        self._tip_t = self.tip_placement[:, :3, 3]
        # (finger, joint) pairs where the joint moves the tip (revolute, prismatic), and where
        # their entries go in the flattened (5 positions + 5 pad normals) x 3 by nq Jacobian of
        # :meth:`pad_jacobian`; joint index == q index
        F, nq = len(self.tip_chain), self.nq
        pairs = [(f, j) for f, ch in enumerate(self.tip_chain) for j in ch]
        rev = np.array([(f, j) for f, j in pairs if not self._prismatic[j]])
        pri = np.array([(f, j) for f, j in pairs if self._prismatic[j]]).reshape(-1, 2)
        c3 = np.arange(3)
        self._pj_rev = (rev[:, 0], rev[:, 1])
        self._pj_pri = (pri[:, 0], pri[:, 1])
        self._pj_rev_pos = ((3 * rev[:, 0, None] + c3) * nq + rev[:, 1, None]).ravel()
        self._pj_rev_ori = ((3 * (F + rev[:, 0, None]) + c3) * nq + rev[:, 1, None]).ravel()
        self._pj_pri_pos = ((3 * pri[:, 0, None] + c3) * nq + pri[:, 1, None]).ravel()

    def _frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World <- joint frames (after the joint's own motion), joint-major so that each joint's
        batch is one contiguous block: rotations (nj, B, 3, 3) and origins (nj, B, 3)."""
        q = np.atleast_2d(np.asarray(q, float))
        qT = q.T[..., None, None]  # (nj, B, 1, 1)
        MR = self._placement_R[:, None] + np.sin(qT) * self._PK[:, None] + (1.0 - np.cos(qT)) * self._PK2[:, None]
        Mt = self._placement_t[:, None, :] + q.T[..., None] * self._P_axis[:, None, :]  # (nj, B, 3)
        WR = np.empty_like(MR)
        Wt = np.empty_like(Mt)
        for js, ps in self._levels:
            if ps is None:
                WR[js], Wt[js] = MR[js], Mt[js]
            else:
                PRw = WR[ps]
                WR[js] = PRw @ MR[js]
                Wt[js] = (PRw @ Mt[js, ..., None])[..., 0] + Wt[ps]
        return WR, Wt

    def joint_frames(self, q: np.ndarray) -> np.ndarray:
        """(B, nj, 4, 4) world <- joint frames (after the joint's own motion)."""
        WR, Wt = self._frames(q)
        out = np.zeros((WR.shape[1], WR.shape[0], 4, 4))
        out[..., :3, :3] = np.swapaxes(WR, 0, 1)
        out[..., :3, 3] = np.swapaxes(Wt, 0, 1)
        out[..., 3, 3] = 1.0
        return out

    def _tips_fm(self, WR: np.ndarray, Wt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip positions (F, B, 3) and rotations (F, B, 3, 3), finger-major, from
        joint-major frames."""
        R = WR[self.tip_parent]  # (F, B, 3, 3)
        p = (R @ self._tip_t[:, None, :, None])[..., 0] + Wt[self.tip_parent]
        return p, R @ self._tip_R[:, None]

    def _tips(self, WR: np.ndarray, Wt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip positions (B, F, 3) and rotations (B, F, 3, 3) from joint-major frames."""
        p, R = self._tips_fm(WR, Wt)
        return np.swapaxes(p, 0, 1), np.swapaxes(R, 0, 1)

    def _tip_axes(self, q: np.ndarray):
        """Finger-major tip positions (F, B, 3) and rotations (F, B, 3, 3), joint-major world
        axes (nj, B, 3) and origins (nj, B, 3): what both Jacobians are made of."""
        WR, o = self._frames(q)
        p, R = self._tips_fm(WR, o)
        return p, R, (WR @ self._axis_table[:, None, :, None])[..., 0], o

    def pad_jacobian(self, q: np.ndarray, weight: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the fingertip IK needs in one pass: positions (B, F, 3), rotations (B, F, 3, 3)
        and the stacked Jacobian (B, 6F, nq) of the tip positions (rows 3f..3f+2, metres per
        joint unit) over ``weight`` times the pads' outward normals z (rows 3(F+f)..; d z / d q_j
        = omega_j x z), world frame. Equal to assembling it from :meth:`full_jacobians`; written
        out because the IK spends a third of its time here and the (finger, joint) pairs that
        are not zero are a fifth of the Jacobian."""
        p, R, a, o = self._tip_axes(q)
        F, B = p.shape[:2]
        fr, jr = self._pj_rev
        ar = a[jr]  # (P, B, 3)
        J = np.zeros((B, 6 * F * self.nq))
        J[:, self._pj_rev_pos] = np.swapaxes(cross3(ar, p[fr] - o[jr]), 0, 1).reshape(B, -1)
        J[:, self._pj_rev_ori] = np.swapaxes(weight * cross3(ar, R[fr][..., :, 2]), 0, 1).reshape(B, -1)
        if len(self._pj_pri[1]):
            J[:, self._pj_pri_pos] = np.swapaxes(a[self._pj_pri[1]], 0, 1).reshape(B, -1)
        return np.swapaxes(p, 0, 1), np.swapaxes(R, 0, 1), J.reshape(B, 6 * F, self.nq)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip positions (B, F, 3) and rotations (B, F, 3, 3) in the world frame."""
        return self._tips(*self._frames(q))

    def jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (B, F, 3) and positional Jacobians (B, F, 3, nq), world frame."""
        p, _, jp, _ = self.full_jacobians(q)
        return p, jp

    def full_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positions (B, F, 3), rotations (B, F, 3, 3), positional Jacobians (B, F, 3, nq) and
        angular Jacobians (B, F, 3, nq) (world-frame angular velocity per joint velocity)."""
        p, R, a, o = self._tip_axes(q)
        F, B = p.shape[:2]
        jp = np.zeros((B, F, 3, self.nq))
        jw = np.zeros((B, F, 3, self.nq))
        (fr, jr), (fp, jpr) = self._pj_rev, self._pj_pri
        jw[:, fr, :, jr] = a[jr]  # split advanced indices: the (P, B, 3) slots come first
        jp[:, fr, :, jr] = cross3(a[jr], p[fr] - o[jr])
        jp[:, fp, :, jpr] = a[jpr]
        return np.swapaxes(p, 0, 1), np.swapaxes(R, 0, 1), jp, jw


def cross3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (a few times faster than np.cross on small arrays)."""
    return np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
                     u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                     u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], axis=-1)
