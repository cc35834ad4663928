"""Training stages end to end at a tiny size: completion checks on a hand-made case, labels,
seeded reruns, and adding an object (only its cells are computed)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pregrasp.errors import ManifestError, StageError  # noqa: E402
from pregrasp.params import resolve_params  # noqa: E402

BASE = resolve_params("params.yaml", "smoke")


def _tiny(objects):
    p = copy.deepcopy(BASE)
    p["executor"] = {"backend": "serial"}
    p["datagen"].update({"objects": objects, "contexts": ["table"], "grasps_per_cell": 8,
                         "max_attempts_per_cell": 400})
    t = p["train"]
    t["cloud_points"] = 128
    t["encoder"].update({"sa1_centres": 32, "sa2_centres": 8, "sa1_mlp": [16, 32], "sa2_mlp": [32, 32],
                         "global_mlp": [32, 64]})
    t["cvae"].update({"epochs": 3, "hidden": [64], "holdout_objects": [], "eval_grasps_per_cell": 1,
                      "samples": 4})
    t["labels"].update({"per_cell": 3, "completions": 4})
    t["pretrain"].update({"epochs": 2, "clouds_per_context": 1, "queries_per_cloud": 16})
    t["score"].update({"epochs": 2, "variants": ["full", "no_pretrain"], "hidden": [32]})
    return p


class FakeGenerator:
    """Stands in for a CVAE: returns fixed completions, so the label is known in advance."""

    mode = "both"

    def __init__(self, tips):
        self.tips = torch.as_tensor(tips)

    def complete(self, cloud, thumb, index, n, generator=None):
        return self.tips[None].expand(len(thumb), -1, -1, -1)[:, :n]


@pytest.fixture(scope="module")
def cell_and_batch(hand):
    from datagen.cell import PreparedCell
    from datagen.generation import generate_cell

    batch = generate_cell("036_wood_block", "table", (1.0, 1.0, 1.0), 6, 1500, 11, BASE)
    assert len(batch) >= 2
    return PreparedCell("036_wood_block", "table", (1.0, 1.0, 1.0), 11, BASE, None), batch


def test_fine_tuning_starts_from_the_given_generator_and_oversamples_the_focus(tmp_path, hand):
    """``train.cvae.init_from``: at a zero learning rate the fine-tuned generator is the one it
    started from, weight for weight (so the weights were loaded, not refitted); a generator of
    another width, or a focus object the dataset lacks, is refused naming the field, with nothing
    written. ``focus_repeat`` copies exactly the focus object's grasps."""
    from datagen.stage import run_datagen
    from train.cvae_stage import focus_repeats, run_train_cvae

    p = _tiny(["036_wood_block"])
    run_datagen(p, tmp_path / "datagen")
    run_train_cvae(p, tmp_path / "datagen", tmp_path / "start", progress=False, modes=("thumb",))
    tuned = copy.deepcopy(p)
    tuned["train"]["cvae"].update({"init_from": str(tmp_path / "start"), "lr": 0.0, "epochs": 1,
                                   "focus_objects": ["036_wood_block"], "focus_repeat": 2})
    rec = run_train_cvae(tuned, tmp_path / "datagen", tmp_path / "tuned", progress=False, modes=("thumb",))
    assert rec["models"]["thumb"]["init_from"] == str(tmp_path / "start")
    sd = [torch.load(d / "cvae_thumb.ckpt", weights_only=False)["state_dict"]
          for d in (tmp_path / "start", tmp_path / "tuned")]
    assert sd[0].keys() == sd[1].keys() and all(torch.equal(sd[0][k], sd[1][k]) for k in sd[0])
    moved = copy.deepcopy(tuned)
    moved["train"]["cvae"]["lr"] = 1e-3
    run_train_cvae(moved, tmp_path / "datagen", tmp_path / "moved", progress=False, modes=("thumb",))
    sd2 = torch.load(tmp_path / "moved" / "cvae_thumb.ckpt", weights_only=False)["state_dict"]
    assert any(not torch.equal(sd[0][k], sd2[k]) for k in sd[0])
    wider = copy.deepcopy(tuned)
    wider["train"]["cvae"]["hidden"] = [32]
    with pytest.raises(StageError, match="layers differ") as e:
        run_train_cvae(wider, tmp_path / "datagen", tmp_path / "bad", progress=False, modes=("thumb",))
    assert "train.cvae.init_from" in str(e.value) and not (tmp_path / "bad").exists()
    absent = copy.deepcopy(tuned)
    absent["train"]["cvae"]["focus_objects"] = ["strip"]
    with pytest.raises(StageError, match="no grasps of strip") as e:
        run_train_cvae(absent, tmp_path / "datagen", tmp_path / "bad", progress=False, modes=("thumb",))
    assert "train.cvae.focus_objects" in str(e.value) and not (tmp_path / "bad").exists()
    ids = np.array(["a", "b", "a", "c"])
    assert focus_repeats(ids, {"focus_objects": ["a"], "focus_repeat": 5}).tolist() == [5, 1, 5, 1]
    assert focus_repeats(ids, {}) is None
    with pytest.raises(StageError, match="train.cvae.focus_repeat"):
        focus_repeats(ids, {"focus_objects": ["a"], "focus_repeat": 0})


