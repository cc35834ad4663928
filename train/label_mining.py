"""Hard-negative conditions for the score labels: where a trained score function is most confident.

Why: the planner maximises f_theta (graph nodes by their score, then MPPI on Eq. 3), so it goes
exactly where the network over-estimates most. Measured on the paper profile (a foam brick on a
table, graspable where it stands): the 12 best-scored graph nodes and the 8 best of 20,000 random
surface pairs scored 0.86-0.89, above the brick's own dataset pairs (0.75), and every one of them
had label 0 (no completion passes the check). The first round of labels cannot correct this: its
conditions are dataset pairs (labels near 0.5) and uniform random pairs (labels near 0, and
nearly all of them obviously wrong: fingers 1 cm apart, or on faces no hand spans), so nothing
teaches the network about the plausible-looking pairs it ranks highest.

A mining round therefore labels, per cell, the ``per_cell`` conditions a given score function
ranks highest among ``candidates`` random ones (random surface points a pad can touch, random
modes), in the cell's own context: the same CVAE completions and check as every other label. The
score function is then retrained on both label sets (``pregrasp train score --labels A B``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pregrasp.config_dict import config_from_dict
from pregrasp.geometry.environment_distance import box_arrays
from train.clouds import context_cloud
from train.cvae import INVALID_TOKEN, MODES


@dataclass(frozen=True)
class MiningConfig:
    """``train.mining``: one round of hard-negative conditions per label cell."""

    per_cell: int = 6
    """Conditions labelled per cell: the highest-scored distinct candidates of each mode in turn
    (thumb, index, both), so every mode's own false positives are corrected. Measured with one
    ranking over all modes: 82 % of the picks were two-finger conditions, and the retrained score
    function then scored a cracker box's dataset grasps (label 1.0) at 0.04 while one-finger
    conditions kept 0.36, so the planner turned to one-finger contacts, whose completions fail."""
    candidates: int = 4096
    """Random conditions scored per cell to pick them from."""
    variant: str = "full"
    """Score variant whose confidence is mined (the planner's ``plan.score_variant``)."""
    min_spacing_m: float = 0.01
    """Picked conditions differ from each other by at least this much (thumb or index), metres."""
    balanced: bool = True
    """Take the modes in turn (see ``per_cell``); false: one ranking over all modes."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "MiningConfig":
        return config_from_dict(cls, d, "train.mining")


def random_conditions(pts: np.ndarray, eligible: np.ndarray, n: int, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` random (mode (n,), thumb (n, 3), index (n, 3)) on surface samples ``pts[eligible]``
    (object frame); the absent finger of a one-finger mode is the invalid token."""
    modes = rng.integers(len(MODES), size=n)
    thumb, index = (pts[eligible[rng.integers(len(eligible), size=n)]].copy() for _ in range(2))
    thumb[modes == MODES.index("index")] = INVALID_TOKEN
    index[modes == MODES.index("thumb")] = INVALID_TOKEN
    return modes, thumb, index


@torch.no_grad()
def mine_conditions(score_model, points_obj: np.ndarray, cell, cloud_points: int, cfg: MiningConfig,
                    rng: np.random.Generator, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(modes (k,), thumb (k, 3), index (k, 3), scores (k,)) of the ``cfg.per_cell`` random
    conditions ``score_model`` (a LitScore) ranks highest in ``cell`` (a PreparedCell: its surface
    samples ``pts``, pose ``T`` and boxes), object frame, taken from each mode in turn (the
    best of each mode first), those of one mode at least ``min_spacing_m`` apart."""
    eligible = np.flatnonzero(cell.clear_of_obstacles)
    if len(eligible) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    modes, thumb, index = random_conditions(cell.pts, eligible, cfg.candidates, rng)
    cloud = context_cloud(points_obj, cell.T, *box_arrays(cell.ctx.boxes), cloud_points, seed)
    net = score_model.net
    feat = net.features(torch.as_tensor(cloud[None], dtype=torch.float32))
    cond = torch.as_tensor(np.concatenate([thumb, index], 1), dtype=torch.float32)
    s = net.score(feat.expand(len(cond), -1), cond).double().numpy()
    order = [int(i) for i in np.argsort(-s, kind="stable")]
    ranked = [[i for i in order if modes[i] == m] for m in range(len(MODES))] if cfg.balanced else [order]
    picked: list[int] = []
    while len(picked) < cfg.per_cell and any(ranked):
        for queue in ranked:  # one pick per mode in turn (or from the one ranking)
            while queue and len(picked) < cfg.per_cell:
                i = queue.pop(0)
                if all(modes[j] != modes[i] or max(np.abs(thumb[i] - thumb[j]).max(), np.abs(index[i] - index[j]).max())
                       >= cfg.min_spacing_m for j in picked):
                    picked.append(i)
                    break
    p = np.asarray(picked, np.int64)
    return modes[p], thumb[p], index[p], s[p]
