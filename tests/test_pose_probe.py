"""The pose probe (plan.pose_probe): hand-made object poses and the completion check there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from plan.pose_probe import ProbePose, environment_overlap_m, exposed_pairs  # noqa: E402
from pregrasp.errors import PregraspError  # noqa: E402


def test_probe_pose_parses_moves_and_turns_about_its_pivot():
    p = ProbePose.parse("tipped:0,0,0.01:90,0,0:0,-0.05,0")
    assert p.label == "tipped" and p.translation_m == (0.0, 0.0, 0.01) and p.pivot_m == (0.0, -0.05, 0.0)
    start = np.eye(4)
    start[:3, 3] = [0.0, 0.0, 0.1]
    T = p.pose(start)
    # a quarter turn about the world x axis through (0, -0.05, 0): (0, 0, 0.1) -> (0, -0.15, 0.05), then up 1 cm
    np.testing.assert_allclose(T[:3, 3], [0.0, -0.15, 0.06], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3] @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    assert ProbePose.parse("start").pose(start) == pytest.approx(start)
    np.testing.assert_allclose(ProbePose.parse("up:0,0,0.02").pose(start)[:3, 3], [0, 0, 0.12])


@pytest.mark.parametrize("text", ["", ":0,0,0", "a:0,0", "a:0,0,x", "a:0,0,0:1,2,3:4,5,6:7,8,9", "a:0,0,nan",
                                  "../a:0,0,0"])
def test_probe_pose_rejects_malformed_text_naming_the_option(text):
    with pytest.raises(PregraspError, match="--pose"):
        ProbePose.parse(text)


def _food_container():
    from plan.scene import load_scene
    from pregrasp.params import resolve_params

    return load_scene("food_container", resolve_params("params.yaml", "smoke"))


def test_exposed_pairs_avoid_the_table_and_oppose_within_reach():
    from pregrasp.geometry.point_cloud import surface_points

    scene = _food_container()
    pts, nrm = surface_points(scene.obj.mesh, 4000, 0)
    # lying on the table the 20 x 40 x 10 cm box has no opposed faces within 12 cm a pad can reach
    assert len(exposed_pairs(pts, nrm, scene.object_pose, scene.boxes, 200, 0.12, np.random.default_rng(0))) == 0
    P = exposed_pairs(pts, nrm, scene.object_pose, scene.boxes, 200, 0.25, np.random.default_rng(0))
    assert len(P) > 50
    T = scene.object_pose
    world = P @ T[:3, :3].T + T[:3, 3]
    assert world[..., 2].min() > 0.005  # nothing on the face lying on the table (its top at z = 0)
    gap = np.linalg.norm(P[:, 0] - P[:, 1], axis=1)
    assert gap.min() > 0.012 and gap.max() <= 0.25
    # lifted off the table, its bottom opposes its top 10 cm away
    up = ProbePose.parse("up:0,0,0.05").pose(T)
    Pu = exposed_pairs(pts, nrm, up, scene.boxes, 200, 0.12, np.random.default_rng(0))
    assert len(Pu) > 50 and ((Pu @ up[:3, :3].T + up[:3, 3])[..., 2] < 0.055).any()


def test_single_finger_conditions_give_one_exposed_contact_and_the_token():
    from plan.pose_probe import exposed_contacts
    from pregrasp.geometry.point_cloud import surface_points
    from train.cvae import INVALID_TOKEN

    scene = _food_container()
    pts, nrm = surface_points(scene.obj.mesh, 4000, 0)
    T = scene.object_pose
    for mode, given in (("thumb", 0), ("index", 1)):
        c = exposed_contacts(pts, nrm, T, scene.boxes, 50, 0.12, np.random.default_rng(0), mode)
        assert c.shape == (50, 2, 3)
        assert (c[:, 1 - given] == INVALID_TOKEN).all()
        assert ((c[:, given] @ T[:3, :3].T + T[:3, 3])[:, 2] > 0.005).all()  # never on the face on the table
    with pytest.raises(PregraspError, match="--mode"):
        exposed_contacts(pts, nrm, T, scene.boxes, 5, 0.12, np.random.default_rng(0), "little")


def test_environment_overlap_is_how_deep_the_moved_object_sits_in_a_box():
    scene = _food_container()
    assert environment_overlap_m(scene, scene.object_pose) < 1e-3
    sunk = ProbePose.parse("sunk:0,0,-0.03").pose(scene.object_pose)
    assert environment_overlap_m(scene, sunk) == pytest.approx(0.03, abs=2e-3)


class _OneGrasp:
    """A generator of the 'both' mode that completes every condition with one fixed grasp."""

    mode = "both"

    def __init__(self, tips):
        self.tips = torch.as_tensor(np.asarray(tips, float))

    def complete(self, cloud, thumb, index, n, generator=None):
        return self.tips[None, None].expand(len(thumb), n, -1, -1)


def _brick_probe_setup(foam_brick_grasps):
    """(cell, batch, params, scene, models, seed): the sanity foam brick put in its certified grasps'
    own context, a generator that always proposes the first of them, the grasps as IK warm starts,
    and the cell's seed (its surface samples)."""
    from datagen.grasp_library import GraspLibrary
    from datagen.stage import cell_seed
    from plan.planner import Models
    from plan.scene import load_scene
    from pregrasp.params import resolve_params

    cell, batch = foam_brick_grasps
    params = resolve_params("params.yaml", "smoke")
    scene = load_scene("sanity_foam_brick", params)
    scene = dataclasses.replace(scene, object_pose=cell.T, boxes=list(cell.ctx.boxes))
    library = GraspLibrary(batch.contacts, batch.hand_q, np.repeat(cell.T[None], len(batch), 0))
    models = Models(score=None, cvae={"both": _OneGrasp(batch.contacts[0])}, library=library, cloud_points=64)
    return cell, batch, params, scene, models, cell_seed(0, "061_foam_brick__table__s1.000-1.000-1.000")


