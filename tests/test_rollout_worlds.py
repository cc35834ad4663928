"""MPPI's rollout worlds: rollout i runs in world i mod worlds, and where a world lives (this
process or a worker) does not change a single bit of what it returns."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from plan.rollout import Controls, PathSimulator  # noqa: E402
from plan.rollout_worlds import RolloutWorlds  # noqa: E402
from pregrasp.errors import StageError  # noqa: E402
from pregrasp.params import resolve_params  # noqa: E402

PARAMS = resolve_params("params.yaml", "smoke")
STEPS = 30


@pytest.fixture(scope="module")
def scene():
    from plan.scene import load_scene

    return load_scene("food_container", PARAMS)


def _path(scene):
    tri = scene.obj.graph_vertices[scene.obj.graph_faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    a, b = int(np.flatnonzero(n[:, 0] > 0.9)[0]), int(np.flatnonzero(n[:, 0] < -0.9)[0])
    return tri, np.array([[a, b], [a, b]])


def _controls(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    return [Controls(modes=rng.integers(0, 3, 2), bary=np.full((2, 2, 3), 1 / 3),
                     knots=0.04 * rng.normal(size=(2, 2, 3, 3))) for _ in range(n)]


def _same(r, s) -> bool:
    return (np.array_equal(r.stage_poses, s.stage_poses) and np.array_equal(r.final_pose, s.final_pose)
            and np.array_equal(r.final_contacts, s.final_contacts) and r.lost == s.lost
            and r.final_speed == s.final_speed)


def test_a_worker_process_returns_what_the_same_worlds_return_here(scene):
    """Two worlds in this process and the same two worlds, one of them in a worker: every rollout
    of two batches identical, and each equal to running its world's share in order in a world of
    its own (rollout i in world i mod 2)."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld

    tri, pairs = _path(scene)
    batches = [_controls(6, 0), _controls(5, 1)]
    got = {}
    for procs in (1, 2):
        with RolloutWorlds(scene, FingertipConfig(), worlds=2, processes=procs) as rw:
            rw.set_path(tri, pairs, STEPS)
            got[procs] = [rw.run(b) for b in batches]
    own = [PathSimulator(FingertipWorld(scene, FingertipConfig()), tri, pairs, STEPS) for _ in range(2)]
    want = [[None] * len(b) for b in batches]
    for k, b in enumerate(batches):  # world by world, in the order each world saw its rollouts
        for j in (0, 1):
            for i in range(j, len(b), 2):
                want[k][i] = own[j].run(b[i])
    for k in range(len(batches)):
        assert all(_same(r, s) for r, s in zip(got[1][k], got[2][k]))
        assert all(_same(r, s) for r, s in zip(got[1][k], want[k]))
    moved = [np.abs(r.final_pose[:3, 3] - scene.object_pose[:3, 3]).max() for r in got[2][0]]
    assert max(moved) > 1e-4  # the fingers did push the container: the comparison is not of still states


def test_a_failing_worker_is_one_clear_error(scene):
    from plan.fingertip_world import FingertipConfig

    tri, pairs = _path(scene)
    bad = Controls(modes=np.array([2, 2]), bary=np.full((2, 2, 3), 1 / 3), knots=np.zeros((2, 2, 3)))  # no knot axis
    with RolloutWorlds(scene, FingertipConfig(), worlds=2, processes=2) as rw:
        rw.set_path(tri, pairs, STEPS)
        with pytest.raises(StageError, match="rollout worker failed"):
            rw.run(_controls(1) + [bad])


def test_the_process_count_is_not_part_of_the_plan_hash(tmp_path):
    from plan.stage import plan_hash

    p = {"plan": dict(PARAMS["plan"]), "datagen": PARAMS["datagen"], "train": PARAMS["train"]}
    base = plan_hash(p, tmp_path)
    assert plan_hash({**p, "plan": {**p["plan"], "rollout_processes": 2}}, tmp_path) == base
    assert plan_hash({**p, "plan": {**p["plan"], "rollout_worlds": 3}}, tmp_path) != base


def test_auto_shares_the_cpus_among_the_plans_run_at_once(monkeypatch):
    import plan.rollout_worlds as rwm
    from pregrasp.errors import ManifestError

    monkeypatch.setattr(rwm.os, "cpu_count", lambda: 8)
    assert rwm.rollout_processes("auto", 2) == 2  # one plan: as many as there are worlds
    assert rwm.rollout_processes("auto", 2, concurrent_plans=8) == 1
    assert rwm.rollout_processes("auto", 4, concurrent_plans=4) == 2
    assert rwm.rollout_processes(3, 2) == 2 and rwm.rollout_processes(1, 2) == 1
    p = {"plan": {"rollout_worlds": 2, "rollout_processes": "auto"}}
    assert rwm.with_rollout_processes(p, 4)["plan"]["rollout_processes"] == 2
    assert rwm.with_rollout_processes(p, None)["plan"]["rollout_processes"] == 1  # unknown: one per CPU
    assert p["plan"]["rollout_processes"] == "auto"  # the input is left as it is
    for bad in (0, "two", 1.5, True):
        with pytest.raises(ManifestError, match="plan.rollout_processes"):
            rwm.rollout_processes(bad, 2)


