"""The CVAE's view of a datagen dataset: per grasp the thumb, index and other fingertips in the
object frame, a cloud-bank index, and a seeded split into train / held-out grasps of training
objects ("seen") / grasps of held-out objects ("unseen")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from train.hand_fk import hand_rows
from train.object_clouds import ObjectBank, scale_key


@dataclass
class GraspSplit:
    clouds: np.ndarray  # (U, N, 3) one cloud per (object, scale)
    cloud_keys: list[str]  # (U,) "object@scale"
    cloud_idx: np.ndarray  # (n,) into clouds
    tips: np.ndarray  # (n, 5, 3) object frame, thumb..little
    split: np.ndarray  # (n,) 'train' | 'seen' | 'unseen'
    hands: np.ndarray | None = None  # (n, J + 12) the certified hands, object frame (train.hand_fk.hand_rows)


def make_split(ds, bank: ObjectBank, n_points: int, holdout_objects: list[str], holdout_fraction: float,
               seed: int) -> GraspSplit:
    """Split a :class:`~datagen.dataset.GraspDataset` (see the module docstring)."""
    keys = [scale_key(o, s) for o, s in zip(ds.object_id, ds.scale)]
    uniq = sorted(set(keys))
    first = {k: keys.index(k) for k in uniq}
    clouds = np.stack([bank.cloud(ds.object_id[first[k]], ds.scale[first[k]], n_points) for k in uniq]) \
        if uniq else np.zeros((0, n_points, 3))
    cloud_idx = np.array([uniq.index(k) for k in keys], dtype=np.int64)
    rng = np.random.default_rng(seed)
    split = np.where(rng.random(len(keys)) < holdout_fraction, "seen", "train").astype("<U6")
    split[np.isin(ds.object_id, list(holdout_objects))] = "unseen"
    return GraspSplit(clouds=clouds, cloud_keys=uniq, cloud_idx=cloud_idx, tips=np.asarray(ds.contacts, float),
                      split=split,
                      hands=hand_rows(np.asarray(ds.hand_q, float), np.asarray(ds.object_pose, float)))