def test_probe_completes_a_certified_grasp_where_it_was_certified_and_not_sunk_into_the_table(foam_brick_grasps,
                                                                                            tmp_path):
    from plan.pose_probe import probe_pose

    _, _, params, scene, models, cell_seed = _brick_probe_setup(foam_brick_grasps)
    # the grasps' own surface samples (the cell's seed): a contact of theirs near an edge of the brick
    # lands on the neighbouring face under another sample set
    there = probe_pose(scene, models, ProbePose.parse("start"), params, conditions=3, completions=2, seed=cell_seed)
    assert there["conditions"] == 3 and there["completions_checked"] == 6
    assert there["feasible"] >= 4 and there["best_condition_r_suc"] == 1.0, there["failures"]
    assert there["seed_search"]["found"] >= 1  # the brick standing free is graspable without any given finger
    sunk = probe_pose(scene, models, ProbePose.parse("sunk:0,0,-0.02"), params, conditions=3, completions=2,
                      seed=cell_seed)
    assert sunk["environment_overlap_m"] == pytest.approx(0.02, abs=2e-3)
    assert sunk["feasible"] == 0 and sum(sunk["failures"].values()) == 6
    # each condition's contacts and r_suc, which the picture draws
    assert sum(c["r_suc"] for c in there["per_condition"]) * 2 == pytest.approx(there["feasible"])
    assert all(c["thumb_obj_m"] and c["index_obj_m"] for c in there["per_condition"])
    assert {c["r_suc"] for c in sunk["per_condition"]} == {0.0}
    from plan.pose_probe import render_probe

    png = render_probe(scene, sunk, tmp_path / "sunk.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_probe_command_rejects_a_bad_pose_in_one_line_and_writes_nothing(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "probe"
    for args, field, says in ((["--pose", "fwd:0,-0.1"], "--pose", "translation"),
                              (["--pose", "a:0,0,0", "--pose", "a:0,0,0.01"], "--pose", "differ"),
                              (["--dataset-context", "table"], "--dataset-context", "only with --conditions-from")):
        r = subprocess.run([sys.executable, "-m", "pregrasp.cli.main", "plan-probe", "--scenario", "spice_rack", *args,
                            "--out", str(out)], capture_output=True, text=True)
        assert r.returncode != 0
        lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and field in lines[0] and says in lines[0], r.stderr
        assert not out.exists() and not list(tmp_path.iterdir())


def test_certified_conditions_are_the_given_fingers_of_grasps_the_seed_search_certifies(foam_brick_grasps):
    """``--conditions-from certified``: the conditions are the thumb and/or index of grasps certified
    at the pose (known to complete), so the generator that completes them with a certified grasp
    scores; every condition carries the score it was given (None without a score function)."""
    from plan.pose_probe import certified_contacts, probe_pose
    from train.cvae import INVALID_TOKEN

    g = np.arange(30, dtype=float).reshape(2, 5, 3)
    c = certified_contacts(g, "index")
    assert (c[:, 0] == INVALID_TOKEN).all() and (c[:, 1] == g[:, 1]).all()
    assert (certified_contacts(g, "both") == g[:, :2]).all()
    _, _, params, scene, models, seed = _brick_probe_setup(foam_brick_grasps)
    r = probe_pose(scene, models, ProbePose.parse("start"), params, conditions=2, completions=2, seed=seed,
                   source="certified")
    assert r["conditions_from"] == "certified" and 1 <= r["conditions"] == r["seed_search"]["found"] <= 2
    assert r["feasible"] >= 1, r["failures"]
    assert all(p["score"] is None for p in r["per_condition"])
    with pytest.raises(PregraspError, match="--conditions-from"):
        probe_pose(scene, models, ProbePose.parse("start"), params, 1, 1, 0, source="nowhere")


def test_dataset_conditions_are_the_given_fingers_of_the_object_s_grasps_at_the_scene_s_scale(foam_brick_grasps,
                                                                                           monkeypatch, tmp_path):
    """``--conditions-from dataset``: the dataset's grasps of the scene's object at its scale (one
    context if asked), drawn without replacement; none there is a one-line error naming the folder."""
    import types

    import datagen.dataset
    from plan.pose_probe import dataset_grasps_of, probe_pose, render_probe

    g = np.arange(4 * 15, dtype=float).reshape(4, 5, 3)
    fake = types.SimpleNamespace(object_id=np.array(["a", "a", "b", "a"]), context_id=np.array(["table", "wall"] * 2),
                                 scale=np.array([[1.0, 1, 1], [1, 1, 1], [1, 1, 1], [0.5, 1, 1]]), contacts=g)
    monkeypatch.setattr(datagen.dataset, "load_dataset", lambda folder: fake)
    assert (dataset_grasps_of(tmp_path, "a", (1, 1, 1)) == g[:2]).all()
    assert (dataset_grasps_of(tmp_path, "a", (1, 1, 1), "wall") == g[1:2]).all()
    assert (dataset_grasps_of(tmp_path, "a", (0.5, 1, 1)) == g[3:]).all()
    with pytest.raises(PregraspError, match="no grasp of b at scale") as e:
        dataset_grasps_of(tmp_path, "b", (0.5, 1, 1))
    assert str(tmp_path) in str(e.value)

    _, batch, params, scene, models, seed = _brick_probe_setup(foam_brick_grasps)
    r = probe_pose(scene, models, ProbePose.parse("start"), params, conditions=2, completions=2, seed_search=False,
                   seed=seed, source="dataset", dataset_grasps=batch.contacts)
    assert r["conditions_from"] == "dataset" and r["conditions"] == 2
    given = {tuple(np.round(c["thumb_obj_m"], 5)) for c in r["per_condition"]}
    assert given <= {tuple(np.round(t, 5)) for t in batch.contacts[:, 0]}  # thumbs of the dataset's grasps
    assert r["feasible"] >= 1, r["failures"]
    assert render_probe(scene, r, tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"  # titled by its source
    with pytest.raises(PregraspError, match="no dataset grasps"):
        probe_pose(scene, models, ProbePose.parse("start"), params, conditions=2, completions=2, seed_search=False,
                   seed=0, source="dataset")


def test_top_scored_conditions_are_the_pool_s_highest_by_the_score(foam_brick_grasps):
    """``--conditions-from top_scored``: of many random exposed pairs, those the score ranks
    highest (here a score that grows with the thumb's height: the picks sit at the brick's top)."""
    import torch as th

    from plan.pose_probe import probe_pose

    class ThumbHeight:
        def cloud(self, pts, pose, bp, bh):
            return np.zeros((4, 4))

        def features(self, clouds):
            return th.zeros(len(clouds), 2)

        def scores(self, feat, conds, poses=None):
            return np.asarray(conds)[:, 2]  # the thumb's z in the object frame

    cell, _, params, scene, models, seed = _brick_probe_setup(foam_brick_grasps)
    r = probe_pose(scene, models, ProbePose.parse("start"), params, conditions=2, completions=1, seed_search=False,
                   seed=seed, source="top_scored", score=ThumbHeight())
    z = np.array([c["thumb_obj_m"][2] for c in r["per_condition"]])
    top = cell.pts[:, 2].max()
    assert r["conditions"] == 2 and (z > top - 0.01).all(), (z, top)  # random thumbs would spread over the brick
    assert [c["score"] for c in r["per_condition"]] == sorted((c["score"] for c in r["per_condition"]), reverse=True)
    with pytest.raises(PregraspError, match="need a score function"):
        probe_pose(scene, models, ProbePose.parse("start"), params, conditions=2, completions=1, seed_search=False,
                   seed=seed, source="top_scored")
