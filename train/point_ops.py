"""Point-set operations of PointNet++ in plain torch (no custom CUDA ops, so they run on a CPU).

Both operations are deterministic and invariant to the order of the input points (up to exact
distance ties): farthest-point sampling starts from the point farthest from the centroid, and the
ball query takes the ``k`` *nearest* points inside the radius rather than the first ``k`` in
index order, as the original CUDA kernel does.
"""

from __future__ import annotations

import torch


@torch.no_grad()
def farthest_point_sample(xyz: torch.Tensor, m: int) -> torch.Tensor:
    """Indices (B, m) of ``m`` farthest-point samples of clouds ``xyz`` (B, N, 3)."""
    B, N, _ = xyz.shape
    m = min(m, N)
    idx = torch.empty(B, m, dtype=torch.long, device=xyz.device)
    centroid = xyz.mean(1, keepdim=True)
    cur = ((xyz - centroid) ** 2).sum(-1).argmax(1)
    dist = torch.full((B, N), float("inf"), device=xyz.device, dtype=xyz.dtype)
    ar = torch.arange(B, device=xyz.device)
    for i in range(m):
        idx[:, i] = cur
        d = ((xyz - xyz[ar, cur][:, None]) ** 2).sum(-1)
        dist = torch.minimum(dist, d)
        cur = dist.argmax(1)
    return idx


@torch.no_grad()
def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, k: int) -> torch.Tensor:
    """Indices (B, M, k) of the ``k`` nearest points of ``xyz`` (B, N, 3) within ``radius`` of each
    centre (B, M, 3); slots beyond the points found repeat the nearest point."""
    d = torch.cdist(centres, xyz)  # (B, M, N)
    k = min(k, xyz.shape[1])
    dk, ik = torch.topk(d, k, dim=-1, largest=False)  # sorted nearest first
    return torch.where(dk <= radius, ik, ik[..., :1])


def gather(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``points`` (B, N, C) indexed by ``idx`` (B, ...) -> (B, ..., C)."""
    B = points.shape[0]
    flat = idx.reshape(B, -1)
    out = torch.gather(points, 1, flat[..., None].expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])