def test_check_recertifies_dataset_grasps_independently(cell_and_batch, hand):
    from datagen.grasp_check import check_grasps
    from datagen.grasp_library import GraspLibrary

    cell, b = cell_and_batch
    lib = GraspLibrary(b.contacts, b.hand_q, np.repeat(b.object_pose[None], len(b), 0))
    r = check_grasps(cell, b.contacts, library=lib)
    assert r.feasible.mean() >= 0.5
    T = cell.T
    for k in np.flatnonzero(r.feasible):  # pinocchio, not our FK, puts the tips on the contacts
        tips = hand.fingertips_pinocchio(r.hand_q[k])
        world = r.contacts[k] @ T[:3, :3].T + T[:3, 3]
        assert np.linalg.norm(tips - world, axis=1).max() <= 0.005
    squashed = np.repeat(b.contacts[:1, :1], 5, axis=1)  # five fingers on one point
    far = b.contacts[:1] * 0 + cell.pts[cell.clear_of_obstacles][0]  # same
    r2 = check_grasps(cell, np.concatenate([squashed, far]), library=lib)
    assert not r2.feasible.any() and set(r2.reason) == {"spacing"}


def test_label_of_a_hand_made_case(cell_and_batch):
    """Ten completions that are a certified grasp and ten that put all fingers on one point: 0.5."""
    from datagen.grasp_check import check_grasps
    from datagen.grasp_library import GraspLibrary
    from train.completion import feasible_completions

    cell, b = cell_and_batch
    lib = GraspLibrary(b.contacts, b.hand_q, np.repeat(b.object_pose[None], len(b), 0))
    ok = check_grasps(cell, b.contacts, library=lib).feasible
    good = b.contacts[int(np.argmax(ok))]
    bad = np.repeat(good[:1], 5, axis=0)
    fake = FakeGenerator(np.stack([good] * 10 + [bad] * 10))
    f = feasible_completions(fake, cell, cell.pts[:128], good[None, 0], good[None, 1], 20, 0, lib)
    assert f.shape == (1, 20)
    assert f[0, :10].all() and not f[0, 10:].any()
    assert f.mean() == 0.5


def _pipeline(p, root):
    from datagen.stage import run_datagen
    from train.cvae_stage import run_train_cvae
    from train.pretrain_stage import run_pretrain
    from train.score_labels import run_score_labels
    from train.score_stage import run_train_score

    d = run_datagen(p, root / "datagen")
    c = run_train_cvae(p, root / "datagen", root / "cvae", progress=False)
    run_score_labels(p, root / "datagen", root / "cvae", root / "labels")
    run_pretrain(p, root / "datagen", root / "pretrain", progress=False)
    s = run_train_score(p, root / "labels", root / "pretrain", root / "score", progress=False)
    return d, c, s


