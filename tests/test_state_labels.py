"""Score labels at the planner's own states (plan.state_labels) and the states a run writes."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from plan.state_labels import StateLabelConfig, read_states, run_state_labels, spaced_top  # noqa: E402
from pregrasp.errors import StageError  # noqa: E402
from train.cvae import INVALID_TOKEN, MODES  # noqa: E402


def _outcome(n_stages: int, shift: float, simulated: bool = True):
    from plan.planner import PathOutcome
    from plan.rollout import Controls, Rollout

    poses = np.repeat(np.eye(4)[None], n_stages, 0)
    poses[:, 0, 3] = shift + np.arange(n_stages) * 0.01
    contacts = np.full((n_stages, 2, 3), INVALID_TOKEN)
    contacts[:, 0] = [0.01, 0.02, 0.03]
    final = np.eye(4)
    final[0, 3] = shift + 0.5
    r = Rollout(stage_poses=poses, stage_contacts=contacts, final_pose=final,
                final_contacts=np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.05]]), final_active=np.ones(2, bool), lost=0,
                record={"object_pose": poses, "tips": np.zeros((n_stages, 2, 3)), "targets": np.zeros((n_stages, 2, 3)),
                        "active": np.ones((n_stages, 2), bool), "forces": np.zeros((n_stages, 2, 3)),
                        "stage": np.arange(n_stages)})
    controls = Controls(modes=np.zeros(n_stages, int), bary=np.full((n_stages, 2, 3), 1 / 3),
                        knots=np.zeros((n_stages, 2, 1, 3)))
    return PathOutcome(path=(), nodes=np.zeros((n_stages, 2), int), path_score=None, cost=0.0, r_suc=0.0,
                       final_mode="both", controls=controls, rollout=r if simulated else None)


def test_a_run_writes_every_simulated_path_s_stage_starts_and_final_state(tmp_path):
    from plan.planner import PlanResult
    from plan.run_output import write_run

    outs = [_outcome(2, 0.0), _outcome(2, 1.0, simulated=False), _outcome(3, 2.0)]
    r = PlanResult(scenario="sanity_foam_brick", seed=4, success=False, r_suc=0.0, n_path=3, outcomes=outs)
    write_run(tmp_path, r, {"plan": {"score_variant": "full", "object_scale": [1.0, 0.5, 1.0]}})
    s = read_states(tmp_path)
    assert s.scenario == "sanity_foam_brick" and s.seed == 4 and s.object_scale == (1.0, 0.5, 1.0)
    assert s.path.tolist() == [0, 0, 0, 2, 2, 2, 2]  # the path that never ran leaves nothing
    assert s.stage.tolist() == [0, 1, 2, 0, 1, 2, 3]  # the last of each path is its final state
    np.testing.assert_allclose(s.object_pose[:, 0, 3], [0.0, 0.01, 0.5, 2.0, 2.01, 2.02, 2.5])
    np.testing.assert_array_equal(s.contacts[1], outs[0].rollout.stage_contacts[1])
    np.testing.assert_array_equal(s.contacts[6], outs[2].rollout.final_contacts)


def test_a_folder_without_states_is_refused_naming_the_file(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metrics.json").write_text(json.dumps({"scenario": "x", "seed": 0, "paths": []}))
    with pytest.raises(StageError, match="states.npz"):
        run_state_labels([tmp_path], tmp_path / "out", {}, tmp_path, tmp_path, StateLabelConfig())
    assert not (tmp_path / "out").exists()  # nothing written
    np.savez(tmp_path / "run" / "states.npz", path=np.zeros(2, int), stage=np.zeros(2, int),
             object_pose=np.zeros((2, 4, 4)), contacts=np.zeros((3, 2, 3)), scenario=np.asarray("x"),
             object_scale=np.ones(3))
    with pytest.raises(StageError, match="field 'contacts'"):
        read_states(tmp_path / "run")
    with pytest.raises(StageError, match="no plan runs"):
        run_state_labels([tmp_path / "run" / "nothing"], tmp_path / "out", {}, tmp_path, tmp_path, StateLabelConfig())


def test_spaced_top_takes_the_best_scores_at_least_the_spacing_apart():
    conds = np.zeros((5, 2, 3))
    conds[:, 0, 0] = [0.0, 0.005, 0.02, 0.021, 0.04]
    scores = np.array([0.9, 0.8, 0.7, 0.95, 0.1])
    # 3 (0.95) first; 0 is 2.1 cm from it; 1 is 1.6 cm from 3 and 0.5 cm from 0; 2 is 1 mm from 3
    assert spaced_top(scores, conds, 3).tolist() == [3, 0, 4]
    assert spaced_top(scores, conds, 2).tolist() == [3, 0]
    assert spaced_top(scores, conds, 5, min_spacing_m=0.0).tolist() == [3, 0, 1, 2, 4]


@pytest.fixture(scope="module")
def brick_chain(tmp_path_factory, hand):
    """(params, models folder) of a tiny chain on the foam brick standing on a table (the sanity
    scene's object and context)."""
    from test_train_stages import _pipeline, _tiny

    p = _tiny(["061_foam_brick"])
    root = tmp_path_factory.mktemp("brick_chain")
    _pipeline(p, root)
    return p, root


def test_the_planner_s_states_are_labelled_by_its_own_check_and_a_score_fits_on_them(brick_chain, tmp_path):
    """Each state's first condition is the path's own contacts and its label is the planner's
    completion check there (recomputed independently); the top-scored ones are spaced and of
    every mode; a rerun resumes every state; a score function fits on both label sets."""
    from datagen.dataset import load_dataset
    from datagen.stage import cell_seed
    from plan.planner import complete_at, scene_cell
    from plan.scene import load_scene
    from plan.stage import _models
    from plan.state_labels import state_key
    from train.score_stage import run_train_score

    p, root = brick_chain
    p = copy.deepcopy(p)
    scene = load_scene("sanity_foam_brick", p)
    ds = load_dataset(root / "datagen")
    g = ds.contacts[0]  # a certified grasp of the brick on a table: its thumb and index
    moved = scene.object_pose.copy()
    moved[0, 3] += 0.03
    run = tmp_path / "runs" / "sanity_foam_brick" / "seed5"
    run.mkdir(parents=True)
    own = np.stack([g[:2], np.where([[True], [False]], g[:2], INVALID_TOKEN)])
    np.savez(run / "states.npz", path=np.array([0, 0]), stage=np.array([0, 1]),
             object_pose=np.stack([scene.object_pose, moved]), contacts=own, scenario=np.asarray("sanity_foam_brick"),
             object_scale=np.ones(3))
    (run / "metrics.json").write_text(json.dumps({"scenario": "sanity_foam_brick", "seed": 5, "paths": [{}]}))
    cfg = StateLabelConfig(per_mode=2, completions=3, seed=1)
    m = run_state_labels([tmp_path / "runs"], tmp_path / "state_labels", p, root, root / "datagen", cfg)
    assert m["totals"]["cells"] == 2 and len(m["cells"]) == 2
    states = read_states(run)
    models = _models(p, root, root / "datagen")
    for i, row in enumerate(m["cells"]):
        assert row["cell_key"] == state_key(states, i) and row["object_id"] == "061_foam_brick"
        z = np.load(tmp_path / "state_labels" / "shards" / f"{row['cell_key']}.npz")
        assert z["own_contacts"].tolist() == [True] + [False] * (len(z["label"]) - 1)
        np.testing.assert_array_equal(np.stack([z["thumb"][0], z["index"][0]]), own[i])
        assert z["mode"][0] == MODES.index("both" if i == 0 else "thumb")
        assert set(z["mode"][1:].tolist()) == {0, 1, 2} and len(z["label"]) == 7
        assert np.all((z["label"] >= 0) & (z["label"] <= 1))
        np.testing.assert_array_equal(z["object_pose"], states.object_pose[i])
        # the own condition's label, recomputed by the planner's check with the state's seed
        seed = cell_seed(1, row["cell_key"])
        cell = scene_cell(scene, states.object_pose[i], seed, p)
        active = np.abs(own[i]).max(1) < INVALID_TOKEN / 2
        feas = complete_at(scene, models, own[i], active, states.object_pose[i], 3, seed, p,
                           int(p["plan"]["check_restarts"]), cell)[2]
        assert z["label"][0] == pytest.approx(feas.mean())
        for a in range(1, len(z["label"])):  # the top-scored picks of one mode are spaced
            for b in range(1, a):
                if z["mode"][a] == z["mode"][b]:
                    d = max(np.abs(z["thumb"][a] - z["thumb"][b]).max(), np.abs(z["index"][a] - z["index"][b]).max())
                    assert d >= 0.01
    again = run_state_labels([tmp_path / "runs"], tmp_path / "state_labels", p, root, root / "datagen", cfg)
    assert again["params_hash"] == m["params_hash"]
    assert json.loads((tmp_path / "state_labels" / "timings.json").read_text())["states_computed"] == 0
    first = json.loads((root / "labels" / "labels.json").read_text())
    s = run_train_score(p, [root / "labels", tmp_path / "state_labels"], root / "pretrain", tmp_path / "score",
                        progress=False)
    assert s["labels"]["train"] + s["labels"]["val"] == first["totals"]["labels"] + m["totals"]["labels"]


def test_the_command_refuses_a_folder_of_no_runs_in_one_line(tmp_path, capsys):
    from pregrasp.cli.main import main

    rc = main(["plan-labels", "--runs", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out"),
               "--profile", "smoke"])
    err = capsys.readouterr().err
    assert rc == 2 and "no plan runs" in err and str(tmp_path / "nowhere") in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_scene_poses_are_labelled_with_the_grasps_certified_there(brick_chain, tmp_path):
    """Hand-made poses of a scene are states with no finger on: their conditions are the
    top-scored ones and, per certified grasp the seed search finds there (recomputed
    independently), its pair and each finger alone; a pose inside the table is refused naming
    it, before anything is written; a rerun resumes."""
    from datagen.stage import cell_seed
    from plan.planner import scene_cell
    from plan.pose_probe import CERTIFIED_MIN_ANGLE_DEG, ProbePose, grasps_exist
    from plan.scene import load_scene

    p, root = brick_chain
    poses = [ProbePose.parse("start"), ProbePose.parse("x3:0.03,0,0")]
    cfg = StateLabelConfig(per_mode=1, completions=2, seed=3, certified=2)
    with pytest.raises(StageError, match="'sunk'.*into the environment"):
        run_state_labels([], tmp_path / "bad", p, root, root / "datagen", cfg,
                         poses={"sanity_foam_brick": poses + [ProbePose.parse("sunk:0,0,-0.02")]})
    assert not (tmp_path / "bad").exists()
    m = run_state_labels([], tmp_path / "poses", p, root, root / "datagen", cfg, poses={"sanity_foam_brick": poses})
    assert [r["pose"] for r in m["cells"]] == ["start", "x3"]
    scene = load_scene("sanity_foam_brick", p)
    found = 0
    for row, pose in zip(m["cells"], poses):
        z = np.load(tmp_path / "poses" / "shards" / f"{row['cell_key']}.npz")
        assert not z["own_contacts"].any()  # no finger on at a given pose
        T = pose.pose(scene.object_pose)
        np.testing.assert_allclose(z["object_pose"], T)
        cell = scene_cell(scene, T, cell_seed(3, row["cell_key"]), p)
        grasps = grasps_exist(cell, p, 2, CERTIFIED_MIN_ANGLE_DEG)[1]
        c = z["certified"]
        assert c.sum() == 3 * len(grasps) == row["certified"] and not c[:3].any()  # after the 3 top-scored
        for k, m_ in enumerate(MODES):  # per mode block: each grasp's fingers that mode gives
            blk = slice(3 + k * len(grasps), 3 + (k + 1) * len(grasps))
            assert (z["mode"][blk] == k).all()
            for f, name in enumerate(("thumb", "index")):
                want = grasps[:, f] if m_ in ("both", name) else np.full((len(grasps), 3), INVALID_TOKEN)
                np.testing.assert_allclose(z[name][blk], want)
        found += len(grasps)
    assert found > 0  # the brick standing on its table: the search certifies grasps there
    run_state_labels([], tmp_path / "poses", p, root, root / "datagen", cfg, poses={"sanity_foam_brick": poses})
    assert json.loads((tmp_path / "poses" / "timings.json").read_text())["states_computed"] == 0


def test_the_command_refuses_scene_poses_given_by_halves_or_an_unknown_manifest_in_one_line(tmp_path, capsys):
    from pregrasp.cli.main import main

    for args, want in ((["--scenario", "sanity_foam_brick"], "--pose"), (["--pose", "a:0.01,0,0"], "--scenario"),
                       (["--poses-from", "no_such_poses"], "ladder_slides")):
        rc = main(["plan-labels", *args, "--out", str(tmp_path / "out"), "--profile", "smoke"])
        err = capsys.readouterr().err
        assert rc == 2 and want in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "out").exists()
