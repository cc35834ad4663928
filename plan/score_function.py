"""The trained score function f_theta as the planner uses it: clouds built from a scene at an
object pose (environment distance recomputed, occluded points removed, paper Eq. 1 and 3), one
encoding per cloud, many conditions per encoding."""

from __future__ import annotations

import numpy as np
import torch

from train.clouds import context_cloud
from train.cvae import INVALID_TOKEN


class ScoreFunction:
    """Wraps a trained :class:`~train.lit_score.LitScore` (see :func:`train.checkpoint.load_model`).

    ``reach_m``: when given, a condition with both thumb and index placed farther apart than this
    scores 0. The network is trained on objects of at most about 25 cm, so on the larger scene
    objects (a 45 cm keyboard) it extrapolates and can rank thumb-index pairs 60 cm apart high,
    which no hand can span and no completion can turn into a grasp (measured on the paper-profile
    runs: chosen pairs 25-61 cm apart against at most 11 cm in the dataset). The gate applies the
    one thing the data says for certain about such pairs.
    """

    def __init__(self, model, n_points: int, seed: int = 0, reach_m: float | None = None, prior=None):
        self.model, self.n_points, self.seed = model.eval(), int(n_points), int(seed)
        self.reach_m = reach_m
        self.prior = prior
        """Optional factor ``conds (B, 6) -> (B,)`` every score is multiplied by (the closure prior,
        :mod:`plan.closure_prior`); set per scene with :meth:`with_prior`."""

    def with_prior(self, prior) -> "ScoreFunction":
        """This score function with ``prior`` (None: none) multiplied into its scores."""
        return ScoreFunction(self.model, self.n_points, self.seed, self.reach_m, prior)

    def prior_of(self, conds: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        """(B,) the prior factor of conditions (B, 6), with the object at ``poses`` ((4, 4) or
        (B, 4, 4) object -> world; None: context-free); ones without a prior."""
        return np.ones(len(conds)) if self.prior is None else np.asarray(self.prior(conds, poses), float)

    def cloud(self, points_obj: np.ndarray, object_pose: np.ndarray | None, box_poses=None, box_half=None
              ) -> np.ndarray:
        """(N, 4) input cloud: in context (pose and boxes given) or context-free (``object_pose`` None)."""
        return context_cloud(points_obj, object_pose, box_poses, box_half, self.n_points, self.seed)

    @torch.no_grad()
    def features(self, clouds: np.ndarray) -> torch.Tensor:
        """Encodings (C, F) of clouds (C, N, 4)."""
        return self.model.net.features(torch.as_tensor(np.asarray(clouds), dtype=torch.float32))

    @torch.no_grad()
    def scores(self, feat: torch.Tensor, conds: np.ndarray, chunk: int = 8192, with_prior: bool = True,
               poses: np.ndarray | None = None) -> np.ndarray:
        """Scores (B,) for one encoding (F,) or per-row encodings (B, F) and conditions (B, 6),
        times the prior (in context at the object poses ``poses``, see :meth:`prior_of`) unless
        ``with_prior`` is False."""
        c = torch.as_tensor(np.asarray(conds), dtype=torch.float32)
        out = []
        for i in range(0, len(c), chunk):
            cc = c[i:i + chunk]
            out.append(self.model.net.score(feat if feat.dim() == 1 else feat[i:i + chunk], cc))
        res = torch.cat(out).double().numpy() if out else np.zeros(0)
        if self.reach_m is not None and len(res):
            cn = np.asarray(conds, float)
            both = (cn[:, 0] < INVALID_TOKEN / 2) & (cn[:, 3] < INVALID_TOKEN / 2)
            res = np.where(both & (np.linalg.norm(cn[:, :3] - cn[:, 3:], axis=1) > self.reach_m), 0.0, res)
        if with_prior and self.prior is not None and len(res):
            res = res * self.prior_of(conds, poses)
        return res