def test_add_an_object_and_retrain(tmp_path, hand, monkeypatch):
    """The retrain story: a new object's cells are computed, the others resumed untouched, models
    retrain; and a seeded rerun of the training gives the same metrics."""
    from train.checkpoint import load_model
    from train.cvae_stage import run_train_cvae

    p1 = _tiny(["036_wood_block"])
    d1, c1, s1 = _pipeline(p1, tmp_path)
    assert d1["done"] == ["036_wood_block__table__s1.000-1.000-1.000"]
    old = {f"{d}/{f.name}": (f.stat().st_mtime_ns, f.read_bytes()) for d in ("datagen/shards", "labels/shards")
           for f in (tmp_path / d).glob("*.npz")}
    assert len(old) == 3  # one datagen shard, two label shards (table, free)
    # seeded: the same inputs train to the same metrics
    again = run_train_cvae(p1, tmp_path / "datagen", tmp_path / "cvae_again", progress=False)
    assert again["models"] == {k: {**v, "fit_s": again["models"][k]["fit_s"],
                                   "completions_per_s": again["models"][k]["completions_per_s"]}
                               for k, v in c1["models"].items()}
    # one generator fitted alone is the full run's (each mode seeded as there), and so are its figures
    alone = run_train_cvae(p1, tmp_path / "datagen", tmp_path / "cvae_thumb", progress=False, modes=("thumb",))
    assert alone["modes"] == ["thumb"] and set(alone["models"]) == {"thumb"}
    assert sorted(f.name for f in (tmp_path / "cvae_thumb").glob("*.ckpt")) == ["cvae_thumb.ckpt"]
    sd = [torch.load(d / "cvae_thumb.ckpt", weights_only=False)["state_dict"]
          for d in (tmp_path / "cvae_again", tmp_path / "cvae_thumb")]
    assert sd[0].keys() == sd[1].keys() and all(torch.equal(sd[0][k], sd[1][k]) for k in sd[0])
    for which, r in alone["completion_feasibility"].items():
        assert set(r["by_mode"]) == {"thumb"}
        full_thumb = again["completion_feasibility"][which]["by_mode"]["thumb"]
        assert {k: v for k, v in r["by_mode"]["thumb"].items() if k != "checks_per_s"} == \
            {k: v for k, v in full_thumb.items() if k != "checks_per_s"}
    # the other two fitted one at a time into the same folder: its record is the full run's
    run_train_cvae(p1, tmp_path / "datagen", tmp_path / "cvae_thumb", progress=False, modes=("both",))
    merged = run_train_cvae(p1, tmp_path / "datagen", tmp_path / "cvae_thumb", progress=False, modes=("index",))
    on_disk = json.loads((tmp_path / "cvae_thumb" / "metrics.json").read_text())
    assert on_disk == merged and merged["modes"] == list(again["modes"])
    assert set(merged["models"]) == set(again["models"])
    for which, r in again["completion_feasibility"].items():
        got = merged["completion_feasibility"][which]
        assert got["mean"] == r["mean"] and got["check_recall_on_dataset_grasps"] == r["check_recall_on_dataset_grasps"]
        assert {m: {k: v for k, v in b.items() if k != "checks_per_s"} for m, b in got["by_mode"].items()} == \
            {m: {k: v for k, v in b.items() if k != "checks_per_s"} for m, b in r["by_mode"].items()}
    with pytest.raises(StageError, match="unknown mode"):
        run_train_cvae(p1, tmp_path / "datagen", tmp_path / "cvae_bad", progress=False, modes=("thumbs",))
    assert not (tmp_path / "cvae_bad").exists()  # refused before anything is written
    cascading = {**p1, "train": {**p1["train"], "completion_check": {**(p1["train"].get("completion_check") or {}),
                                                                     "cascade": True}}}
    with pytest.raises(StageError, match="pair generator"):
        run_train_cvae(cascading, tmp_path / "datagen", tmp_path / "cvae_bad", progress=False, modes=("thumb",))
    assert not (tmp_path / "cvae_bad").exists()
    # the standalone evaluation, at the training run's own size, reproduces its figures
    from train.cvae_stage import evaluate_generators

    def rates(cf):  # without the timing
        return {w: {**r, "by_mode": {m: {k: v for k, v in b.items() if k != "checks_per_s"}
                                     for m, b in r["by_mode"].items()}} for w, r in cf.items()}

    ev = evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again")
    assert rates(ev["completion_feasibility"]) == rates(again["completion_feasibility"])
    assert ev["completion_check"] == again["completion_check"]  # both record the check they drew with
    pooled = evaluate_generators({**p1, "executor": {"backend": "local", "workers": 2}}, tmp_path / "datagen",
                                 tmp_path / "cvae_again")
    assert rates(pooled["completion_feasibility"]) == rates(ev["completion_feasibility"])  # any backend, same figures
    assert ev["completion_feasibility"]["seen"]["by_mode"]["both"]["grasps"] >= 1
    for b in ev["completion_feasibility"]["seen"]["by_mode"].values():  # every failure has one first reason
        assert abs(sum(b["failures"].values()) - (1 - b["rate"])) < 1e-3, b
        per = b["by_object"]  # the per-object rates, weighted by their grasps, are the mode's
        assert sum(o["grasps"] for o in per.values()) == b["grasps"]
        assert abs(sum(o["rate"] * o["grasps"] for o in per.values()) / b["grasps"] - b["rate"]) < 1e-3, b
    only = evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again", splits=("unseen",))
    assert set(only["completion_feasibility"]) == {"unseen"}  # drawn as in the full evaluation
    assert rates(only["completion_feasibility"])["unseen"] == rates(ev["completion_feasibility"])["unseen"]
    with pytest.raises(StageError, match="unknown split"):
        evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again", splits=("unsene",))
    # one refitted generator checked alone: its figures as in the full evaluation, the others absent
    thumb = evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again", splits=("seen",),
                                modes=("thumb",))
    got = rates(thumb["completion_feasibility"])["seen"]
    full = rates(ev["completion_feasibility"])["seen"]
    assert thumb["modes"] == ["thumb"] and set(got["by_mode"]) == {"thumb"}
    assert got["by_mode"]["thumb"] == full["by_mode"]["thumb"]
    assert got["check_recall_on_dataset_grasps"] == full["check_recall_on_dataset_grasps"]
    with pytest.raises(StageError, match="unknown mode"):
        evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again", modes=("thumbs",))
    novel = ev["completion_feasibility"]["seen_novel"]["by_mode"]
    assert all(0 <= b["of_seen"] <= 1 and (b["rate"] is None) == (b["grasps"] == 0) for b in novel.values())
    # generators of this dataset on another (other certification settings): refused, unless asked for
    from datagen.stage import run_datagen

    other = copy.deepcopy(p1)
    other["datagen"]["f_min_N"] = 0.6
    run_datagen(other, tmp_path / "datagen_other")
    with pytest.raises(StageError, match="params_hash"):
        evaluate_generators(p1, tmp_path / "datagen_other", tmp_path / "cvae_again")
    cross = evaluate_generators(p1, tmp_path / "datagen_other", tmp_path / "cvae_again", max_grasps=2,
                                other_dataset=True)
    assert cross["generators_dataset_params_hash"] == c1["dataset_params_hash"] != cross["dataset_params_hash"]
    # the same generators with other completion settings: they load, and the output says which
    casc = evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again", max_grasps=2,
                               check_override={"cascade": True})
    assert casc["completion_check"]["cascade"] and not ev["completion_check"].get("cascade", False)
    assert all(0 <= b["rate"] <= 1 for b in casc["completion_feasibility"]["seen"]["by_mode"].values())
    with pytest.raises(ManifestError, match="train.completion_check"):
        evaluate_generators(p1, tmp_path / "datagen", tmp_path / "cvae_again", check_override={"cascad": True})
    p2 = _tiny(["036_wood_block", "book"])
    d2, c2, s2 = _pipeline(p2, tmp_path)
    assert d2["skipped"] == ["036_wood_block__table__s1.000-1.000-1.000"]
    assert d2["done"] == ["book__table__s1.000-1.000-1.000"]
    t = json.loads((tmp_path / "labels" / "timings.json").read_text())
    assert (t["cells_computed"], t["cells_resumed"]) == (2, 2)
    for d in ("datagen/shards", "labels/shards"):
        for f in (tmp_path / d).glob("*.npz"):
            if f"{d}/{f.name}" in old:
                assert (f.stat().st_mtime_ns, f.read_bytes()) == old[f"{d}/{f.name}"], f.name
    labels = json.loads((tmp_path / "labels" / "labels.json").read_text())
    assert {r["object_id"] for r in labels["cells"]} == {"036_wood_block", "book"}
    assert set(s2["variants"]) == {"full", "no_pretrain"}
    m = load_model(tmp_path / "score" / "score_full.ckpt", "score", expect_hash=s2["params_hash"])
    assert m.hparams.variant == "full"
    # the stage hands every CVAE setting to the model: predict_absent reaches the checkpoint
    g = load_model(tmp_path / "cvae" / "cvae_index.ckpt", "cvae", expect_hash=c2["params_hash"])
    assert p2["train"]["cvae"]["predict_absent"] and g.fingers == (0, 2, 3, 4)
    # adding an in-between state labels that state's cells only; the others' shards stay as they were
    from train.score_labels import run_score_labels

    before = {f.name: f.read_bytes() for f in (tmp_path / "labels/shards").glob("*.npz")}
    p3 = copy.deepcopy(p2)
    p3["train"]["labels"]["states"] = ["flat@0.25"]
    m3 = run_score_labels(p3, tmp_path / "datagen", tmp_path / "cvae", tmp_path / "labels")
    t = json.loads((tmp_path / "labels" / "timings.json").read_text())
    assert (t["cells_computed"], t["cells_resumed"]) == (2, 4)  # one flat cell per object and scale
    assert {r["context_id"] for r in m3["cells"]} == {"table", "free", "flat@0.25"}
    assert m3["params_hash"] != labels["params_hash"]  # the label set itself did change
    for name, data in before.items():
        assert (tmp_path / "labels/shards" / name).read_bytes() == data, name
    # state cells drawn from grasps certified in the state: only they are labelled again
    p4 = copy.deepcopy(p3)
    p4["train"]["labels"].update({"state_grasps": "certified", "state_per_cell": 5})
    m4 = run_score_labels(p4, tmp_path / "datagen", tmp_path / "cvae", tmp_path / "labels")
    t = json.loads((tmp_path / "labels" / "timings.json").read_text())
    assert (t["cells_computed"], t["cells_resumed"]) == (2, 4)
    assert {(r["context_id"] == "flat@0.25", r["n_labels"]) for r in m4["cells"]} == {(True, 5), (False, 3)}
    p4["train"]["labels"]["state_grasps"] = "nearby"
    with pytest.raises(StageError, match="train.labels.state_grasps"):
        run_score_labels(p4, tmp_path / "datagen", tmp_path / "cvae", tmp_path / "labels")
    # other code that decides a label (an edited check): every shard is made again
    import train.score_labels

    p4["train"]["labels"]["state_grasps"] = "certified"
    assert m4["code_version"] == train.score_labels.code_version()
    monkeypatch.setattr(train.score_labels, "code_version", lambda: "edited")
    m5 = run_score_labels(p4, tmp_path / "datagen", tmp_path / "cvae", tmp_path / "labels")
    t = json.loads((tmp_path / "labels" / "timings.json").read_text())
    assert (t["cells_computed"], t["cells_resumed"]) == (6, 0)
    assert m5["code_version"] == "edited" and m5["params_hash"] != m4["params_hash"]


