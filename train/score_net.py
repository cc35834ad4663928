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
"""

from __future__ import annotations

import torch
from torch import nn

from train.cvae import encode_condition
from train.pointnet2 import EncoderConfig, PointNet2Encoder, mlp

LAYOUTS = {"xyz_sdf": (1, True), "xyz": (0, True), "sdf": (1, False)}
"""Encoder input layouts: name -> (feature channels, xyz features)."""
VARIANTS = {"full": ("xyz_sdf", True), "no_sdf": ("xyz", True), "no_shape": ("sdf", True),
            "no_pretrain": ("xyz_sdf", False)}
"""Variant -> (encoder layout, pretrained and frozen)."""


def make_encoder(enc: EncoderConfig, layout: str) -> PointNet2Encoder:
    in_feat, use_xyz = LAYOUTS[layout]
    return PointNet2Encoder(enc, in_feat=in_feat, use_xyz=use_xyz)


class ScoreNet(nn.Module):
    """Clouds (B, N, 4) and conditions (B, 6) -> scores (B,) in [0, 1]."""

    def __init__(self, enc: EncoderConfig, variant: str, hidden: tuple[int, ...] = (512, 512, 256)):
        super().__init__()
        if variant not in VARIANTS:
            raise ValueError(f"unknown score variant {variant!r}; expected one of {sorted(VARIANTS)}")
        self.variant = variant
        self.encoder = make_encoder(enc, VARIANTS[variant][0])
        self.head = mlp([enc.out_dim + 8, *hidden, 1], last_relu=False)

    def features(self, clouds: torch.Tensor) -> torch.Tensor:
        return self.encoder(clouds)

    def logit(self, feat: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """Logits (B,) for cloud features (B, F) and conditions (B, 6)."""
        return self.head(torch.cat([feat, encode_condition(cond)], -1))[..., 0]

    def score(self, feat: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logit(feat, cond))

    def forward(self, clouds: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.score(self.features(clouds), cond)
