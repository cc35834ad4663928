"""Grasp completion with a trained CVAE, certified by the datagen check in the grasp's context.

For a condition (thumb and/or index fingertip, object frame) the matching generator samples P
completions; each is projected onto the object surface and checked (see
:mod:`datagen.grasp_check`): the contacting fingers (thumb-only: thumb, middle, ring, little;
index-only: index, middle, ring, little; both: all five) must be in wrench closure and reachable
by the hand without collision in the context.
"""

from __future__ import annotations

import numpy as np
import torch

from datagen.cell import PreparedCell
from datagen.grasp_check import check_grasps

ACTIVE = {"thumb": np.array([1, 0, 1, 1, 1], bool), "index": np.array([0, 1, 1, 1, 1], bool),
          "both": np.ones(5, bool)}
"""The contacting fingers of a completed grasp, per generator mode."""


def complete(model, cloud: np.ndarray, thumb: np.ndarray, index: np.ndarray, n: int, seed: int) -> np.ndarray:
    """(B, n, 5, 3) completions from ``model`` (a LitCvae) for conditions thumb, index (B, 3)."""
    g = torch.Generator().manual_seed(int(seed))
    out = model.complete(torch.as_tensor(cloud), torch.as_tensor(thumb), torch.as_tensor(index), n, g)
    return out.double().numpy()


def feasible_completions(model, cell: PreparedCell, cloud: np.ndarray, thumb: np.ndarray, index: np.ndarray,
                         n: int, seed: int, library=None, restarts: int = 8) -> np.ndarray:
    """(B, n) bool: which of ``n`` sampled completions per condition pass the check in ``cell``."""
    tips = complete(model, cloud, thumb, index, n, seed)
    B = len(tips)
    active = np.broadcast_to(ACTIVE[model.mode], (B * n, 5))
    tips = tips.reshape(B * n, 5, 3).copy()
    tips[~active] = 0.0  # the token of an absent finger is no position
    res = check_grasps(cell, tips, active, restarts=restarts, seed=seed, library=library)
    return res.feasible.reshape(B, n)


def dataset_cell(ds_manifest: dict, cell_key: str, params: dict, manifests_root=None) -> PreparedCell:
    """The datagen cell ``cell_key`` rebuilt with its own seed (so its surface samples, and hence
    the projection of fingertips, are the ones its grasps were certified on)."""
    row = next((r for r in ds_manifest["cells"] if r["cell_key"] == cell_key), None)
    if row is None:
        raise KeyError(cell_key)
    return PreparedCell(row["object_id"], row["context_id"], row["scale"], row["seed"], params, manifests_root)