def test_a_stage_counts_no_more_plans_at_once_than_it_has_runs():
    from pregrasp.executor import concurrent_runs, make_executor

    local = make_executor({"backend": "local", "workers": 2})
    assert concurrent_runs(local, {"workers": 2}) == 2
    assert concurrent_runs(local, {"workers": 2}, items=1) == 1  # a single run has the machine to itself
    assert concurrent_runs(make_executor({"backend": "serial"}), {"backend": "serial"}, items=16) == 1


def _dealt(x, scale):
    return x * scale


def _fails_on_row_zero(x):
    if (x == 0).any():
        raise ValueError("row zero")
    return x


def test_work_dealt_to_the_workers_comes_back_in_row_order(scene):
    """Rows dealt out (row r to process r mod 2) come back in order, the same as one call here;
    a :class:`Kept` name is the kept object in each process."""
    from plan.fingertip_world import FingertipConfig
    from plan.rollout_worlds import Kept

    x = np.arange(21.0).reshape(7, 3)
    with RolloutWorlds(scene, FingertipConfig(), worlds=2, processes=2, keep={"scale": 3.0}) as rw:
        assert np.array_equal(rw.split_rows(_dealt, (x,), (Kept("scale"),)), x * 3.0)
        assert np.array_equal(rw.split_rows(_dealt, (x[:1],), (2.0,)), x[:1] * 2.0)  # too few to deal
        with pytest.raises(ValueError, match="row zero"):  # this process's share fails ...
            rw.split_rows(_fails_on_row_zero, (x,))
        assert np.array_equal(rw.split_rows(_dealt, (x,), (5.0,)), x * 5.0)  # ... and the next call still pairs up


def test_the_planners_shared_work_gives_the_same_bits_in_two_processes(scene):
    """The score function's clouds and encodings, and the closure prior's clear masks and
    closure tests, dealt out over a worker: bit for bit what one process computes."""
    import torch

    from plan.closure_prior import ClosurePrior, local_split
    from plan.fingertip_world import FingertipConfig
    from plan.score_function import NET, ScoreFunction
    from pregrasp.feasibility.wrench_config import WrenchConfig
    from train.lit_score import LitScore

    torch.manual_seed(0)
    tc = PARAMS["train"]
    model = LitScore(encoder=tc["encoder"], hidden=[16], variant="full", lr=1e-3, params_hash="t",
                     local=tc["score"].get("local"))
    rng = np.random.default_rng(0)
    poses = np.repeat(scene.object_pose[None], 12, 0)
    poses[:, :3, 3] += rng.normal(0, 0.01, (12, 3))
    pts = scene.obj.points
    nrm = rng.normal(size=pts.shape)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    tips = pts[rng.integers(len(pts), size=(300, 5))]
    here = ScoreFunction(model, 64)
    cl = here.clouds(pts, poses, scene.box_poses, scene.box_half_extents)
    prior = ClosurePrior({}, pts, pts, nrm, WrenchConfig(), boxes=scene.boxes)
    with RolloutWorlds(scene, FingertipConfig(), worlds=2, processes=2, keep={NET: model.net}) as rw:
        calls = []

        def split(fn, *a, **k):
            calls.append(fn.__name__)
            return rw.split_rows(fn, *a, **k)

        dealt = ScoreFunction(model, 64, split=split)
        assert np.array_equal(dealt.clouds(pts, poses, scene.box_poses, scene.box_half_extents), cl)
        same_points = np.repeat(cl[:1], 12, 0)  # as MPPI's clouds are where the same points are occluded
        same_points[..., 3] = rng.random(same_points.shape[:2])
        for x in (same_points, cl):
            assert torch.equal(dealt.features(x), here.features(x))
        assert calls == ["clouds_at", "encode"]  # the clouds of distinct points are encoded here
        from plan.closure_prior import SPLIT_MIN_ROWS, _any_three_closure, clear_masks

        args = (prior.pts, prior.nrm, prior.boxes, "distance")
        assert np.array_equal(rw.split_rows(clear_masks, (poses,), args), local_split(clear_masks, (poses,), args))
        todo = rng.random(len(tips)) < 0.8
        rows = (tips, nrm[rng.integers(len(pts), size=(300, 5))], todo)
        shared = (np.ones(5, bool), WrenchConfig())
        assert len(tips) >= SPLIT_MIN_ROWS
        assert np.array_equal(rw.split_rows(_any_three_closure, rows, shared), _any_three_closure(*rows, *shared))
