"""The trained score function f_theta as the planner uses it: clouds built from a scene at an
object pose (environment distance recomputed, occluded points removed, paper Eq. 1 and 3), one
encoding per cloud, many conditions per encoding."""

from __future__ import annotations

import numpy as np
import torch

from train.clouds import context_cloud
from train.cvae import INVALID_TOKEN

NET = "score_net"
"""The name a :class:`~plan.rollout_worlds.RolloutWorlds` keeps the score network under."""
SPLIT_MIN_CLOUDS = 8
"""Fewer clouds than this (the contact graph's two) are encoded in this process alone."""
SPLIT_MIN_CLOUDS_PER_SET = 4
"""A batch is dealt out only when its clouds share their points: at least this many clouds per
distinct point set. Measured on the batches of one MPPI run (three repeats, one process
on two threads against the batch dealt over two processes on one thread each): the food
container (3-7 sets among 120-128 clouds) 4.36 s against 2.85 s, the keyboard (12-13 among 129)
5.08 s against 3.51 s, but the plate (14-72 among 31-115) 3.74 s against 4.10 s: there the
encoder samples and groups most clouds on their own, and that part did not get faster dealt out."""


@torch.no_grad()
def encode(clouds: np.ndarray, net, threads: int | None) -> np.ndarray:
    """Encodings (C, F) float32 of clouds (C, N, 4) by ``net`` (a score network), on ``threads``
    torch threads (None: as set); module-level, for :meth:`ScoreFunction.features` to send."""
    before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(int(threads))
    try:
        return net.features(torch.from_numpy(np.ascontiguousarray(clouds, dtype=np.float32))).numpy()
    finally:
        torch.set_num_threads(before)


def clouds_at(object_poses: np.ndarray, points_obj: np.ndarray, box_poses, box_half, n: int, seed: int
              ) -> np.ndarray:
    """(P, n, 4) :func:`~train.clouds.context_cloud` at each object pose (P, 4, 4); module-level, for
    :meth:`ScoreFunction.clouds` to send."""
    out = np.empty((len(object_poses), n, 4))
    for i, T in enumerate(object_poses):
        out[i] = context_cloud(points_obj, T, box_poses, box_half, n, seed)
    return out


class ScoreFunction:
    """Wraps a trained :class:`~train.lit_score.LitScore` (see :func:`train.checkpoint.load_model`).

    ``reach_m``: when given, a condition with both thumb and index placed farther apart than this
    scores 0. The network is trained on objects of at most about 25 cm, so on the larger scene
    objects (a 45 cm keyboard) it extrapolates and can rank thumb-index pairs 60 cm apart high,
    which no hand can span and no completion can turn into a grasp (measured on the paper-profile
    runs: chosen pairs 25-61 cm apart against at most 11 cm in the dataset). The gate applies the
    one thing the data says for certain about such pairs.
    """

    def __init__(self, model, n_points: int, seed: int = 0, reach_m: float | None = None, prior=None,
                 split=None):
        self.model, self.n_points, self.seed = model.eval(), int(n_points), int(seed)
        self.reach_m = reach_m
        self.prior = prior
        """Optional factor ``conds (B, 6) -> (B,)`` every score is multiplied by (the closure prior,
        :mod:`plan.closure_prior`); set per scene with :meth:`with_prior`."""
        self.split = split
        """None, or a :meth:`plan.rollout_worlds.RolloutWorlds.split_rows` whose processes keep this
        model's network as :data:`NET` and encode a share of each batch of clouds."""

    def with_prior(self, prior, split=None) -> "ScoreFunction":
        """This score function with ``prior`` (None: none) multiplied into its scores, and its
        clouds encoded over ``split``'s processes (None: here)."""
        return ScoreFunction(self.model, self.n_points, self.seed, self.reach_m, prior, split)

    def prior_of(self, conds: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        """(B,) the prior factor of conditions (B, 6), with the object at ``poses`` ((4, 4) or
        (B, 4, 4) object -> world; None: context-free); ones without a prior."""
        return np.ones(len(conds)) if self.prior is None else np.asarray(self.prior(conds, poses), float)

    def cloud(self, points_obj: np.ndarray, object_pose: np.ndarray | None, box_poses=None, box_half=None
              ) -> np.ndarray:
        """(N, 4) input cloud: in context (pose and boxes given) or context-free (``object_pose`` None)."""
        return context_cloud(points_obj, object_pose, box_poses, box_half, self.n_points, self.seed)

    def clouds(self, points_obj: np.ndarray, object_poses: np.ndarray, box_poses, box_half) -> np.ndarray:
        """(P, N, 4) the in-context :meth:`cloud` at each of the object poses (P, 4, 4), dealt out
        among ``split``'s processes (each pose's cloud on its own)."""
        poses = np.asarray(object_poses, float).reshape(-1, 4, 4)
        args = (np.asarray(points_obj, np.float64), box_poses, box_half, self.n_points, self.seed)
        if self.split is None:
            return clouds_at(poses, *args)
        return self.split(clouds_at, (poses,), args, min_rows=SPLIT_MIN_CLOUDS)

    def features(self, clouds: np.ndarray) -> torch.Tensor:
        """Encodings (C, F) of clouds (C, N, 4); with ``split``, the clouds dealt out among its
        processes, each encoding its share on one thread, where they share their points (see
        :data:`SPLIT_MIN_CLOUDS_PER_SET`): the encoder is the largest part of MPPI's scoring, and
        torch's two threads on one batch ran it 1.3x faster than one thread, where two processes
        on half the batch each are about twice as fast (measured on 128 clouds of the food
        container: 0.47 s on two threads, 0.62 s on one, 0.25 s for half on one). A cloud's
        encoding does not depend on the others in its batch (tested)."""
        x = np.ascontiguousarray(clouds, dtype=np.float32)
        if self.split is None or len(x) < SPLIT_MIN_CLOUDS:
            return torch.from_numpy(encode(x, self.model.net, threads=None))
        from plan.rollout_worlds import Kept
        from train.pointnet2 import distinct_rows

        # the encoder's own grouping of copies: numpy's row-wise unique sorted the 6 KB rows and
        # took 30-50 ms a batch (measured on 128 clouds of the food container), this about 1 ms
        shared = distinct_rows(torch.from_numpy(x[..., :3]))
        sets = len(x) if shared is None else len(shared[0])
        if len(x) < SPLIT_MIN_CLOUDS_PER_SET * sets:
            return torch.from_numpy(encode(x, self.model.net, threads=None))
        return torch.from_numpy(self.split(encode, (x,), (Kept(NET), 1)))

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
