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
