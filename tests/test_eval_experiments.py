"""Experiments: manifest loading and its errors, expansion into plan runs, the scale / ablation /
baseline / IK-order tables on hand-made runs, and resume (a stub run function, then the cheapest
real configuration as a slow test)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from eval.ablation_table import ablation_table
from eval.experiment_runner import RunJob, expand, finished, run_experiment
from eval.ik_order_table import ik_order_table
from eval.scale_table import scale_table
from pregrasp.errors import ManifestError, UnknownNameError
from pregrasp.io.atomic_write import write_json
from pregrasp.manifest.experiment_registry import experiment_names, load_experiment
from pregrasp.params import resolve_params

SCENES = ["bookshelf", "ruler", "keyboard", "cardboard", "plate", "food_container", "spice_rack", "pencil_box"]
PARAMS = resolve_params("params.yaml", "paper") | {"executor": {"backend": "serial"}}


def _expand(name, tmp_path, **kw):
    return expand(load_experiment(name)[1], PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", **kw)


# --- manifests ----------------------------------------------------------------------------------

def test_every_experiment_loads():
    assert experiment_names() == ["ablation", "baseline", "ik_order", "ladder", "ladder_placed", "main", "sanity",
                                  "sanity_holdable", "scale", "topple"]
    for n in experiment_names():
        _, m = load_experiment(n)
        own = ("sanity", "sanity_holdable", "ladder", "ladder_placed", "topple")  # ours, in the main table's form
        assert m.id == n and m.table == ("main" if n in own else n)
        assert m.seeds == ([0, 1, 2, 3, 4, 5] if n == "topple" else [0, 1, 2])


def test_unknown_experiment_lists_the_valid_ones():
    with pytest.raises(UnknownNameError, match=r"unknown experiment 'nope'; valid: ablation, baseline, ik_order"):
        load_experiment("nope")


@pytest.mark.parametrize("cell, field, msg", [
    ("{name: a, scenario: plate, object_scale: [1, 0, 1]}", "cells.0.object_scale", "positive"),
    ("{name: a, scenario: plate, score_variant: tiny}", "cells.0.score_variant", "full"),
    ("{name: a, scenario: plate, motion_order: sideways}", "cells.0.motion_order", "reverse"),
    ("{name: a, scenario: plate, colour: red}", "cells.0.colour", "unknown field"),
    ("{name: a b, scenario: plate}", "cells.0.name", "letters"),
    ("{name: a, scenario: no_such_scene}", "cells.0.scenario", "unknown scenario 'no_such_scene'; valid: bookshelf"),
])
def test_malformed_field_is_one_line_naming_file_and_field(tmp_path, cell, field, msg):
    p = tmp_path / "bad.yaml"
    p.write_text(f"id: bad\ntable: main\ncells:\n  - {cell}\n")
    with pytest.raises(ManifestError) as e:
        load_experiment(p)
    line = e.value.one_line()
    assert "\n" not in line and str(p) in line and f"field '{field}'" in line and msg in line


def test_id_must_match_file_and_cells_be_unique(tmp_path):
    p = tmp_path / "other.yaml"
    p.write_text("id: bad\ntable: main\ncells:\n  - {name: a, scenario: plate}\n")
    with pytest.raises(ManifestError, match="field 'id'.*stem 'other'"):
        load_experiment(p)
    p.write_text("id: other\ntable: main\ncells:\n  - {name: a, scenario: plate}\n  - {name: a, scenario: ruler}\n")
    with pytest.raises(ManifestError, match="duplicate cell name 'a'"):
        load_experiment(p)


# --- expansion ----------------------------------------------------------------------------------

def test_main_expands_to_eight_scenes_by_three_seeds(tmp_path):
    jobs = _expand("main", tmp_path)
    assert len(jobs) == 24 and sorted({j.scenario for j in jobs}) == sorted(SCENES)
    assert {j.seed for j in jobs} == {0, 1, 2}
    assert all(j.params["plan"]["budget_paths"] == 10 and j.params["plan"]["score_variant"] == "full" for j in jobs)
    assert all("object_scale" not in j.params["plan"] and not j.params["plan"].get("baseline") for j in jobs)
    assert jobs[0].out_dir == str(tmp_path / "main" / "bookshelf" / "seed0")
    assert len({j.out_dir for j in jobs}) == 24


def test_scale_ablation_ik_order_baseline_overrides(tmp_path):
    scale = _expand("scale", tmp_path)
    assert len(scale) == 30 and {j.scenario for j in scale} == {"bookshelf", "keyboard"}
    scales = {tuple(j.params["plan"].get("object_scale", (1, 1, 1))) for j in scale}
    assert scales == {(1, 1, 1), (0.5, 1, 1), (1, 0.5, 1), (1, 1, 0.5), (1, 1, 0.02)}
    abl = _expand("ablation", tmp_path)
    assert len(abl) == 24 and {j.scenario for j in abl} == {"plate", "food_container"}
    assert {j.params["plan"]["score_variant"] for j in abl} == {"full", "no_sdf", "no_shape", "no_pretrain"}
    ik = _expand("ik_order", tmp_path)
    assert len(ik) == 48
    assert {(j.params["plan"]["motion"]["order"], j.params["plan"]["motion"]["enabled"]) for j in ik} == {
        ("reverse", True), ("forward", True)}
    base = _expand("baseline", tmp_path)
    assert len(base) == 24 and all(j.params["plan"]["baseline"] is True for j in base)
    # the variant enters the run's hash (the scene is the run's folder), and only its own runs see it
    assert len({j.extra["plan_hash"] for j in abl}) == 4 and PARAMS["plan"]["score_variant"] == "full"


def test_topple_gives_its_path_and_plan_settings_merged_key_by_key(tmp_path):
    jobs = _expand("topple", tmp_path, seeds=[0, 1, 2, 3, 4, 5])
    assert len(jobs) == 6 and {j.scenario for j in jobs} == {"spice_rack"}
    pc = jobs[0].params["plan"]
    assert pc["path"] == [[10, 31], [10, 31], [10, 10]] and pc["knot_frame"] == "object"
    assert pc["steps_per_stage"] == 100 and pc["settle_steps"] == 100
    assert pc["mppi"]["drag_m"] == 0.08 and pc["mppi"]["samples"] == PARAMS["plan"]["mppi"]["samples"]
    assert PARAMS["plan"]["path"] is None and PARAMS["plan"]["mppi"]["drag_m"] == 0.0  # the profile untouched
    p = tmp_path / "bad.yaml"
    p.write_text("id: bad\ntable: main\ncells:\n  - {name: a, scenario: plate, plan: {knot_fram: object}}\n")
    with pytest.raises(ManifestError, match="cells.a.plan.*knot_fram") as e:
        expand(load_experiment(p)[1], PARAMS, tmp_path, tmp_path, tmp_path)
    assert "\n" not in e.value.one_line()


def test_selection_seeds_and_budget(tmp_path):
    jobs = _expand("main", tmp_path, rows=["bookshelf"], seeds=[4, 5], budget_paths=2)
    assert [(j.cell, j.seed) for j in jobs] == [("bookshelf", 4), ("bookshelf", 5)]
    assert jobs[0].params["plan"]["budget_paths"] == 2
    jobs = _expand("scale", tmp_path, rows="0.5x1x1", cells=None)
    assert [j.cell for j in jobs][::3] == ["bookshelf-0.5x1x1", "keyboard-0.5x1x1"]
    assert len(_expand("ablation", tmp_path, cells="plate-full,plate-no_sdf")) == 6
    with pytest.raises(ManifestError, match=r"unknown cell 'plate'.*valid: food_container-full"):
        _expand("ablation", tmp_path, cells=["plate"])
    smoke = resolve_params("params.yaml", "smoke")  # the smoke profile: one scene, one seed, 3 paths
    jobs = expand(load_experiment("ablation")[1], smoke, tmp_path, tmp_path, tmp_path)
    assert [j.cell for j in jobs] == [f"food_container-{v}" for v in ("full", "no_sdf", "no_shape", "no_pretrain")]
    assert {(j.seed, j.params["plan"]["budget_paths"]) for j in jobs} == {(0, 3)}


def test_scale_cells_build_their_scenes():
    """The scale override multiplies the scenario's scale per object axis; every cell's object still
    rests clear of its boxes (load_scene raises otherwise)."""
    pytest.importorskip("torch")
    from plan.scene import load_scene

    for c in load_experiment("scale")[1].cells:
        scene = load_scene(c.scenario, PARAMS, scale=c.object_scale)
        base = load_scene(c.scenario, PARAMS)
        ext = scene.obj.vertices.max(0) - scene.obj.vertices.min(0)
        ext0 = base.obj.vertices.max(0) - base.obj.vertices.min(0)
        assert ext == pytest.approx(ext0 * c.object_scale, rel=1e-6)


# --- tables -------------------------------------------------------------------------------------

def _m(scenario, success, r_suc, n_path, **kw):
    return {"scenario": scenario, "seed": 0, "success": success, "r_suc": r_suc, "n_path": n_path,
            "wall_time_s": 5.0, "certification": {}, "score_variant": "full"} | kw


def _row(md, label):
    return next(line for line in md.splitlines() if line.startswith(f"| {label} |"))


def test_scale_table_mean_std_na_and_paper():
    half = {"overrides": {"object_scale": [1.0, 0.5, 1.0]}}
    runs = [_m("bookshelf", True, 0.9, 1), _m("bookshelf", True, 0.7, 3), _m("bookshelf", False, 0.0, 10),
            _m("keyboard", True, 0.8, 2),
            _m("bookshelf", False, 0.0, 10, **half), _m("bookshelf", False, 0.0, 10, **half),
            _m("keyboard", True, 0.5, 1, **half), _m("keyboard", True, 0.7, 2, **half)]
    md = scale_table(runs)
    r1 = _row(md, "[1,1,1]").split(" | ")
    # bookshelf: r_suc ours (2 of 3 succeeded: '*'), paper, ours - paper; N_path the same; ok; then keyboard
    assert r1[1:8] == ["0.800 (0.141)*", "0.917 (0.058)", "-0.117", "2.000 (1.414)*", "1.667 (1.155)", "+0.333", "2/3"]
    assert r1[8:15] == ["0.800 (0.000)", "0.816 (0.076)", "-0.016", "2.000 (0.000)", "1.667 (0.577)", "+0.333",
                        "1/1 |"]
    r2 = _row(md, "[1,0.5,1]").split(" | ")
    assert r2[1:8] == ["NA", "NA", "NA", "NA", "NA", "NA", "0/2"]  # every run failed; the paper's NA* too
    assert r2[8:14] == ["0.600 (0.141)", "0.816 (0.104)", "-0.216", "1.500 (0.707)", "2.333 (1.155)", "-0.833"]
    assert "ours minus the paper" in md


def test_ablation_table_rows_per_variant():
    runs = [_m("plate", True, 0.6, 2, score_variant="no_sdf"), _m("plate", True, 0.4, 4, score_variant="no_sdf"),
            _m("food_container", False, 0.0, 10, score_variant="no_pretrain"),
            _m("plate", True, 0.3, 1, score_variant="no_shape")]
    md = ablation_table(runs)
    assert ("| No SDF | 0.500 (0.141) | 0.583 (0.058) | -0.083 | 3.000 (1.414) | 5.333 (2.887) | -2.333 | 2/2 | "
            "- | 0.450 (0.436) | - |") in md  # food_container: no run of ours, so no difference
    nopre = _row(md, "No pretrain").split(" | ")
    assert nopre[1:4] == ["-", "0.400 (0.132)", "-"] and nopre[8:15] == ["NA"] * 6 + ["0/1 |"]
    shape = _row(md, "No shape").split(" | ")
    assert shape[1:4] == ["0.300 (0.000)", "-", "-"]  # no paper number for this variant


def test_ik_order_table_reads_motion_and_tolerates_absence():
    mo = {"frames": 100, "max_tip_error_m": 0.002, "max_penetration_object_m": 0.001, "max_penetration_env_m": 0.0,
          "max_palm_angle_change_deg": 10.0, "joint_velocity_rms": 0.5, "joint_jerk_rms": 3.0, "loosened_frames": 1,
          "failed_frames": 0, "wall_s": 4.0}
    rev = {"overrides": {"motion": {"order": "reverse", "enabled": True}}}
    fwd = {"overrides": {"motion": {"order": "forward", "enabled": True}}}
    runs = [_m("plate", True, 0.5, 1, motion=mo | {"order": "reverse"}, **rev),
            _m("plate", True, 0.5, 1, motion=mo | {"order": "reverse", "max_palm_angle_change_deg": 20.0}, **rev),
            _m("plate", True, 0.5, 1, **fwd)]
    md = ik_order_table(runs)
    r = _row(md, "plate").split(" | ")
    assert r[1:4] == ["reverse", "2", "2"] and r[4] == "100.0 (0.0)" and r[5] == "2.00 (0.00)"
    assert r[8] == "15.0 (7.1)"
    f = [line for line in md.splitlines() if "| forward |" in line][0].split(" | ")
    assert f[3] == "0" and set(f[4:-1]) == {"NA"}


def test_baseline_table_beside_main():
    from eval.baseline_table import baseline_table

    md = baseline_table([_m("plate", False, 0.0, 1), _m("plate", True, 0.1, 1)], [_m("plate", True, 0.6, 2)])
    assert "| plate | 2 | 1 | 0.100 (0.000) | 0.600 (0.000) | 0.800 (0.050) |" in md


# --- resume -------------------------------------------------------------------------------------

def stub_run(job: RunJob) -> dict:
    """A stand-in for a plan run: writes what the plan run writer writes, deterministically."""
    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "trajectory.npz").write_bytes(f"{job.cell}/{job.seed}".encode())
    m = {"scenario": job.scenario, "seed": job.seed, "success": job.seed % 2 == 0, "r_suc": 0.5 * (job.seed % 2 == 0),
         "n_path": 1, "wall_time_s": 0.1, "certification": {}, "score_variant": job.params["plan"]["score_variant"]}
    write_json(out / "metrics.json", m | job.extra)
    return m | job.extra


def _snapshot(root: Path) -> dict:
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(root.rglob("seed*/*"))}


def test_resume_recomputes_only_the_missing_run(tmp_path):
    m = load_experiment("ablation")[1]
    kw = dict(seeds=[0, 1], cells="plate-full,plate-no_sdf", run_fn=stub_run)
    s = run_experiment(m, PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", **kw)
    assert s["computed"] == 4 and s["resumed"] == 0
    before = _snapshot(tmp_path)
    assert len(before) == 8
    gone = tmp_path / "ablation" / "plate-no_sdf" / "seed1"
    for p in gone.iterdir():
        p.unlink()
    (tmp_path / "ablation" / "plate-full" / "seed1" / "metrics.json").write_text("{\"trunc")  # interrupted write
    s = run_experiment(m, PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", **kw)
    assert s["computed"] == 2 and s["resumed"] == 2
    assert {(r["cell"], r["seed"]) for r in s["runs"] if not r["resumed"]} == {("plate-no_sdf", 1), ("plate-full", 1)}
    after = _snapshot(tmp_path)
    for p, (data, mtime) in before.items():
        if p.parent.name == "seed0":
            assert after[p] == (data, mtime)  # untouched: same bytes, same mtime
    assert after[gone / "metrics.json"][0] == before[gone / "metrics.json"][0]
    # a changed setting makes a run stale: its hash no longer matches
    job = expand(m, PARAMS | {"plan": PARAMS["plan"] | {"completions": 5}}, tmp_path, tmp_path / "models",
                 tmp_path / "ds", seeds=[0], cells="plate-full")[0]
    assert finished(job) is None


def test_tables_report_and_mcap(tmp_path):
    pytest.importorskip("mcap")
    from eval.experiment_report import write_report
    from eval.mcap_log import read_metrics

    m = load_experiment("ablation")[1]
    run_experiment(m, PARAMS, tmp_path / "exp", tmp_path, tmp_path, seeds=[0, 1], cells="plate-full", run_fn=stub_run)
    for p in (tmp_path / "exp" / "ablation").rglob("trajectory.npz"):
        p.unlink()  # the stub's are not arrays
    md = write_report(tmp_path / "exp", tmp_path / "report").read_text()
    assert "## Score function ablation (paper Table 3)" in md
    assert "| Ours (full) | 0.500 (0.000)* | 0.800 (0.050) | -0.300 | 1.000 (0.000)* |" in md  # 1 of 2 succeeded
    assert "| plate-full | 2 | 0 | 0 | 0 | 0 / 0 / 0 | - | - | 0 | - |" in md  # where the paths end: the stub has none
    assert [r["cell"] for r in read_metrics(tmp_path / "report" / "ablation.mcap")] == ["plate-full"] * 2
    secs = json.loads((tmp_path / "report" / "sections.json").read_text())
    assert set(secs[0]) == {"title", "markdown", "images"}


def test_run_summary_records_invocations_and_report_uses_it(tmp_path):
    pytest.importorskip("mcap")
    from eval.experiment_report import write_report

    m = load_experiment("ablation")[1]
    kw = dict(seeds=[0, 1], cells="plate-full", run_fn=stub_run)
    run_experiment(m, PARAMS, tmp_path / "exp", tmp_path, tmp_path, **kw)
    path = tmp_path / "exp" / "ablation" / "run_summary.json"
    first = json.loads(path.read_text())
    assert (first["computed"], first["resumed"], first["failed"], first["workers"]) == (2, 0, 0, 1)  # serial
    assert first["started"] <= first["finished"] and first["hardware"]["cpu_count"] == os.cpu_count()
    (tmp_path / "exp" / "ablation" / "plate-full" / "seed1" / "metrics.json").unlink()
    run_experiment(m, PARAMS, tmp_path / "exp", tmp_path, tmp_path, **kw)
    s = json.loads(path.read_text())
    assert (s["computed"], s["resumed"], len(s["invocations"])) == (1, 1, 2)
    assert s["invocations"][0] == {k: v for k, v in first.items() if k not in ("experiment", "invocations",
                                                                               "elapsed_s_total")}
    assert s["elapsed_s_total"] == pytest.approx(first["elapsed_s"] + s["elapsed_s"], abs=2e-3)
    assert not list((tmp_path / "exp" / "ablation").glob(".*.part"))  # written atomically, nothing left over
    for p in (tmp_path / "exp" / "ablation").rglob("trajectory.npz"):
        p.unlink()  # the stub's are not arrays
    s["elapsed_s_total"] = 42.5  # the report states the recorded elapsed time, not the runs' sum (0.2 s)
    path.write_text(json.dumps(s))
    md = write_report(tmp_path / "exp", tmp_path / "report").read_text()
    assert "| ablation | 2 | 1 | 42.5 | 0.2 |" in md and "| **all** | 2 | - | 42.5 | 0.2 |" in md
    assert "whole run: **42.5 s**" in md
    assert "the runner's elapsed time" in md and "where recorded" not in md


MODELS = Path(os.environ.get("PREGRASP_TEST_MODELS", "data/train"))
DATASET = Path(os.environ.get("PREGRASP_TEST_DATASET", "data/datagen"))


@pytest.mark.slow
@pytest.mark.skipif(not (MODELS / "score" / "metrics.json").is_file(), reason="needs trained smoke models")
def test_resume_real_baseline_runs(tmp_path):
    """The cheapest real configuration: the baseline (no MPPI) on food_container, two seeds."""
    params = resolve_params("params.yaml", "smoke") | {"executor": {"backend": "serial"}}
    m = load_experiment("baseline")[1]
    kw = dict(seeds=[0, 1], rows="food_container")
    s = run_experiment(m, params, tmp_path, MODELS, DATASET, **kw)
    assert s["computed"] == 2
    run = json.loads((tmp_path / "baseline" / "food_container" / "seed0" / "metrics.json").read_text())
    assert run["n_path"] == 1 and run["r_suc"] * params["plan"]["completions"] == pytest.approx(
        round(run["r_suc"] * params["plan"]["completions"]))
    failed = round((1 - run["r_suc"]) * params["plan"]["completions"])  # each one's first failed test, counted
    assert sum(run["paths"][0].get("completion_failures", {}).values()) == failed
    before = _snapshot(tmp_path)
    for p in (tmp_path / "baseline" / "food_container" / "seed1").iterdir():
        p.unlink()
    s = run_experiment(m, params, tmp_path, MODELS, DATASET, **kw)
    assert s["computed"] == 1 and s["resumed"] == 1
    after = _snapshot(tmp_path)
    assert all(after[p] == v for p, v in before.items() if p.parent.name == "seed0")
    a, b = (json.loads((tmp_path / "baseline" / "food_container" / "seed1" / "metrics.json").read_text()),
            json.loads(before[tmp_path / "baseline" / "food_container" / "seed1" / "metrics.json"][0]))
    assert (a["success"], a["r_suc"], a["paths"][0]["nodes"]) == (b["success"], b["r_suc"], b["paths"][0]["nodes"])


def test_a_run_with_a_twin_in_another_experiment_is_copied_not_planned(tmp_path):
    main, abl = load_experiment("main")[1], load_experiment("ablation")[1]
    run_experiment(main, PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", seeds=[0], cells="plate",
                   run_fn=stub_run)
    s = run_experiment(abl, PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", seeds=[0],
                       cells="plate-full,plate-no_sdf", run_fn=stub_run)
    assert (s["computed"], s["reused"], s["resumed"]) == (1, 1, 0)
    full, no_sdf = tmp_path / "ablation" / "plate-full" / "seed0", tmp_path / "ablation" / "plate-no_sdf" / "seed0"
    assert (full / "trajectory.npz").read_bytes() == b"plate/0"  # the main run's files, not a new run
    assert (no_sdf / "trajectory.npz").read_bytes() == b"plate-no_sdf/0"  # another variant: planned
    m = json.loads((full / "metrics.json").read_text())
    assert m["reused_from"] == "main/plate/seed0" and m["experiment"] == "ablation" and m["cell"] == "plate-full"
    job = expand(abl, PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", seeds=[0], cells="plate-full")[0]
    assert finished(job) is not None  # and a rerun keeps it
    s = run_experiment(abl, PARAMS, tmp_path, tmp_path / "models", tmp_path / "ds", seeds=[0],
                       cells="plate-full,plate-no_sdf", run_fn=stub_run)
    assert (s["computed"], s["reused"], s["resumed"]) == (0, 0, 2)


def test_elapsed_time_counts_only_when_the_record_covers_every_run():
    from eval.run_timing import experiment_timing

    runs = [{"wall_time_s": 10.0}, {"wall_time_s": 12.0}]
    partial = {"elapsed_s_total": 5.0, "invocations": [{"elapsed_s": 5.0, "computed": 0, "reused": 0}]}
    whole = {"elapsed_s_total": 15.0, "invocations": [{"elapsed_s": 15.0, "computed": 1, "reused": 1}]}
    assert experiment_timing(runs, partial)["elapsed_s"] is None  # made by an unrecorded invocation
    assert experiment_timing(runs, whole)["elapsed_s"] == 15.0
