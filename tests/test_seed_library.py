"""Grasps carried onto an object by a bounding-box rotation (datagen/seed_library.py) and the
walk's turned candidates (datagen/generation.py): the geometry of the mapping, and that what
certifies from it is a certified grasp on a new part of the surface."""

from __future__ import annotations

import numpy as np
import pytest

from pregrasp.params import resolve_params


def test_axis_rotations_are_the_24_signed_permutations():
    from datagen.seed_library import axis_rotations

    G = axis_rotations()
    assert G.shape == (24, 3, 3)
    assert np.allclose(np.linalg.det(G), 1.0)
    assert np.allclose(np.einsum("gij,gkj->gik", G, G), np.eye(3))
    assert set(np.abs(G).sum(1).ravel()) == {1.0} and set(np.abs(G).sum(2).ravel()) == {1.0}
    assert len({tuple(g.ravel()) for g in G}) == 24


def _library(extent):
    from datagen.seed_library import SeedLibrary

    n = len(extent)
    q = np.zeros((n, 28))
    c = np.zeros((n, 5, 3))
    return SeedLibrary(c, c + [0, 0, 1.0], q, np.broadcast_to(np.eye(4), (n, 4, 4)), np.zeros((n, 3)),
                       np.asarray(extent, float))


def test_pair_weights_favour_fitting_boxes():
    from datagen.seed_library import MAX_STRETCH, axis_rotations

    G = axis_rotations()
    ident = int(np.flatnonzero(np.all(np.abs(G - np.eye(3)) < 1e-9, axis=(1, 2)))[0])
    lib = _library([[0.05, 0.08, 0.05], [0.05, 0.05, 0.08 * MAX_STRETCH * 1.1]])
    w = lib.pair_weights(np.array([0.05, 0.08, 0.05]), G)
    assert w[0, ident] == pytest.approx(1.0)
    # a turn that keeps the box (180 degrees about z) fits exactly; one that swaps x and y stretches
    half_z = int(np.flatnonzero(np.all(np.abs(G - np.diag([-1.0, -1.0, 1.0])) < 1e-9, axis=(1, 2)))[0])
    assert w[0, half_z] == pytest.approx(1.0)
    swap = [g for g in range(24) if abs(G[g, 0, 1]) == 1 and abs(G[g, 2, 2]) == 1][0]
    assert 0.0 < w[0, swap] < 0.1
    assert (w[1] == 0).all()  # its long axis would shrink past MAX_STRETCH whichever way it turns
    moved = lib.pair_weights(np.array([0.05, 0.08, 0.05]), G, moved_only=True)
    assert moved[0, ident] == 0.0 and moved[0, half_z] == pytest.approx(1.0)


def test_turned_grasps_certify_on_new_surface(foam_brick_grasps):
    from datagen.seed_library import SeedLibrary
    from pregrasp.feasibility.wrench_lp import wrench_lp_margin

    cell, b = foam_brick_grasps
    _, idx = cell.tree.query(b.contacts.reshape(-1, 3))
    idx = idx.reshape(-1, 5)
    # one grasp as the source (the batch's other grasps may already be turns of it)
    lib = SeedLibrary.of_cell(cell, idx[:1], b.hand_q[:1])
    t_idx, t_q, approach = lib.candidates(cell, 64, moved_only=True)
    assert len(t_idx) > 0 and np.allclose(np.linalg.norm(approach, axis=1), 1.0)
    # every mapped contact is an exposed sample and the palm starts where the contacts went
    assert cell.clear_of_obstacles[t_idx].all()
    acc = cell.certify(t_idx, t_q)
    assert acc, "no turned grasp of the brick certified"
    mu = resolve_params("params.yaml", "smoke")["datagen"]["mu"]
    for ix, _q, *_ in acc:
        assert wrench_lp_margin(cell.pts[ix], cell.nrm[ix], mu) > 1e-6
    # the thumb moved: some turned thumb lies farther than 2 cm from the source's
    far = [np.linalg.norm(b.contacts[0, 0] - cell.pts[a[0][0]]) for a in acc]
    assert max(far) > 0.02


def test_turned_walk_spreads_the_thumbs(hand):
    """The same cell and seed with and without turned candidates: the turned walk's thumbs cover
    more of the exposed surface (within 1.5 cm)."""
    from scipy.spatial import cKDTree

    from datagen.cell import PreparedCell
    from datagen.generation import generate_cell
    from datagen.stage import cell_seed

    params = resolve_params("params.yaml", "smoke")
    key = "061_foam_brick__table__s1.000-1.000-1.000"
    cover = {}
    for f in (0.0, 0.25):
        p = {**params, "datagen": {**params["datagen"], "symmetry_fraction": f}}
        b = generate_cell("061_foam_brick", "table", (1.0, 1.0, 1.0), 40, 1500, cell_seed(0, key), p)
        assert len(b) >= 20
        cell = PreparedCell("061_foam_brick", "table", (1.0, 1.0, 1.0), cell_seed(0, key), p, None)
        pts = cell.pts[cell.clear_of_obstacles]
        cover[f] = float(np.mean(cKDTree(b.contacts[:, 0]).query(pts)[0] < 0.015))
        if f:
            assert b.stats.get("turned", 0) > 0
    assert cover[0.25] > 1.2 * cover[0.0], cover
