"""The planner's closure prior (plan.closure_prior): the spacing and wrench part of a score label."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from plan.closure_prior import ClosurePrior, ClosurePriorConfig, closure_rate  # noqa: E402
from pregrasp.errors import ManifestError  # noqa: E402
from pregrasp.feasibility.wrench_config import WrenchConfig  # noqa: E402
from train.cvae import INVALID_TOKEN  # noqa: E402

HALF = np.array([0.03, 0.08, 0.10])  # a 6 x 16 x 20 cm box


def _box_samples(step=0.01):
    """Surface samples (M, 3) and outward normals of the box, on a grid."""
    pts, nrm = [], []
    for ax in range(3):
        others = [a for a in range(3) if a != ax]
        u = np.arange(-HALF[others[0]], HALF[others[0]] + 1e-9, step)
        v = np.arange(-HALF[others[1]], HALF[others[1]] + 1e-9, step)
        uu, vv = np.meshgrid(u, v)
        for sign in (-1.0, 1.0):
            p = np.zeros((uu.size, 3))
            p[:, others[0]], p[:, others[1]], p[:, ax] = uu.ravel(), vv.ravel(), sign * HALF[ax]
            n = np.zeros_like(p)
            n[:, ax] = sign
            pts.append(p), nrm.append(n)
    return np.concatenate(pts), np.concatenate(nrm)


def _rate(tips, active=np.ones(5, bool)):
    from scipy.spatial import cKDTree

    pts, nrm = _box_samples()
    wcfg = WrenchConfig(mu=0.5, f_min_N=0.5)
    return closure_rate(np.asarray(tips, float)[:, None], active, pts, nrm, cKDTree(pts), wcfg)


PINCH = [[-0.03, 0.0, 0.05], [0.03, 0.02, 0.06], [0.03, 0.0, 0.04], [0.03, -0.02, 0.05], [0.03, -0.04, 0.06]]
ONE_FACE = [[0.03, y, 0.05] for y in (-0.06, -0.03, 0.0, 0.03, 0.06)]
INDEX_PINCH = [[0.0, 0.0, 0.0], [-0.03, 0.0, 0.05]] + PINCH[2:]  # the index opposes; no thumb


def test_closure_rate_tells_a_pinch_from_fingers_on_one_face_and_from_stacked_fingers():
    stacked = [list(p) for p in PINCH]
    stacked[3] = [0.03, 0.0, 0.045]  # 5 mm from the middle finger: fails the spacing rule
    r = _rate([PINCH, ONE_FACE, stacked])
    np.testing.assert_allclose(r, [1.0, 0.0, 0.0])


def test_closure_rate_only_counts_the_contacting_fingers():
    # the thumb alone opposes; without it the four fingers on one face cannot close
    active = np.array([False, True, True, True, True])
    np.testing.assert_allclose(_rate([PINCH], active), [0.0])
    np.testing.assert_allclose(_rate([PINCH]), [1.0])


class _FakeGenerator:
    """Returns fixed completions, like a LitCvae of ``mode`` that does not predict the absent finger."""

    def __init__(self, mode, tips):
        self.mode, self.tips, self.calls = mode, torch.as_tensor(np.asarray(tips, float)), []

    def complete(self, cloud, thumb, index, n, generator=None):
        self.calls.append(len(thumb))
        return self.tips[None, None].expand(len(thumb), n, -1, -1)


def test_prior_sends_each_condition_to_its_mode_generator():
    pts, nrm = _box_samples()
    gens = {"both": _FakeGenerator("both", PINCH), "thumb": _FakeGenerator("thumb", ONE_FACE),
            "index": _FakeGenerator("index", INDEX_PINCH)}
    prior = ClosurePrior(gens, np.zeros((16, 3)), pts, nrm, WrenchConfig(), samples=3)
    tok = [INVALID_TOKEN] * 3
    conds = np.array([PINCH[0] + PINCH[1], PINCH[0] + tok, tok + PINCH[1], PINCH[0] + PINCH[1]])
    np.testing.assert_allclose(prior(conds), [1.0, 0.0, 1.0, 1.0])  # rows 0 and 3 computed once
    assert gens["both"].calls == [1] and gens["thumb"].calls == [1] and gens["index"].calls == [1]


def test_prior_config_is_off_by_default_and_rejects_unknown_keys():
    assert ClosurePriorConfig.from_dict(None).enabled is False
    with pytest.raises(ManifestError, match="sample"):
        ClosurePriorConfig.from_dict({"sample": 4})


def test_prior_in_context_projects_onto_the_exposed_surface_only():
    """A wall flush against the face the pinch's thumb presses: in context that face is no
    candidate, the thumb lands on a neighbouring face and the pinch no longer closes; without
    the context, or with the object moved off the wall, it does."""
    from datagen.contexts import _box

    pts, nrm = _box_samples()
    wall = _box([-HALF[0] - 0.01, 0.0, 0.0], [0.01, 0.5, 0.5])  # its face at x = -0.03
    gens = {m: _FakeGenerator(m, PINCH) for m in ("both", "thumb", "index")}
    prior = ClosurePrior(gens, np.zeros((16, 3)), pts, nrm, WrenchConfig(), samples=2, boxes=[wall])
    conds = np.array([PINCH[0] + PINCH[1]] * 2)
    at_wall, away = np.eye(4), np.eye(4)
    away[:3, 3] = [0.2, 0.0, 0.0]
    np.testing.assert_allclose(prior(conds), [1.0, 1.0])  # context-free
    np.testing.assert_allclose(prior(conds, at_wall), [0.0, 0.0])
    np.testing.assert_allclose(prior(conds, np.stack([at_wall, away])), [0.0, 1.0])  # one pose per row
    buried = _box([0.0, 0.0, 0.0], [0.5, 0.5, 0.5])  # nothing exposed: the nearest sample, as the check does
    inside = ClosurePrior(gens, np.zeros((16, 3)), pts, nrm, WrenchConfig(), samples=2, boxes=[buried])
    np.testing.assert_allclose(inside(conds, at_wall), [1.0, 1.0])


def test_prior_over_many_poses_at_once_equals_one_call_per_row():
    """The closure test runs once over all poses of a call; each row's value is still the one a
    call with that row alone gives (rate and checks), for mixed modes and poses on both sides."""
    from datagen.contexts import _box

    pts, nrm = _box_samples()
    wall = _box([-HALF[0] - 0.01, 0.0, 0.0], [0.01, 0.5, 0.5])
    gens = {"both": _FakeGenerator("both", PINCH), "thumb": _FakeGenerator("thumb", ONE_FACE),
            "index": _FakeGenerator("index", INDEX_PINCH)}
    prior = ClosurePrior(gens, np.zeros((16, 3)), pts, nrm, WrenchConfig(), samples=2, boxes=[wall])
    tok = [INVALID_TOKEN] * 3
    conds = np.array([PINCH[0] + PINCH[1], PINCH[0] + tok, tok + PINCH[1]] * 4)
    poses = np.stack([np.eye(4)] * len(conds))
    poses[:, 0, 3] = np.repeat([0.0, 0.003, 0.2, 0.5], 3)  # flush with the wall, nearly, and away
    rates, checks = prior(conds, poses), prior.checks(conds, poses)
    alone = [prior(conds[i:i + 1], poses[i]) for i in range(len(conds))]
    np.testing.assert_array_equal(rates, np.concatenate(alone))
    np.testing.assert_array_equal(checks, np.concatenate([prior.checks(conds[i:i + 1], poses[i])
                                                          for i in range(len(conds))]))
    assert len(set(rates.tolist())) > 1  # the poses and modes do change the verdicts


def test_reach_fails_completions_spread_wider_than_the_dataset():
    from scipy.spatial import cKDTree

    from plan.closure_prior import finger_reach

    pts, nrm = _box_samples()
    wcfg = WrenchConfig(mu=0.5, f_min_N=0.5)
    tips = np.asarray([PINCH], float)[:, None]
    # projection moves the tips by a few mm at most: a reach 10 % wider than the pinch passes it
    wide = finger_reach(np.asarray([PINCH]), 0.1)
    narrow = finger_reach(np.asarray([PINCH]) * 0.5, 0.1)  # a dataset of half-size grasps
    assert wide[0, 4] == pytest.approx(1.1 * np.linalg.norm(np.subtract(PINCH[0], PINCH[4])))
    np.testing.assert_allclose(closure_rate(tips, np.ones(5, bool), pts, nrm, cKDTree(pts), wcfg, wide), [1.0])
    np.testing.assert_allclose(closure_rate(tips, np.ones(5, bool), pts, nrm, cKDTree(pts), wcfg, narrow), [0.0])


def test_nearest_sample_among_the_clear_ones_is_exact(monkeypatch):
    from scipy.spatial import cKDTree

    import plan.closure_prior
    from plan.closure_prior import nearest_sample

    monkeypatch.setattr(plan.closure_prior, "_TREES_KEPT", 2)

    g = np.random.default_rng(0)
    pts = g.normal(size=(500, 3))
    q = g.normal(size=(200, 3)) * 1.5
    tree = cKDTree(pts)
    trees: dict = {}
    for clear in (pts[:, 0] > 0.8, pts[:, 0] > 2.2, pts[:, 2] < 0.0, np.zeros(500, bool)):  # some, very few, half, none
        sub = np.flatnonzero(clear) if clear.any() else np.arange(500)
        want = sub[((q[:, None] - pts[sub][None]) ** 2).sum(-1).argmin(1)]  # by brute force
        np.testing.assert_array_equal(nearest_sample(tree, pts, q, clear), want)
        for _ in range(2):  # the tree kept for a mask answers for that mask only, also the second time
            np.testing.assert_array_equal(nearest_sample(tree, pts, q, clear, trees=trees), want)
        assert len(trees) <= 2


def _checks(tips, reach=None):
    from scipy.spatial import cKDTree

    from plan.closure_prior import closure_checks

    pts, nrm = _box_samples()
    args = (np.ones(5, bool), pts, nrm, cKDTree(pts), WrenchConfig(mu=0.5, f_min_N=0.5), reach)
    t = np.asarray(tips, float)[:, None]
    return closure_checks(t, *args)[:, 0], closure_rate(t, *args)


def test_closure_checks_name_the_test_that_fails_and_agree_with_the_rate():
    from plan.closure_prior import finger_reach

    stacked = [list(p) for p in PINCH]
    stacked[3] = [0.03, 0.0, 0.045]
    checks, rate = _checks([PINCH, ONE_FACE, stacked])  # (3, 3): spacing, reach, wrench
    np.testing.assert_array_equal(checks[:, :2], [[True, True], [True, True], [False, True]])
    np.testing.assert_array_equal(checks[:2, 2], [True, False])
    np.testing.assert_allclose(checks.all(-1), rate)
    half = finger_reach(np.asarray(PINCH)[None], 0.0) * 0.5  # a dataset whose grasps are half as wide
    checks, rate = _checks([PINCH], half)
    np.testing.assert_array_equal(checks, [[True, False, True]])
    np.testing.assert_allclose(rate, [0.0])


# a five-finger grasp across the 20 cm width of the food container, clear of its table
ACROSS = [[-0.1, 0.0, 0.0], [0.1, 0.03, 0.0], [0.1, 0.0, 0.01], [0.1, -0.03, 0.0], [0.1, -0.06, 0.01]]


def test_prior_map_passes_grasps_within_the_dataset_reach_and_fails_wider_ones(tmp_path):
    from plan.closure_prior import finger_reach
    from plan.prior_map import prior_map
    from plan.scene import load_scene
    from pregrasp.params import resolve_params

    params = resolve_params("params.yaml", "smoke")
    scene = load_scene("food_container", params)
    gens = {m: _FakeGenerator(m, ACROSS) for m in ("thumb", "index", "both")}
    data = np.asarray(ACROSS)[None]
    # a wide margin: projecting onto the surface samples moves each finger by up to a few mm
    pm = prior_map(scene, gens, 64, finger_reach(data, 0.5), data, params, max_queries=50)
    assert pm.by_mode["both"]["context"] == pytest.approx(1.0)
    assert pm.by_mode["both"]["pass"] == {"spacing": 1.0, "reach": 1.0, "wrench": 1.0}
    np.testing.assert_allclose(pm.spread_m["completions"], pm.spread_m["dataset"], atol=1e-4)
    assert pm.triangle_prior.max() == pytest.approx(1.0)
    assert pm.pinch["all"] == pytest.approx(1.0)  # the fake completes every pinch with ACROSS
    from plan.prior_map import render_prior_map

    assert render_prior_map(pm, scene, tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG"
    narrow = np.asarray(ACROSS)[None] * [0.5, 1.0, 1.0]  # the dataset's grasps span 10 cm, not 20
    pm = prior_map(scene, gens, 64, finger_reach(narrow, 0.1), narrow, params, max_queries=50)
    assert pm.by_mode["both"]["context"] == 0.0 and pm.by_mode["both"]["pass"]["reach"] == 0.0
    assert pm.by_mode["both"]["pass"]["wrench"] == pytest.approx(1.0)
    assert pm.triangle_prior.max() == 0.0 and pm.pinch["all"] == 0.0


def test_edge_pinches_oppose_across_the_thinnest_dimension_near_an_edge():
    from plan.prior_map import edge_pinches

    bounds = np.array([[-0.12, -0.36, -0.03], [0.12, 0.36, 0.03]])  # a 24 x 72 x 6 cm slab
    c = edge_pinches(bounds, 200, np.random.default_rng(0)).reshape(-1, 2, 3)
    np.testing.assert_allclose(c[:, 0, 2], -0.03)
    np.testing.assert_allclose(c[:, 1, 2], 0.03)
    np.testing.assert_allclose(c[:, 0, :2], c[:, 1, :2])
    assert np.all((0.12 - c[:, :, 0] >= 0.01) & (0.12 - c[:, :, 0] <= 0.04))
    assert np.all(np.abs(c[:, :, 1]) <= 0.36 - 0.03)


def test_laplace_estimate_keeps_a_failing_condition_above_zero_and_below_a_passing_one():
    pts, nrm = _box_samples()
    gens = {"both": _FakeGenerator("both", PINCH), "thumb": _FakeGenerator("thumb", ONE_FACE),
            "index": _FakeGenerator("index", INDEX_PINCH)}
    tok = [INVALID_TOKEN] * 3
    conds = np.array([PINCH[0] + PINCH[1], PINCH[0] + tok])  # passes 4 of 4; fails 4 of 4
    raw = ClosurePrior(gens, np.zeros((16, 3)), pts, nrm, WrenchConfig(), samples=4)(conds)
    est = ClosurePrior(gens, np.zeros((16, 3)), pts, nrm, WrenchConfig(), samples=4, laplace=True)(conds)
    np.testing.assert_allclose(raw, [1.0, 0.0])
    np.testing.assert_allclose(est, [5 / 6, 1 / 6])
