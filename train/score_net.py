"""The score function f_theta (paper Section 4.3, Figure 4): a PointNet++ encoding of the object
cloud with its environment-distance channel, concatenated with the thumb and index positions
(or invalid tokens), then an MLP to a score in [0, 1].

Variants (the ablation of paper Table 3):

=============  ===================  ==========================================
variant        encoder input        encoder
=============  ===================  ==========================================
``full``       xyz + distance       pretrained (``pretrain_encoder``), frozen
``no_sdf``     xyz                  pretrained on its own input, frozen
``no_shape``   distance only        pretrained on its own input, frozen
``no_pretrain`` xyz + distance      random init, trained with the head
=============  ===================  ==========================================

``no_shape`` still uses xyz to sample and group points (PointNet++ needs neighbourhoods) but
no MLP sees a coordinate: the features are built from distance values alone.

Contact-local features (``train.score.local``, off by default; not in the paper): the paper
feeds the MLP one global encoding and the raw fingertip positions, so the network must infer from
a 256-number shape code whether a thumb-index pair sits on opposing faces, near an edge or next
to an obstacle. With a few thousand labels it does not (measured: see the training note). With
``local`` on, each given fingertip also gets a small PointNet over the cloud points within
``radius_m`` of it (their offsets, as the variant's layout allows, and their environment
distance), and the head sees the thumb-index offset too. This module trains with the head, also
when the encoder is frozen. ``features`` then returns the global encoding followed by the
flattened cloud, so the planner's one-encoding-many-conditions calls stay as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from pregrasp.config_dict import config_from_dict
from train.cvae import POSITION_SCALE_M, centre_condition, encode_condition, given
from train.point_ops import ball_query, gather
from train.pointnet2 import EncoderConfig, PointNet2Encoder, mlp

LAYOUTS = {"xyz_sdf": (1, True), "xyz": (0, True), "sdf": (1, False)}
"""Encoder input layouts: name -> (feature channels, xyz features)."""
VARIANTS = {"full": ("xyz_sdf", True), "no_sdf": ("xyz", True), "no_shape": ("sdf", True),
            "no_pretrain": ("xyz_sdf", False)}
"""Variant -> (encoder layout, pretrained and frozen)."""


@dataclass(frozen=True)
class LocalConfig:
    """``params.yaml: train.score.local``: the contact-local features (module docstring)."""

    enabled: bool = False
    radius_m: float = 0.03
    neighbours: int = 16
    mlp: tuple[int, ...] = (32, 64)

    @classmethod
    def from_dict(cls, d: dict | None) -> "LocalConfig":
        return config_from_dict(cls, d, "train.score.local")


class ContactLocal(nn.Module):
    """Per given fingertip, a max-pooled MLP over the cloud points within ``radius_m`` of it:
    clouds (B, N, 4) and conditions (B, 6) -> (B, 2 * mlp[-1] + 4); an absent finger's part is
    zeros. The last four numbers: thumb minus index (scaled like the positions the head sees) and
    its length, zeros unless both fingers are given."""

    def __init__(self, cfg: LocalConfig, layout: str):
        super().__init__()
        in_feat, use_xyz = LAYOUTS[layout]
        self.cfg, self.in_feat, self.use_xyz = cfg, in_feat, use_xyz
        self.mlp = mlp([in_feat + (3 if use_xyz else 0), *cfg.mlp])
        self.out_dim = 2 * cfg.mlp[-1] + 4

    def tip_features(self, clouds: torch.Tensor, tips: torch.Tensor) -> torch.Tensor:
        """(B, T, C): the pooled MLP over the points of clouds (B, N, 4) near each of tips (B, T, 3)."""
        xyz = clouds[..., :3]
        idx = ball_query(xyz, tips, self.cfg.radius_m, self.cfg.neighbours)  # (B, T, k)
        parts = []
        if self.use_xyz:
            parts.append((gather(xyz, idx) - tips[:, :, None]) / self.cfg.radius_m)
        if self.in_feat:
            parts.append(gather(clouds[..., 3:3 + self.in_feat], idx))
        return self.mlp(torch.cat(parts, -1)).max(dim=2).values

    def forward(self, clouds: torch.Tensor, cond: torch.Tensor, one_cloud: bool = False) -> torch.Tensor:
        """``one_cloud``: every row's cloud is the same (clouds (1, N, 4)); each distinct fingertip
        position is then grouped once. The contact graph asks 15 queries of every pair of its
        triangles, five placements per triangle: on the food container's 48 triangles 34,560
        conditions with 240 distinct fingertips (this module took 5.0 of the graph's 13.0 s)."""
        tips = cond.reshape(-1, 2, 3)
        present = given(cond)[..., 0]  # (B, 2)
        safe = torch.where(present[..., None], tips, torch.zeros_like(tips))
        if one_cloud:
            u, inv = torch.unique(safe.reshape(-1, 3), dim=0, return_inverse=True)
            f = self.tip_features(clouds.expand(len(u), -1, -1), u[:, None])[:, 0][inv].reshape(len(safe), 2, -1)
        else:
            f = self.tip_features(clouds, safe)
        f = f * present[..., None]  # (B, 2, C)
        both = present.all(-1, keepdim=True).to(cond.dtype)
        d = (safe[:, 0] - safe[:, 1]) / POSITION_SCALE_M * both
        return torch.cat([f.reshape(len(f), -1), d, d.norm(dim=-1, keepdim=True)], -1)


def make_encoder(enc: EncoderConfig, layout: str) -> PointNet2Encoder:
    in_feat, use_xyz = LAYOUTS[layout]
    return PointNet2Encoder(enc, in_feat=in_feat, use_xyz=use_xyz)


class ScoreNet(nn.Module):
    """Clouds (B, N, 4) and conditions (B, 6) -> scores (B,) in [0, 1]."""

    def __init__(self, enc: EncoderConfig, variant: str, hidden: tuple[int, ...] = (512, 512, 256),
                 local: LocalConfig = LocalConfig()):
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"unknown score variant {variant!r}; expected one of {sorted(VARIANTS)}")
        self.variant, self.enc_dim = variant, enc.out_dim
        self.encoder = make_encoder(enc, VARIANTS[variant][0])
        self.local = ContactLocal(local, VARIANTS[variant][0]) if local.enabled else None
        extra = self.local.out_dim if self.local is not None else 0
        self.head = mlp([enc.out_dim + 8 + extra, *hidden, 1], last_relu=False)

    def features(self, clouds: torch.Tensor) -> torch.Tensor:
        """(B, F + 3) for clouds (B, N, 4): the encoding, then the centre of the encoder's frame
        (the cloud's mean with a centred encoder, else zeros); with contact-local features the
        flattened cloud follows (B, F + 3 + 4 N), for :meth:`logit` to group around the fingertips."""
        parts = [self.encoder(clouds), self.encoder.centre(clouds)]
        if self.local is not None:
            parts.append(clouds.reshape(len(clouds), -1))
        return torch.cat(parts, -1)

    def logit(self, feat: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """Logits (B,) for cloud features (from :meth:`features`): (B, D), or (D,) for one cloud
        and every condition, and conditions (B, 6), object frame."""
        one = feat.dim() == 1
        rows = feat.expand(len(cond), -1) if one else feat
        g, centre = rows[:, :self.enc_dim], rows[:, self.enc_dim:self.enc_dim + 3]
        parts = [g, encode_condition(centre_condition(cond, centre))]
        if self.local is not None:
            cloud = (feat[None] if one else feat)[:, self.enc_dim + 3:]
            parts.append(self.local(cloud.reshape(len(cloud), -1, 4), cond, one_cloud=one))
        return self.head(torch.cat(parts, -1))[..., 0]

    def score(self, feat: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logit(feat, cond))

    def forward(self, clouds: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.score(self.features(clouds), cond)
