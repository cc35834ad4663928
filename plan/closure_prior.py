"""The closure prior: the part of a score label the planner can compute exactly and cheaply.

A score label (paper 4.3) is the fraction of P generator completions of a (thumb, index)
condition that pass the whole check: fingertip spacing, wrench closure of some three fingers,
then IK and collisions in the context. The first two need no IK and cost microseconds per
completion, so the planner need not learn them. ``w(p1, p2)`` is the fraction of ``samples``
completions (object frame, projected onto the object's surface samples) that pass spacing and
any-three wrench closure; with ``plan.closure_prior.enabled`` the planner ranks conditions by
``f_theta * w`` instead of ``f_theta`` alone (graph nodes and the MPPI objective).

Why (measured on the sanity scene, a cracker box free on a table, paper-profile models): the 12
best-scored graph nodes scored 0.50-0.99 and every one of their 20 completions failed wrench
closure, while the box's own dataset grasps (label 1.0) scored lower. A learned score trained on a
few thousand labels is confidently wrong off its data, and the planner maximises it, so it finds
exactly those places; ``w`` removes the ones that fail on geometry alone. The context (IK,
collisions, occlusion) is still judged by ``f_theta`` only.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy.spatial import cKDTree

from datagen.cell import MIN_CONTACT_SPACING_M
from pregrasp.config_dict import config_from_dict
from pregrasp.feasibility.wrench_batched import wrench_closure_batched
from train.completion import complete, contact_mask
from train.cvae import INVALID_TOKEN, MODES


@dataclass(frozen=True)
class ClosurePriorConfig:
    """``params.yaml: plan.closure_prior``."""

    enabled: bool = False
    samples: int = 4
    """Generator completions per condition (the label uses P = 20; fewer keep it cheap)."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "ClosurePriorConfig":
        return config_from_dict(cls, d, "plan.closure_prior")


def closure_rate(tips: np.ndarray, active: np.ndarray, pts: np.ndarray, nrm: np.ndarray, tree: cKDTree,
                 wcfg) -> np.ndarray:
    """(B,) fraction of completions ``tips`` (B, S, 5, 3) object frame, ``active`` (5,) contacting
    fingers, that pass spacing and any-three wrench closure once projected onto the surface
    samples ``pts``/``nrm`` (M, 3) (``tree`` over ``pts``)."""
    B, S = tips.shape[:2]
    flat = tips.reshape(-1, 5, 3)
    _, idx = tree.query(flat.reshape(-1, 3))
    idx = idx.reshape(-1, 5)
    c, n = pts[idx], nrm[idx]
    a = np.flatnonzero(active)
    ca = c[:, a]
    gap = np.linalg.norm(ca[:, :, None] - ca[:, None], axis=-1) + np.eye(len(a)) * 1e9
    ok_space = gap.reshape(len(flat), -1).min(1) >= MIN_CONTACT_SPACING_M
    ok = np.zeros(len(flat), bool)
    for trio in combinations(a.tolist(), 3):
        t = list(trio)
        todo = np.flatnonzero(ok_space & ~ok)
        if len(todo) == 0:
            break
        ok[todo[wrench_closure_batched(c[todo][:, t], n[todo][:, t], wcfg).feasible]] = True
    return ok.reshape(B, S).mean(1)


class ClosurePrior:
    """``w`` for conditions (B, 6) (object frame; the invalid token marks an absent finger) of one
    object: its surface samples, the generators (mode -> LitCvae) and their object cloud."""

    def __init__(self, cvae: dict, cloud: np.ndarray, points: np.ndarray, normals: np.ndarray, wcfg,
                 samples: int = 4, seed: int = 0):
        self.cvae, self.cloud, self.wcfg = cvae, np.asarray(cloud, np.float32), wcfg
        self.pts, self.nrm = np.asarray(points, float), np.asarray(normals, float)
        self.tree = cKDTree(self.pts)
        self.samples, self.seed = int(samples), int(seed)

    def __call__(self, conds: np.ndarray) -> np.ndarray:
        # a graph's one-finger queries repeat across the other triangle: each distinct one once
        uniq, inv = np.unique(np.asarray(conds, float).reshape(-1, 6), axis=0, return_inverse=True)
        return self._rates(uniq)[inv.reshape(-1)]

    def _rates(self, conds: np.ndarray) -> np.ndarray:
        c = conds.reshape(-1, 2, 3)
        present = np.all(np.abs(c) < INVALID_TOKEN / 2, axis=-1)
        mode = np.where(present.all(1), MODES.index("both"),
                        np.where(present[:, 0], MODES.index("thumb"), MODES.index("index")))
        out = np.zeros(len(c))
        for m, name in enumerate(MODES):
            rows = np.flatnonzero((mode == m) & present.any(1))
            if len(rows) == 0:
                continue
            tips = complete(self.cvae[name], self.cloud, c[rows, 0].astype(np.float32),
                            c[rows, 1].astype(np.float32), self.samples, self.seed)
            out[rows] = closure_rate(tips, contact_mask(self.cvae[name]), self.pts, self.nrm, self.tree, self.wcfg)
        return out


__all__ = ["ClosurePrior", "ClosurePriorConfig", "closure_rate"]