def test_exposed_projection_skips_occluded_faces(cell_and_batch):
    from datagen.grasp_check import check_grasps
    from datagen.surface_projection import project

    cell, b = cell_and_batch
    hidden = np.flatnonzero(~cell.clear_of_obstacles)
    assert len(hidden) > 0  # the face the block lies on
    p = cell.pts[hidden[:20]]
    near, _ = project(cell, p)
    assert (~cell.clear_of_obstacles[near]).all()
    exp, d = project(cell, p, exposed=True)
    assert cell.clear_of_obstacles[exp].all()
    clear = cell.pts[cell.clear_of_obstacles]
    brute = np.linalg.norm(p[:, None] - clear[None], axis=-1).min(1)  # the nearest exposed sample, by brute force
    assert np.allclose(d, brute)
    g = b.contacts[:1].copy()
    g[0, 3] = p[0]  # the ring finger under the block
    assert check_grasps(cell, g).reason[0] == "occluded_contact"
    assert check_grasps(cell, g, exposed=True).reason[0] != "occluded_contact"
    # nothing exposed at all (a 2 mm ruler on a table): every grasp is occluded, no crash
    import copy
    from dataclasses import replace

    from datagen.cell import clear_of_boxes
    from pregrasp.hand.hand_geometry import Box

    buried = copy.copy(cell)  # a box swallowing the whole object, the cell's caches dropped
    T = np.eye(4)
    T[:3, 3] = cell.T[:3, 3]
    buried.ctx = replace(cell.ctx, boxes=[*cell.ctx.boxes, Box(pose=T, half_extents_m=np.full(3, 1.0))])
    buried.clear_of_obstacles = clear_of_boxes(buried.to_world(cell.pts), buried.ctx.boxes, 0.008)
    assert not buried.clear_of_obstacles.any()
    for cached in ("_exposed", "_surface"):
        buried.__dict__.pop(cached, None)
    assert buried.exposed is None
    for how in ("mesh", "samples"):
        assert set(check_grasps(buried, b.contacts, exposed=True, projection=how).reason) == {"occluded_contact"}


