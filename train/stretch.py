"""Random per-axis stretches of the object frame for data augmentation of the grasp generator.

The paper profile trains on 20 objects at five scales each, about a hundred distinct clouds; an
encoder can tell each of them apart and the generator can answer with the hand shape it learned
for that cloud, which on an object it never saw is a guess. Stretching the cloud and the
fingertips together by a few percent per axis turns each training cloud into a continuum of
nearby shapes (a box into boxes of other proportions, a sphere into ellipsoids), with the grasp
on it moved as the surface moves. The stretched grasp is not certified: the hand's own size does
not stretch with it, so the factors stay small (``train.cvae.stretch_augment``, a log-range).
"""

from __future__ import annotations

import torch


def random_stretch(log_range: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """Diagonal matrix (3, 3) float32 with factors exp(u), u uniform in [-log_range, log_range]
    independently per axis; a point x (3,) maps to ``S @ x`` (the object frame's origin fixed).
    ``log_range`` 0 gives the identity."""
    if log_range < 0:
        raise ValueError(f"stretch log-range must be >= 0, got {log_range}")
    u = (2.0 * torch.rand(3, generator=generator) - 1.0) * float(log_range)
    return torch.diag(torch.exp(u))
