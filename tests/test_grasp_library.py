"""The grasp library's warm starts: the k nearest grasps, found without sorting the library."""

from __future__ import annotations

import numpy as np

from datagen.grasp_library import GraspLibrary, _first_k


def test_first_k_is_the_head_of_the_stable_sort_with_ties_and_nans():
    rng = np.random.default_rng(0)
    for _ in range(200):
        d = rng.integers(0, 6, size=int(rng.integers(1, 40))).astype(float)  # many ties
        if rng.random() < 0.3:
            d[rng.integers(len(d), size=3)] = np.nan
        k = int(rng.integers(1, 45))
        assert np.array_equal(_first_k(d, k), np.argsort(d, kind="stable")[:k])


def test_warm_starts_repeat_exactly_across_masks_and_objects():
    """Queries with the per-mask arrays kept give what a fresh library gives, and pick the grasps
    nearest by the library's rule (mean distance of the centred contacts over the contacting
    fingers, other objects 1 cm farther), ties by order."""
    rng = np.random.default_rng(1)
    n = 300
    contacts = rng.normal(0, 0.05, (n, 5, 3))
    q = np.concatenate([rng.normal(0, 0.1, (n, 6)), rng.normal(0, 0.3, (n, 16))], 1)
    poses = np.repeat(np.eye(4)[None], n, 0)
    ids = np.where(rng.random(n) < 0.5, "a", "b")
    kept = GraspLibrary(contacts, q, poses, ids)
    for i in range(30):
        a = rng.random(5) < 0.7
        a[:2] = True
        c = rng.normal(0, 0.05, (5, 3))
        T = np.eye(4)
        T[:3, 3] = rng.normal(size=3)
        oid = ("a", "b", None)[i % 3]
        fresh = GraspLibrary(contacts, q, poses, ids).warm_starts(c, a, T, 6, oid)
        assert np.array_equal(kept.warm_starts(c, a, T, 6, oid), fresh)
        assert fresh.shape == (6, 22)
        sub = (contacts - contacts.mean(1, keepdims=True))[:, a]
        d = np.linalg.norm(sub - sub.mean(1, keepdims=True) - (c[a] - c[a].mean(0)), axis=-1).mean(1)
        if oid is not None:
            d = d + np.where(ids == oid, 0.0, 0.01)
        assert np.array_equal(fresh[:, 6:], q[np.argsort(d, kind="stable")[:6], 6:])
