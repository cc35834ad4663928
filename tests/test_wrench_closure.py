"""Wrench closure (paper Section 3): the proxsuite QP reference, the batched simplex and an
independent HiGHS LP agree on random and adversarial grasps; certificates check out."""

from __future__ import annotations

import numpy as np
import pytest

from pregrasp.feasibility.grasp_matrix import tangent_basis
from pregrasp.feasibility.wrench_batched import wrench_closure_batched
from pregrasp.feasibility.wrench_config import WrenchConfig
from pregrasp.feasibility.wrench_lp import wrench_lp_margin
from pregrasp.feasibility.wrench_qp import wrench_closure_qp

CFG = WrenchConfig(mu=0.5, f_min_N=0.5)
BAND = 1e-4
"""LP margins within this of zero are boundary cases where a numerical tolerance decides; the
three methods must agree everywhere else."""


def random_grasps(rng, B, n, noise=0.3, radius=0.05):
    d = rng.normal(size=(B, n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    scale = rng.uniform(0.5, 2.0, size=(B, 1, 3))  # ellipsoids, not just spheres
    p = radius * d * scale
    nr = d / scale + noise * rng.normal(size=(B, n, 3))
    return p + rng.normal(size=(B, 1, 3)) * 0.1, nr / np.linalg.norm(nr, axis=-1, keepdims=True)


def adversarial_grasps(rng):
    cases = []
    mu = CFG.mu
    # two antipodal contacts: balanced by a squeeze (feasible); tilted around the pyramid's
    # edge-free direction t1 just inside / just outside tan(theta) = mu
    for theta in (0.0, np.arctan(mu) - 0.02, np.arctan(mu) + 0.02, 0.5 * np.arctan(mu)):
        n0 = rng.normal(size=3)
        n0 /= np.linalg.norm(n0)
        t1, _ = tangent_basis(n0[None])
        t1 = t1[0]
        # contact 0 at the origin with outward normal n0; contact 1 across the object along a
        # line tilted by theta within the (n0, t1) plane, with normal -n0
        line = -np.cos(theta) * n0 + np.sin(theta) * t1
        cases.append((np.stack([np.zeros(3), 0.08 * line]), np.stack([n0, -n0])))
    # coplanar contacts with in-plane normals (a disc squeezed at its rim)
    for k in (3, 4, 5):
        a = np.linspace(0, 2 * np.pi, k, endpoint=False) + rng.uniform(0, 1)
        p = np.column_stack([np.cos(a), np.sin(a), np.zeros(k)]) * 0.04
        cases.append((p, p / np.linalg.norm(p, axis=1, keepdims=True)))
    # all normals almost parallel (every finger on one face): infeasible
    for k in (3, 5):
        p = np.column_stack([rng.uniform(-0.03, 0.03, (k, 2)), np.zeros(k)])
        nr = np.tile([0.0, 0.0, 1.0], (k, 1)) + 1e-6 * rng.normal(size=(k, 3))
        cases.append((p, nr))
    # one contact: never balanced
    cases.append((np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])))
    # a normal nearly along the x axis (the tangent convention's switch point |n_x| = 0.9)
    for nx in (0.9 - 1e-9, 0.9 + 1e-9):
        nrm = np.array([nx, np.sqrt(1 - nx * nx), 0.0])
        cases.append((np.stack([np.zeros(3), -0.05 * nrm]), np.stack([nrm, -nrm])))
    return cases