def test_refinement_slides_only_free_fingers_and_its_grasps_certify(cell_and_batch, hand):
    from datagen.grasp_check import check_grasps
    from datagen.grasp_library import GraspLibrary
    from datagen.grasp_refine import RefineConfig, refine_grasps
    from datagen.surface_projection import project, projected_contacts
    from pregrasp.feasibility.wrench_lp import wrench_lp_margin

    cell, b = cell_and_batch
    lib = GraspLibrary(b.contacts, b.hand_q, np.repeat(b.object_pose[None], len(b), 0))
    rng = np.random.default_rng(3)
    props = np.repeat(b.contacts, 4, axis=0)
    props[:, 2:] += rng.normal(scale=0.012, size=props[:, 2:].shape)  # middle, ring, little off by ~2 cm
    props = np.concatenate([b.contacts, props])  # the certified grasps themselves, refined too
    act = np.ones((len(props), 5), bool)
    fixed = np.zeros_like(act)
    fixed[:, :2] = True
    cfg = RefineConfig(max_slide_m=0.03)
    r = refine_grasps(cell, props, act, fixed, cfg, restarts=8, seed=0, library=lib)
    c0, _, _ = projected_contacts(cell, props, act)  # where the check puts them (the mesh)
    assert np.array_equal(r.tips[:, :2], c0[:, :2])  # thumb and index never move
    idx, d = project(cell, r.tips[:, 2:], exposed=True)
    assert np.allclose(d, 0.0) and cell.clear_of_obstacles[idx].all()  # slid onto exposed samples
    assert r.slide_m.max() <= cfg.max_slide_m + 0.01  # the bound, plus at most a sample spacing
    # what refinement promises: a configuration that puts every fingertip on its refined contact
    p, _ = hand.kinematics.forward(r.q)
    T = cell.T
    err = np.linalg.norm(p - (r.tips @ T[:3, :3].T + T[:3, 3]), axis=-1).max(1)
    assert np.mean(err < 0.002) >= 0.5
    res = check_grasps(cell, r.tips, act, restarts=8, library=lib, q_init=r.q, candidates=8)
    assert res.feasible.any()
    for k in np.flatnonzero(res.feasible):  # independently: HiGHS wrench closure, pinocchio fingertips
        c, n = res.contacts[k], res.normals[k]
        assert wrench_lp_margin(c, n, cell.wcfg.mu) > 1e-6
        tips = hand.fingertips_pinocchio(res.hand_q[k])
        assert np.linalg.norm(tips - (c @ T[:3, :3].T + T[:3, 3]), axis=1).max() <= 0.005


