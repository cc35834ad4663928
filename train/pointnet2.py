"""PointNet++ encoder (Qi et al. 2017): two set-abstraction levels and a global level.

Input: clouds (B, N, 3 + C), xyz in metres (object frame) followed by C per-point feature
channels (the score function's environment distance). Output: one feature vector (B, F) per
cloud. ``use_xyz=False`` keeps xyz for sampling and grouping only and hides it from the MLPs (the
ablation `no_shape`: the network sees the distance values, not the shape).

With ``centred`` the cloud is first shifted so that its mean is the origin: the encoding no
longer depends on where the object's frame happens to sit (the YCB meshes stand on their z = 0
plane with their origin off-centre, procedural shapes are centred on theirs). The set-abstraction
levels already see only offsets; the global level is where absolute positions entered. Whoever
combines the encoding with positions (conditions, queries, outputs) expresses them relative to
the same centre (:meth:`PointNet2Encoder.centre`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from pregrasp.config_dict import config_from_dict
from train.point_ops import ball_query, farthest_point_sample, gather


def mlp(sizes: list[int], last_relu: bool = True) -> nn.Sequential:
    """Linear layers over the last dimension with ReLU between (and after the last if asked)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if last_relu or i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


@dataclass(frozen=True)
class EncoderConfig:
    """Sizes of the encoder (``params.yaml: train.encoder``)."""

    sa1_centres: int = 128
    sa1_radius_m: float = 0.04
    sa1_neighbours: int = 16
    sa1_mlp: tuple[int, ...] = (32, 32, 64)
    sa2_centres: int = 32
    sa2_radius_m: float = 0.08
    sa2_neighbours: int = 16
    sa2_mlp: tuple[int, ...] = (64, 64, 128)
    global_mlp: tuple[int, ...] = (128, 256)
    centred: bool = False
    """Encode the cloud relative to its mean (module docstring)."""
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict | None) -> "EncoderConfig":
        return config_from_dict(cls, d, "train.encoder")

    @property
    def out_dim(self) -> int:
        return self.global_mlp[-1]


class SetAbstraction(nn.Module):
    """Sample ``centres`` points, group ``neighbours`` within ``radius`` of each, shared MLP, max pool."""

    def __init__(self, in_feat: int, sizes: tuple[int, ...], centres: int, radius: float, neighbours: int,
                 use_xyz: bool):
        super().__init__()
        self.centres, self.radius, self.neighbours, self.use_xyz = centres, radius, neighbours, use_xyz
        self.mlp = mlp([in_feat + (3 if use_xyz else 0), *sizes])

    def group(self, xyz: torch.Tensor, feat: torch.Tensor | None, shared: tuple | None = None):
        """(new_xyz (B, M, 3), grouped input (B, M, k, D)) for clouds xyz (B, N, 3), feat (B, N, C).

        ``shared``: (rep (U,), inv (B,)) from :func:`distinct_rows`: sampling and grouping depend
        on xyz alone, so they run on the distinct clouds ``xyz[rep]`` only and are handed to
        every cloud ``b`` from ``inv[b]``."""
        src = xyz if shared is None else xyz[shared[0]]
        new_xyz = gather(src, farthest_point_sample(src, self.centres))
        idx = ball_query(src, new_xyz, self.radius, self.neighbours)
        if shared is not None:
            new_xyz, idx = new_xyz[shared[1]], idx[shared[1]]
        parts = []
        if self.use_xyz:
            parts.append((gather(xyz, idx) - new_xyz[:, :, None]) / self.radius)
        if feat is not None:
            parts.append(gather(feat, idx))
        return new_xyz, torch.cat(parts, -1)

    def forward(self, xyz: torch.Tensor, feat: torch.Tensor | None, shared: tuple | None = None):
        new_xyz, grouped = self.group(xyz, feat, shared)
        return new_xyz, self.mlp(grouped).max(dim=2).values


def distinct_rows(xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
    """(rep (U,), inv (B,)): for clouds xyz (B, N, 3), the first of each distinct cloud and which
    distinct cloud each one is (``xyz[rep[inv]]`` equals ``xyz``); None when all are distinct.

    The planner's clouds of one MPPI iteration come from a hundred-odd object poses but share
    their points wherever the same points are occluded (the score's distance channel differs,
    xyz does not): 3-8 distinct point sets among 120-128 clouds on the food container, 12-13
    among 129 on the keyboard. Farthest-point sampling and the ball query were then half of the
    encoder's time, computed again for every copy."""
    if len(xyz) < 2:
        return None
    u, inv = torch.unique(xyz.reshape(len(xyz), -1), dim=0, return_inverse=True)
    U = len(u)
    if U == len(xyz):
        return None
    rep = torch.full((U,), len(xyz), dtype=torch.long).scatter_reduce_(0, inv, torch.arange(len(xyz)), "amin")
    return rep, inv


class PointNet2Encoder(nn.Module):
    """Clouds (B, N, 3 + in_feat) -> features (B, cfg.out_dim)."""

    def __init__(self, cfg: EncoderConfig, in_feat: int = 0, use_xyz: bool = True):
        super().__init__()
        if in_feat == 0 and not use_xyz:
            raise ValueError("the encoder needs xyz features or at least one feature channel")
        self.cfg, self.in_feat, self.use_xyz = cfg, in_feat, use_xyz
        self.sa1 = SetAbstraction(in_feat, cfg.sa1_mlp, cfg.sa1_centres, cfg.sa1_radius_m, cfg.sa1_neighbours,
                                  use_xyz)
        self.sa2 = SetAbstraction(cfg.sa1_mlp[-1], cfg.sa2_mlp, cfg.sa2_centres, cfg.sa2_radius_m,
                                  cfg.sa2_neighbours, use_xyz)
        self.glob = mlp([cfg.sa2_mlp[-1] + (3 if use_xyz else 0), *cfg.global_mlp])

    def centre(self, cloud: torch.Tensor) -> torch.Tensor:
        """(B, 3) origin of the frame the encoding of clouds (B, N, 3 + C) is in: the mean of the
        cloud with ``centred``, else zeros (the object frame)."""
        xyz = cloud[..., :3]
        return xyz.mean(1) if self.cfg.centred else torch.zeros(len(xyz), 3, dtype=xyz.dtype)

    def forward(self, cloud: torch.Tensor) -> torch.Tensor:
        xyz = cloud[..., :3] - self.centre(cloud)[:, None]
        feat = cloud[..., 3:3 + self.in_feat] if self.in_feat else None
        shared = distinct_rows(xyz)  # the second level's centres are the first's: copies stay copies
        xyz1, f1 = self.sa1(xyz, feat, shared)
        xyz2, f2 = self.sa2(xyz1, f1, shared)
        g = torch.cat([xyz2, f2], -1) if self.use_xyz else f2
        return self.glob(g).max(dim=1).values
