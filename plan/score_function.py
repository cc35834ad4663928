"""The trained score function f_theta as the planner uses it: clouds built from a scene at an
object pose (environment distance recomputed, occluded points removed, paper Eq. 1 and 3), one
encoding per cloud, many conditions per encoding."""

from __future__ import annotations

import numpy as np
import torch

from train.clouds import context_cloud


class ScoreFunction:
    """Wraps a trained :class:`~train.lit_score.LitScore` (see :func:`train.checkpoint.load_model`)."""

    def __init__(self, model, n_points: int, seed: int = 0):
        self.model, self.n_points, self.seed = model.eval(), int(n_points), int(seed)

    def cloud(self, points_obj: np.ndarray, object_pose: np.ndarray | None, box_poses=None, box_half=None
              ) -> np.ndarray:
        """(N, 4) input cloud: in context (pose and boxes given) or context-free (``object_pose`` None)."""
        return context_cloud(points_obj, object_pose, box_poses, box_half, self.n_points, self.seed)

    @torch.no_grad()
    def features(self, clouds: np.ndarray) -> torch.Tensor:
        """Encodings (C, F) of clouds (C, N, 4)."""
        return self.model.net.features(torch.as_tensor(np.asarray(clouds), dtype=torch.float32))

    @torch.no_grad()
    def scores(self, feat: torch.Tensor, conds: np.ndarray, chunk: int = 65536) -> np.ndarray:
        """Scores (B,) for one encoding (F,) or per-row encodings (B, F) and conditions (B, 6)."""
        c = torch.as_tensor(np.asarray(conds), dtype=torch.float32)
        out = []
        for i in range(0, len(c), chunk):
            cc = c[i:i + chunk]
            f = feat.expand(len(cc), -1) if feat.dim() == 1 else feat[i:i + chunk]
            out.append(self.model.net.score(f, cc))
        return torch.cat(out).double().numpy() if out else np.zeros(0)