def test_a_pinch_across_a_thin_part_is_two_contacts_and_pads_side_by_side_are_one():
    """The spacing rule: two contacts nearer than 12 mm are one, unless they press from opposite
    sides. Checked on hand-made contacts and in the check itself, on a 2 mm strip over a table
    edge with the pad rule: thumb under, index over the overhang (2 mm apart) passes the spacing
    test; index and middle 5 mm apart on the top face, or on two faces at right angles, do not."""
    from datagen.cell import PreparedCell, crowded
    from datagen.grasp_check import check_grasps

    up, down, side = [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]
    pinch = np.array([[0.0, 0.0, -0.001], [0.0, 0.0, 0.001], [0.03, 0.0, 0.001]])
    assert not crowded(pinch, np.array([down, up, up]))
    # the index 5 mm off the thumb, pressing the same way
    assert crowded(pinch + [[0, 0, 0], [0.005, 0, 0], [0, 0, 0]], np.array([up, up, up]))
    assert crowded(np.array([[0.0, 0.0, 0.001], [0.0, 0.005, 0.0], [0.05, 0.0, 0.0]]), np.array([up, side, up]))
    both = np.stack([np.array([down, up, up]), np.array([up, up, up])])
    assert crowded(np.stack([pinch, pinch]), both).tolist() == [False, True]  # batched as the seed search calls it

    p = copy.deepcopy(BASE)
    p["datagen"]["contact_rule"] = "pad"
    cell = PreparedCell("strip", "lying_edge", (1.0, 0.5, 1.0), 0, p, None)
    assert cell.contact_rule == "pad"
    # object frame: the strip's +x end overhangs the table edge by 10 cm, faces at z = +-1.5 mm
    x = 0.12
    tips = np.array([[x, 0.0, -0.0015], [x, 0.0, 0.0015], [x + 0.02, 0.0, 0.0015], [x - 0.02, 0.0, 0.0015],
                     [x + 0.025, 0.0, 0.0015]])
    side_by_side = tips.copy()
    side_by_side[2] = [x + 0.005, 0.0, 0.0015]  # the middle 5 mm from the index, on the same face
    active = np.array([[1, 1, 1, 0, 0], [1, 1, 1, 0, 0]], bool)
    r = check_grasps(cell, np.stack([tips, side_by_side]), active, restarts=1)
    assert r.reason[0] != "spacing" and r.reason[1] == "spacing"
    far = copy.deepcopy(BASE)
    assert PreparedCell("strip", "lying_edge", (1.0, 0.5, 1.0), 0, far, None).contact_rule == "distance"


def test_datagen_contact_rule_is_checked_with_the_params():
    from datagen.stage import plan_cells

    p = copy.deepcopy(BASE)
    p["datagen"]["contact_rule"] = "padded"
    with pytest.raises(ManifestError, match="distance, pad") as e:
        plan_cells(p, params_path="params.yaml")
    assert "datagen.contact_rule" in str(e.value)


def test_pad_rule_lets_a_pad_press_a_thin_object_from_above():
    """A 2 mm ruler on a table: its top face is pressable (pad rule), its underside and its 2 mm
    edges are not; the distance rule calls all of it occluded. A face flush with a wall stays
    occluded under both."""
    from datagen.cell import CONTACT_CLEARANCE_M, clear_of_boxes, pad_clear_of_boxes
    from datagen.contexts import _box

    table = _box([0.0, 0.0, -0.05], [0.5, 0.5, 0.05])
    wall = _box([0.2, 0.0, 0.1], [0.01, 0.5, 0.1])  # its face at x = 0.19
    pts = np.array([[0.0, 0.0, 0.002], [0.0, 0.0, 0.0], [0.05, 0.014, 0.001], [0.19, 0.0, 0.05]])
    nrm = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    pad = pad_clear_of_boxes(pts, nrm, [table, wall], CONTACT_CLEARANCE_M)
    dist = clear_of_boxes(pts, [table, wall], CONTACT_CLEARANCE_M)
    assert pad.tolist() == [True, False, False, False]
    assert dist.tolist() == [False, False, False, False]


class _FakeScoreNet:
    """A score that rises as the thumb nears ``target``: the best conditions are known in advance."""

    def __init__(self, target):
        self.target = torch.as_tensor(target, dtype=torch.float32)

    def features(self, clouds):
        return torch.zeros(len(clouds), 1)

    def score(self, feat, cond):
        return torch.exp(-torch.linalg.norm(cond[:, :3] - self.target, dim=1))


class _FakeScore:
    def __init__(self, target):
        self.net = _FakeScoreNet(target)


