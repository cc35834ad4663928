"""An exact, cheap rejection test run before the wrench-closure LP on the closure prior's grasps.

Wrench closure needs force closure: some positive combination of the friction-pyramid edges
must sum to zero force. If one direction ``d`` has ``d . e > 0`` for every edge ``e`` of every
contact, any positive combination has a positive component along ``d`` and cannot vanish, so the
grasp is not in closure. Testing a fixed set of directions (a Fibonacci sphere, plus each
contact's inward normal and their mean) therefore rejects only grasps the LP would also reject;
it never passes one, it only spares the LP the obvious failures.

For a contact with outward normal ``n`` and tangents ``t1``, ``t2`` (the pyramid's, of
:func:`pregrasp.feasibility.grasp_matrix.tangent_basis`) the edges are ``-n + mu (+-t1 +-t2)``, so
the smallest edge component along ``d`` is ``-d.n - mu (|d.t1| + |d.t2|)``: one number per
contact and direction, computed once and shared by every three-finger subset of a grasp.

Why here and not inside :func:`pregrasp.feasibility.wrench_batched.wrench_closure_batched`: that
module's source is part of the dataset's hash (:func:`datagen.generation._code_version`), so any
edit to it recomputes every datagen shard. The planner's closure prior is where almost all
grasps fail: measured on the food-container scene's graph, 5,377 of 909,338 three-finger tests
passed, and the sphere directions rejected 858,274 of them, none that the LP passes.
"""

from __future__ import annotations

import numpy as np

from pregrasp.feasibility.grasp_matrix import tangent_basis

SPHERE_DIRECTIONS = 64
"""Fixed test directions (a Fibonacci sphere): with 64 of them the test rejected 94 % of the
food-container graph's three-finger tests, the normals and their mean alone 38 %."""
CHUNK_ROWS = 4096
"""Grasps tested at once (a few tens of MB of contact-direction products)."""
_EPS = 1e-9


def fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere."""
    g = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * g / n)
    theta = np.pi * (1.0 + 5.0 ** 0.5) * g
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], -1)


_SPHERE = fibonacci_sphere(SPHERE_DIRECTIONS)


def edge_minima(normals: np.ndarray, mu: float) -> np.ndarray:
    """(B, k, D) for outward normals (B, k, 3): per contact and test direction, the smallest
    component of the contact's pyramid edges along the direction (module docstring). The D
    directions: the sphere's, then each contact's inward normal, then their mean."""
    n = np.asarray(normals, float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    t1, t2 = tangent_basis(n)
    own = np.concatenate([-n, -n.mean(1, keepdims=True)], 1)  # (B, k + 1, 3)

    def along(v):  # (B, k, D): v . d for every direction
        fixed = (v.reshape(-1, 3) @ _SPHERE.T).reshape(*v.shape[:2], SPHERE_DIRECTIONS)
        return np.concatenate([fixed, np.einsum("bkx,bdx->bkd", v, own)], -1)

    return -along(n) - mu * (np.abs(along(t1)) + np.abs(along(t2)))


def not_in_force_closure(normals: np.ndarray, mu: float, subsets: list[tuple[int, ...]]) -> np.ndarray:
    """(B, S) bool for outward contact normals (B, k, 3), friction coefficient ``mu`` and S
    subsets of the k contacts: True where a test direction has every pyramid edge of the
    subset's contacts strictly on its positive side, so that subset is certainly not in wrench
    closure (False says nothing)."""
    n = np.asarray(normals, float)
    out = np.zeros((len(n), len(subsets)), bool)
    for s in range(0, len(n), CHUNK_ROWS):
        m = edge_minima(n[s:s + CHUNK_ROWS], mu)
        for j, sub in enumerate(subsets):
            out[s:s + CHUNK_ROWS, j] = (m[:, list(sub)].min(1) > _EPS).any(-1)
    return out
