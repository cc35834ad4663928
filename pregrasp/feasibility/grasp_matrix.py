"""Contact frames, friction-pyramid edges and the grasp matrix shared by the wrench tests.

Conventions: contact points ``p`` (B, n, 3) and outward unit surface normals ``normals``
(B, n, 3), object frame, metres. A contact force ``f`` pushes into the object:
``-f . n >= f_min`` and ``|f . t_j| <= mu (-f . n)`` for two orthonormal tangents ``t_1, t_2``
(the four-sided pyramid of Section 3).

Torques are taken about the contacts' centroid and divided by the largest centroid distance.
For the zero-wrench test this changes nothing (with zero net force the reference point is
irrelevant, and scaling the torque rows keeps the zero set), but it puts forces and torques on
one numerical scale, so one tolerance works for a marker and a keyboard alike.
"""

from __future__ import annotations

import numpy as np


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (..., 3) orthogonal to each unit normal (..., 3) and to each other.

    The convention (the pyramid's orientation depends on it, so every check shares it):
    ``t1 = normalize(n x e)`` with ``e = x`` unless ``|n_x| >= 0.9`` (then ``e = y``), ``t2 = n x t1``.
    """
    n = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    ref = np.where(np.abs(n[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = np.cross(n, ref)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def normalized_lever_arms(points: np.ndarray) -> np.ndarray:
    """Contact positions (B, n, 3) relative to their centroid, divided by the largest distance."""
    r = points - points.mean(axis=-2, keepdims=True)
    scale = np.linalg.norm(r, axis=-1).max(axis=-1)[..., None, None]
    return r / np.maximum(scale, 1e-9)


def grasp_matrix(points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """(B, 6, 3n) map from stacked contact forces to the net (force, normalized torque)."""
    return wrench_map(normalized_lever_arms(points))


def wrench_map(r: np.ndarray) -> np.ndarray:
    """(B, 6, 3n) map from stacked contact forces to the net (force, torque) for lever arms
    ``r`` (B, n, 3) from the torques' reference point (scaled as the caller wants them)."""
    B, n, _ = r.shape
    G = np.zeros((B, 6, 3 * n))
    for i in range(n):
        G[:, :3, 3 * i:3 * i + 3] = np.eye(3)
        x, y, z = r[:, i, 0], r[:, i, 1], r[:, i, 2]
        cross = np.zeros((B, 3, 3))
        cross[:, 0, 1], cross[:, 0, 2] = -z, y
        cross[:, 1, 0], cross[:, 1, 2] = z, -x
        cross[:, 2, 0], cross[:, 2, 1] = -y, x
        G[:, 3:, 3 * i:3 * i + 3] = cross
    return G


def pyramid_edges(normals: np.ndarray, mu: float) -> np.ndarray:
    """(B, n, 4, 3) edge directions of each contact's friction pyramid, each with unit inward
    normal component: ``-n + mu (+-t1 +-t2)``. A force in the pyramid is a non-negative
    combination of them, and its inward normal force is the sum of the weights."""
    t1, t2 = tangent_basis(normals)
    n = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    return -n[..., None, :] + mu * (signs[:, 0, None] * t1[..., None, :] + signs[:, 1, None] * t2[..., None, :])


def edge_wrench_matrix(points: np.ndarray, normals: np.ndarray, mu: float) -> np.ndarray:
    """(B, 6, 4n) net wrench of the pyramid-edge weights ``lambda`` (B, 4n), contact-major."""
    G = grasp_matrix(points)
    E = pyramid_edges(normals, mu)  # (B, n, 4, 3)
    B, n = E.shape[:2]
    out = np.empty((B, 6, 4 * n))
    for i in range(n):
        out[:, :, 4 * i:4 * i + 4] = G[:, :, 3 * i:3 * i + 3] @ np.swapaxes(E[:, i], -1, -2)
    return out