def test_mining_picks_the_most_confident_spaced_conditions_of_each_mode(cell_and_batch):
    from train.cvae import INVALID_TOKEN, MODES
    from train.label_mining import MiningConfig, mine_conditions, random_conditions

    cell, _ = cell_and_batch
    target = cell.pts[np.flatnonzero(cell.clear_of_obstacles)[0]]
    cfg = MiningConfig(per_cell=5, candidates=512, min_spacing_m=0.01)
    pts = cell.pts
    modes, thumb, index, s = mine_conditions(_FakeScore(target), pts, cell, 64, cfg, np.random.default_rng(3), 0)
    # the same candidates, drawn again from the same generator state
    cm, ct, _ = random_conditions(pts, np.flatnonzero(cell.clear_of_obstacles), 512, np.random.default_rng(3))
    all_s = np.exp(-np.linalg.norm(ct - target, axis=1))
    assert len(modes) == 5
    assert list(np.bincount(modes, minlength=3)) == [2, 2, 1]  # the modes take turns: thumb, index, both, ...
    for m in range(3):
        mine = np.flatnonzero(modes == m)
        assert np.isclose(s[mine[0]], all_s[cm == m].max(), atol=1e-6)  # each mode's best first
        assert np.all(np.diff(s[mine]) <= 1e-9)
    eligible = cell.pts[cell.clear_of_obstacles]
    for i in range(5):
        given = index[i] if modes[i] == MODES.index("index") else thumb[i]
        assert np.min(np.linalg.norm(eligible - given, axis=1)) < 1e-9  # on a touchable surface sample
        if modes[i] == MODES.index("thumb"):
            assert np.all(index[i] == INVALID_TOKEN)
        if modes[i] == MODES.index("index"):
            assert np.all(thumb[i] == INVALID_TOKEN)
        for j in range(i):
            if modes[i] == modes[j]:
                assert max(np.abs(thumb[i] - thumb[j]).max(), np.abs(index[i] - index[j]).max()) >= 0.01


def test_mining_round_labels_and_retrains_on_both_sets(tmp_path, hand):
    """A mining round labels the score's own choices in every cell, resumes, and a score function
    fitted on both label sets loads only with both."""
    from pregrasp.errors import PregraspError
    from train.inference import load_score, score_label_dirs
    from train.score_labels import run_score_labels
    from train.score_stage import run_train_score

    p = _tiny(["036_wood_block"])
    p["train"]["mining"] = {"per_cell": 2, "candidates": 64, "variant": "full"}
    _pipeline(p, tmp_path)
    m = run_score_labels(p, tmp_path / "datagen", tmp_path / "cvae", tmp_path / "mined", score_dir=tmp_path / "score")
    first = json.loads((tmp_path / "labels" / "labels.json").read_text())
    assert m["params_hash"] != first["params_hash"] and m["mined_score_params_hash"]
    assert m["totals"]["labels"] == 2 * len(first["cells"])
    for row in m["cells"]:
        z = np.load(tmp_path / "mined" / "shards" / f"{row['cell_key']}.npz")
        assert not z["from_dataset"].any() and np.all((z["label"] >= 0) & (z["label"] <= 1))
    again = run_score_labels(p, tmp_path / "datagen", tmp_path / "cvae", tmp_path / "mined",
                             score_dir=tmp_path / "score")
    assert again["params_hash"] == m["params_hash"]
    assert json.loads((tmp_path / "mined" / "timings.json").read_text())["cells_computed"] == 0
    s = run_train_score(p, [tmp_path / "labels", tmp_path / "mined"], tmp_path / "pretrain", tmp_path / "score2",
                        progress=False)
    assert s["label_sets"] == ["labels", "mined"]
    assert s["labels"]["train"] + s["labels"]["val"] == m["totals"]["labels"] + first["totals"]["labels"]
    load_score(p, tmp_path / "score2", [tmp_path / "labels", tmp_path / "mined"], "full")
    with pytest.raises(PregraspError):
        load_score(p, tmp_path / "score2", tmp_path / "labels", "full")
    (tmp_path / "models").mkdir()  # a models folder names the label sets of its score function itself
    (tmp_path / "score2").rename(tmp_path / "models" / "score")
    assert score_label_dirs(tmp_path / "models") == [tmp_path / "models" / "labels", tmp_path / "models" / "mined"]
    assert score_label_dirs(tmp_path) == [tmp_path / "labels"]  # a score function from before: one set


def test_a_score_variant_fitted_alone_is_the_one_fitted_beside_the_others(tmp_path, hand):
    """Which variants a run lists changes neither a variant's weights nor its hash: the planner's
    variant fitted alone loads with the params that list them all, and is the same model."""
    from train.inference import load_score
    from train.score_stage import run_train_score

    p = _tiny(["036_wood_block"])
    _pipeline(p, tmp_path)
    alone = copy.deepcopy(p)
    alone["train"]["score"]["variants"] = ["no_pretrain"]
    run_train_score(alone, tmp_path / "labels", tmp_path / "pretrain", tmp_path / "alone", progress=False)
    both = load_score(p, tmp_path / "score", tmp_path / "labels", "no_pretrain").state_dict()
    one = load_score(p, tmp_path / "alone", tmp_path / "labels", "no_pretrain").state_dict()
    assert both.keys() == one.keys()
    assert all(torch.equal(both[k], one[k]) for k in both)
    other = copy.deepcopy(p)
    other["train"]["score"]["epochs"] = 3  # a setting of the fit itself still refuses it
    with pytest.raises(StageError):
        load_score(other, tmp_path / "alone", tmp_path / "labels", "no_pretrain")