def _check_agreement(points, normals):
    B, n, _ = points.shape
    qp = wrench_closure_qp(points, normals, CFG)
    bt = wrench_closure_batched(points, normals, CFG)
    lp = np.array([wrench_lp_margin(p, q, CFG.mu) for p, q in zip(points, normals)])
    # t* == 0 (up to rounding) is structural: balance needs some contact to push with zero force,
    # which the minimum normal force forbids, so every method must say "no"
    lp_feasible = lp > 1e-9
    clear = ~((lp > 1e-9) & (lp < BAND))
    assert not bt.undecided.any()
    assert (qp.feasible == lp_feasible)[clear].all(), np.flatnonzero((qp.feasible != lp_feasible) & clear)
    assert (bt.feasible == lp_feasible)[clear].all(), np.flatnonzero((bt.feasible != lp_feasible) & clear)
    np.testing.assert_allclose(bt.margin, n * np.clip(lp, 0, None), atol=1e-7)
    return qp, bt, lp


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_methods_agree_on_random_grasps(n):
    rng = np.random.default_rng(n)
    points, normals = random_grasps(rng, 600, n)
    qp, bt, lp = _check_agreement(points, normals)
    frac = bt.feasible.mean()
    assert 0.05 < frac < 0.95, f"test set should mix outcomes, got {frac:.2f} feasible"
    assert ((lp > 1e-9) & (lp < BAND)).mean() < 0.01


def test_methods_agree_on_adversarial_grasps():
    for seed in range(40):  # 40 random instances of each adversarial family
        for points, normals in adversarial_grasps(np.random.default_rng(seed)):
            _check_agreement(points[None], normals[None])


def test_adversarial_outcomes_are_the_physically_right_ones():
    rng = np.random.default_rng(12)
    cases = adversarial_grasps(rng)
    expect = [True, True, False, True, True, True, True, False, False, False, True, True]
    got = [bool(wrench_closure_batched(p[None], q[None], CFG).feasible[0]) for p, q in cases]
    assert got == expect


def test_batched_forces_are_a_certificate():
    """Independent check with the paper's raw lever arms: forces in the pyramid, each normal
    force >= f_min, and zero net force and torque."""
    rng = np.random.default_rng(3)
    points, normals = random_grasps(rng, 500, 5)
    bt = wrench_closure_batched(points, normals, CFG)
    ok = bt.feasible & (bt.margin > 1e-3)
    f, p, nr = bt.forces[ok], points[ok], normals[ok]
    fn = -(f * nr).sum(-1)
    assert (fn >= CFG.f_min_N * (1 - 1e-9)).all()
    t1, t2 = tangent_basis(nr)
    for t in (t1, t2):
        assert (np.abs((f * t).sum(-1)) <= CFG.mu * fn + 1e-9).all()
    net_f = f.sum(1)
    net_tau = np.cross(p, f).sum(1)
    assert np.abs(net_f).max() < 1e-8 and np.abs(net_tau).max() < 1e-8


def test_f_min_only_scales_the_forces():
    rng = np.random.default_rng(4)
    points, normals = random_grasps(rng, 200, 4)
    a = wrench_closure_batched(points, normals, WrenchConfig(f_min_N=0.1))
    b = wrench_closure_batched(points, normals, WrenchConfig(f_min_N=5.0))
    assert (a.feasible == b.feasible).all()
    np.testing.assert_allclose(b.forces, 50 * a.forces, rtol=1e-9, atol=1e-12)


def test_higher_friction_never_loses_grasps():
    rng = np.random.default_rng(5)
    points, normals = random_grasps(rng, 400, 3)
    lo = wrench_closure_batched(points, normals, WrenchConfig(mu=0.3))
    hi = wrench_closure_batched(points, normals, WrenchConfig(mu=0.8))
    assert (hi.feasible | ~lo.feasible).all() and hi.feasible.sum() > lo.feasible.sum()
    assert (hi.margin >= lo.margin - 1e-9).all()


def test_chunked_solve_matches_one_batch():
    """Chunking (cache-sized tableau sets) changes no decision and no margin."""
    rng = np.random.default_rng(5)
    d = rng.normal(size=(300, 5, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    pts, nrm = 0.05 * d, d + 0.3 * rng.normal(size=(300, 5, 3))
    whole = wrench_closure_batched(pts, nrm, chunk=300)
    parts = wrench_closure_batched(pts, nrm, chunk=37)
    assert 0.2 < whole.feasible.mean() < 0.95  # both outcomes are represented
    assert np.array_equal(whole.feasible, parts.feasible) and np.array_equal(whole.undecided, parts.undecided)
    np.testing.assert_allclose(parts.margin, whole.margin, atol=1e-12)
    np.testing.assert_allclose(parts.forces, whole.forces, atol=1e-12)
