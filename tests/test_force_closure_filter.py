"""The closure prior's rejection test before the LP: exact where it rejects, and useful."""

import numpy as np

from plan.force_closure_filter import edge_minima, fibonacci_sphere, not_in_force_closure
from pregrasp.feasibility.grasp_matrix import pyramid_edges
from pregrasp.feasibility.wrench_batched import wrench_closure_batched
from pregrasp.feasibility.wrench_config import WrenchConfig


def _random_grasps(rng, B, k):
    """Contacts on a unit sphere with outward normals, some jittered: a mix of closures and not."""
    p = rng.normal(size=(B, k, 3))
    p /= np.linalg.norm(p, axis=-1, keepdims=True)
    n = p + 0.6 * rng.normal(size=p.shape)
    return 0.05 * p, n / np.linalg.norm(n, axis=-1, keepdims=True)


def test_edge_minima_are_the_smallest_pyramid_edge_components():
    rng = np.random.default_rng(0)
    _, n = _random_grasps(rng, 50, 3)
    m = edge_minima(n, 0.5)
    E = pyramid_edges(n, 0.5)  # (B, k, 4, 3)
    d = np.concatenate([np.broadcast_to(fibonacci_sphere(64), (50, 64, 3)), -n, -n.mean(1, keepdims=True)], 1)
    want = np.einsum("bkex,bdx->bkde", E, d).min(-1)
    np.testing.assert_allclose(m, want, atol=1e-12)


def test_never_rejects_a_grasp_the_lp_accepts_and_rejects_most_that_it_fails():
    rng = np.random.default_rng(1)
    cfg = WrenchConfig(mu=0.5, f_min_N=0.5)
    p, n = _random_grasps(rng, 3000, 3)
    lp = wrench_closure_batched(p, n, cfg).feasible
    rej = not_in_force_closure(n, cfg.mu, [(0, 1, 2)])[:, 0]
    assert lp.sum() > 100 and (~lp).sum() > 100  # both kinds are in the sample
    assert not (rej & lp).any()
    # on these random grasps about a third of the LP's failures already fail on force alone (0.31
    # with this seed); on a planner's graph, where most completions crowd one side, 0.94
    assert rej[~lp].mean() > 0.2


def test_subsets_are_judged_on_their_own_contacts():
    # thumb opposite two fingers (a pinch in closure with friction), two more fingers on the thumb's side
    n = np.array([[[-1.0, 0, 0], [1, 0, 0], [1, 0, 0], [-1, 0, 0], [-1, 0.1, 0]]])
    rej = not_in_force_closure(n, 0.5, [(0, 1, 2), (0, 3, 4)])
    assert not rej[0, 0]  # opposing normals: no half-space holds every edge
    assert rej[0, 1]  # three contacts on one face push one way