def test_unbalanced_mining_is_one_ranking(cell_and_batch):
    from train.label_mining import MiningConfig, mine_conditions, random_conditions

    cell, _ = cell_and_batch
    target = cell.pts[np.flatnonzero(cell.clear_of_obstacles)[0]]
    cfg = MiningConfig(per_cell=4, candidates=512, balanced=False)
    _, _, _, s = mine_conditions(_FakeScore(target), cell.pts, cell, 64, cfg, np.random.default_rng(3), 0)
    cm, ct, _ = random_conditions(cell.pts, np.flatnonzero(cell.clear_of_obstacles), 512, np.random.default_rng(3))
    assert np.isclose(s[0], np.exp(-np.linalg.norm(ct - target, axis=1)).max()) and np.all(np.diff(s) <= 1e-9)


def test_novel_conditions_are_those_no_training_grasp_shares():
    """A held-out grasp whose thumb a training grasp of its object and scale shares is no test of
    the thumb generator; one whose index is far from every training index is, for the index."""
    from types import SimpleNamespace

    from train.cvae_stage import novel_conditions

    tips = np.zeros((5, 5, 3))
    tips[:, 1] = [0.05, 0.0, 0.0]
    tips[1, 1] = [0.05, 0.02, 0.0]  # held out: the training thumb, an index 2 cm away
    tips[2, 0] = [0.0, 0.003, 0.0]  # held out: thumb 3 mm off (within the 5 mm tolerance)
    tips[3] = tips[1]  # the same as row 1, but on another scale: no training grasp there
    tips[4, 0] = [0.0, 0.0, 0.04]  # held out on the same object and scale, thumb 4 cm away
    ds = SimpleNamespace(object_id=np.array(["a"] * 5), scale=np.array([[1, 1, 1]] * 3 + [[0.5, 1, 1]] + [[1, 1, 1]]))
    split = SimpleNamespace(tips=tips, split=np.array(["train", "seen", "seen", "seen", "seen"]))
    assert novel_conditions(ds, split, "thumb", 0.005).tolist() == [False, False, False, True, True]
    assert novel_conditions(ds, split, "index", 0.005).tolist() == [False, True, False, True, False]
    assert novel_conditions(ds, split, "both", 0.005).tolist() == [False, True, False, True, True]


def test_pretraining_sees_the_dataset_s_contexts_and_free_only():
    """A context the dataset does not use (registered or not) is not pretrained on, and the order
    is the registry's, whatever the order of the cells."""
    from datagen.contexts import CONTEXTS
    from train.pretrain_stage import pretrain_contexts

    cells = [{"context_id": c} for c in ("wall", "table", "wall")]
    assert pretrain_contexts({"cells": cells}) == ["free", "table", "wall"]
    everything = pretrain_contexts({"cells": [{"context_id": c} for c in reversed(list(CONTEXTS))]})
    assert everything == list(CONTEXTS)


def test_pretraining_loss_keeps_its_gradient_where_the_clearance_saturates():
    """Most queries face open space (clearance capped, target 1); once the head's sigmoid
    saturates there, the trained-on loss must still pull the queries whose target is lower (the
    MSE of the sigmoid did not: the smoke encoder froze at a constant 1)."""
    import torch

    from train.lit_pretrain import LitPretrain

    torch.manual_seed(0)
    enc = {"sa1_centres": 16, "sa1_neighbours": 8, "sa1_mlp": [8], "sa2_centres": 4, "sa2_neighbours": 4,
           "sa2_mlp": [8], "global_mlp": [8], "centred": True}
    m = LitPretrain(encoder=enc, layout="xyz_sdf", lr=1e-3, params_hash="x")
    m.clouds = torch.rand(2, 64, 4) * 0.05
    with torch.no_grad():
        m.head[-1].bias.fill_(20.0)  # saturated: every clearance predicted as 1
    y = torch.ones(2, 8)
    y[:, :3] = 0.2
    batch = (torch.tensor([0, 1]), torch.cat([torch.rand(2, 8, 3) * 0.05, torch.rand(2, 8, 3)], -1), y)
    trained_on, mse = m._losses(batch)
    assert float(mse) > 0.2  # the prediction is far off ...
    (g,) = torch.autograd.grad(trained_on, m.head[-1].bias)
    assert float(g) > 0.1  # ... and the loss still pushes the saturated logit down
