"""Tangential jitter of the given fingers, a training-time regularizer of the grasp generator.

The dataset's perturbation walk moves a few fingers at a time, so many training grasps of a cell
share one thumb (or index) contact to the millimetre: the generator can learn a lookup from that
exact contact to its grasps, which on a new contact, of a known object or an unseen one, answers
with a neighbour's grasp. Moving the given finger(s) along the surface by a few millimetres each
time a grasp is drawn (the fingers to predict left where they are) asks for a completion that
holds over a patch of contacts instead. The move is in the tangent plane of the cloud at the
contact (the normal as :func:`train.contact_frame.inward_normals` estimates it), so the finger
stays on the surface to first order, as the given fingers of the evaluation and the planner are.
"""

from __future__ import annotations

import torch

from train.contact_frame import inward_normals


def jitter_given(clouds: torch.Tensor, tips: torch.Tensor, fingers: tuple[int, ...], sigma_m: float,
                 generator: torch.Generator | None = None) -> torch.Tensor:
    """Fingertips (B, 5, 3) with ``fingers`` (of thumb 0 and index 1) each moved by Gaussian noise
    of ``sigma_m`` metres per axis projected onto the tangent plane of its cloud (B, N, 3) at the
    finger; the other fingers unchanged. Object frame, metres; ``sigma_m`` 0 returns ``tips``."""
    if sigma_m <= 0 or not fingers:
        return tips
    out = tips.clone()
    for f in fingers:
        n = inward_normals(clouds, tips[:, f])
        e = torch.randn(tips[:, f].shape, generator=generator, dtype=tips.dtype) * float(sigma_m)
        out[:, f] = tips[:, f] + e - (e * n).sum(-1, keepdim=True) * n
    return out
