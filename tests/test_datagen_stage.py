"""The datagen stage around a fake generator: shards, dataset, resume, seeds, failures, CLI, corruption.

The fake (``fake_generate``) is module-level so the 2-process executor can pickle it; it is
deterministic from its seed and writes one marker line per call into ``$FAKE_DATAGEN_CALLS/<key>``
so tests can count which cells were computed.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from datagen.dataset import load_dataset
from datagen.grasp_batch import GraspBatch
from datagen.shard_io import cell_key, read_shard, shard_paths, write_shard
from datagen.stage import cell_seed, datagen_params_hash, plan_cells, run_datagen
from pregrasp.errors import ManifestError, StageError, UnknownNameError
from pregrasp.params import resolve_params

ROOT = Path(__file__).resolve().parent.parent
OBJECTS = ["013_apple", "003_cracker_box"]
N_BOXES = {"table": 1, "wall": 2}


def fake_generate(object_id, context_id, scale, n_target, max_attempts, seed, params, manifests_root=None):
    """Random but valid grasps, a function of ``seed`` (and the cell) only."""
    key = cell_key(object_id, context_id, scale)
    calls = os.environ.get("FAKE_DATAGEN_CALLS")
    if calls:
        with open(Path(calls) / key, "a") as f:
            f.write("call\n")
    if object_id == os.environ.get("FAKE_DATAGEN_FAIL"):
        raise StageError(f"no seed grasp found for {object_id}")
    if key == os.environ.get("FAKE_DATAGEN_INTERRUPT"):
        marker = Path(os.environ["FAKE_DATAGEN_MARKERS"]) / f"{key}.interrupted"
        if not marker.exists():
            marker.touch()
            raise KeyboardInterrupt
    rng = np.random.default_rng(seed)
    n = int(rng.integers(n_target // 2, n_target + 1))
    k = N_BOXES.get(context_id, 3)
    pose = np.eye(4)
    pose[:3, 3] = rng.normal(size=3) * 0.01
    boxes = np.tile(np.eye(4), (k, 1, 1))
    boxes[:, :3, 3] = rng.normal(size=(k, 3))
    normals = rng.normal(size=(n, 5, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    attempted = int(rng.integers(n, 5 * n + 1))
    return GraspBatch(
        object_id=object_id, context_id=context_id, scale=np.asarray(scale, float), object_pose=pose,
        env_box_poses=boxes, env_box_half_extents=rng.uniform(0.01, 0.5, size=(k, 3)),
        contacts=rng.normal(size=(n, 5, 3)) * 0.05, normals=normals, hand_q=rng.normal(size=(n, 28)),
        wrench_residual=rng.uniform(0, 1e-3, n), margin=rng.uniform(0, 1, n), tip_error_m=rng.uniform(0, 5e-3, n),
        attempted=attempted, accepted=n, seeds_found=int(rng.integers(1, 4)),
        stats={"ik_failed": np.int64(attempted - n), "penetration": 0},
        timings_s={"total": float(rng.uniform()) + float(np.random.default_rng().uniform())},  # varies per run
    )


def _fake_default():
    return fake_generate


def _params(objects=OBJECTS, backend="serial", contexts=("table", "wall"), **datagen) -> dict:
    p = copy.deepcopy(resolve_params(ROOT / "params.yaml", "smoke"))
    p["datagen"].update({"objects": list(objects), "contexts": list(contexts), "scales": [[1.0, 1.0, 1.0]],
                         "grasps_per_cell": 6, **datagen})
    p["executor"] = {"backend": backend, "workers": 2}
    return p


def _run(params, out, calls_dir, monkeypatch, **kw) -> tuple[dict, set[str]]:
    """Run the stage with the fake; returns (summary, keys the fake was called for)."""
    calls_dir.mkdir(parents=True, exist_ok=True)
    monkeypatch.setenv("FAKE_DATAGEN_CALLS", str(calls_dir))
    monkeypatch.setenv("FAKE_DATAGEN_MARKERS", str(calls_dir.parent))
    before = set(os.listdir(calls_dir))
    summary = run_datagen(params, out, generate=fake_generate, **kw)
    return summary, set(os.listdir(calls_dir)) - before


def _shard_bytes(out: Path) -> dict[str, bytes]:
    """Every deterministic shard file (timings excluded)."""
    return {p.name: p.read_bytes() for p in sorted((out / "shards").iterdir()) if not p.name.endswith(".timing.json")}


def _keys(objects=OBJECTS, contexts=("table", "wall")) -> list[str]:
    return [cell_key(o, c, (1.0, 1.0, 1.0)) for o in objects for c in contexts]


def test_cell_key_and_seed():
    assert cell_key("013_apple", "table", [1, 1, 1]) == "013_apple__table__s1.000-1.000-1.000"
    assert cell_key("x", "wall", (0.5, 1.0, 0.75)) == "x__wall__s0.500-1.000-0.750"
    s = cell_seed(0, "013_apple__table__s1.000-1.000-1.000")
    assert s == cell_seed(0, "013_apple__table__s1.000-1.000-1.000") and 0 <= s < 2**63
    assert s != cell_seed(1, "013_apple__table__s1.000-1.000-1.000")
    assert s != cell_seed(0, "013_apple__wall__s1.000-1.000-1.000")


def test_shards_and_dataset_serial(tmp_path, monkeypatch):
    from pregrasp.hand.hand_model import hand_paths

    out = tmp_path / "out"
    summary, called = _run(_params(), out, tmp_path / "calls", monkeypatch)
    keys = _keys()
    assert called == set(keys) and summary["done"] == keys and not summary["skipped"] and not summary["failed"]
    for k in keys:
        for p in shard_paths(out / "shards", k):
            assert p.is_file(), p
        with zipfile.ZipFile(shard_paths(out / "shards", k)[0]) as z:  # fixed timestamps: byte-deterministic
            assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    meta = json.loads((out / "shards" / f"{keys[0]}.json").read_text())
    for field in ("object_id", "context_id", "scale", "attempted", "accepted", "seeds_found", "acceptance_rate",
                  "stats", "params_hash", "seed", "format_version"):
        assert field in meta, field
    assert meta["seed"] == cell_seed(0, keys[0]) and meta["stats"]["ik_failed"] == meta["attempted"] - meta["accepted"]
    manifest = json.loads((out / "dataset.json").read_text())
    assert [r["cell_key"] for r in manifest["cells"]] == keys and manifest["cells_missing"] == []
    assert set(manifest["acceptance_rate_by_context"]) == {"table", "wall"}
    assert manifest["totals"]["grasps"] == summary["grasps"]

    ds = load_dataset(out)
    n = summary["grasps"]
    assert len(ds) == n > 0
    shapes = {"scale": (n, 3), "object_pose": (n, 4, 4), "contacts": (n, 5, 3), "normals": (n, 5, 3),
              "hand_q": (n, 28), "wrench_residual": (n,), "margin": (n,), "tip_error_m": (n,),
              "env_box_poses": (n, 2, 4, 4), "env_box_half_extents": (n, 2, 3)}
    for name, shape in shapes.items():
        a = getattr(ds, name)
        assert a.shape == shape and a.dtype == np.float64, name
    for name in ("object_id", "context_id", "cell_key"):
        assert getattr(ds, name).shape == (n,) and getattr(ds, name).dtype.kind == "U", name
    assert set(ds.object_id) == set(OBJECTS) and set(ds.context_id) == {"table", "wall"}
    table = ds.context_id == "table"
    assert np.all(ds.env_box_half_extents[table, 1] == 0) and np.all(ds.env_box_half_extents[~table] > 0)
    assert ds.mu == 0.5 and ds.f_min == 0.5 and ds.hand_urdf == str(hand_paths()[0])
    assert ds.params_hash == summary["params_hash"] == meta["params_hash"]
    first = read_shard(out / "shards" / f"{keys[0]}.npz").batch
    np.testing.assert_array_equal(ds.contacts[: len(first)], first.contacts)

    before = _shard_bytes(out) | {"dataset.json": (out / "dataset.json").read_bytes()}
    summary2, called2 = _run(_params(), out, tmp_path / "calls2", monkeypatch)
    assert called2 == set() and summary2["skipped"] == keys and not summary2["done"]
    assert before == _shard_bytes(out) | {"dataset.json": (out / "dataset.json").read_bytes()}


def test_local_executor_gives_the_same_bytes(tmp_path, monkeypatch):
    _run(_params(), tmp_path / "serial", tmp_path / "c1", monkeypatch)
    summary, called = _run(_params(backend="local"), tmp_path / "local", tmp_path / "c2", monkeypatch)
    assert called == set(_keys()) and not summary["failed"]
    assert _shard_bytes(tmp_path / "serial") == _shard_bytes(tmp_path / "local")
    assert (tmp_path / "serial" / "dataset.json").read_bytes() == (tmp_path / "local" / "dataset.json").read_bytes()
    assert len(load_dataset(tmp_path / "local")) == summary["grasps"]


def test_resume_recomputes_only_missing_cells(tmp_path, monkeypatch):
    keys = _keys()
    _run(_params(), tmp_path / "ref", tmp_path / "c0", monkeypatch)
    ref = _shard_bytes(tmp_path / "ref")

    # a deleted shard (only its arrays: the record alone is not a shard)
    out = tmp_path / "deleted"
    _run(_params(), out, tmp_path / "c1", monkeypatch)
    shard_paths(out / "shards", keys[1])[0].unlink()
    summary, called = _run(_params(), out, tmp_path / "c2", monkeypatch)
    assert called == {keys[1]} and summary["done"] == [keys[1]] and len(summary["skipped"]) == 3
    assert _shard_bytes(out) == ref

    # an interrupted run: Ctrl-C in the third cell (serial order: both table cells, then the walls)
    out = tmp_path / "interrupted"
    monkeypatch.setenv("FAKE_DATAGEN_INTERRUPT", keys[1])
    with pytest.raises(KeyboardInterrupt):
        _run(_params(), out, tmp_path / "c3", monkeypatch)
    assert all(read_shard(out / "shards" / k) for k in (keys[0], keys[2]))
    assert not shard_paths(out / "shards", keys[1])[1].exists() and not (out / "dataset.json").exists()
    summary, called = _run(_params(), out, tmp_path / "c4", monkeypatch)
    assert called == {keys[1], keys[3]} and summary["skipped"] == [keys[0], keys[2]]
    assert _shard_bytes(out) == ref
    assert (out / "dataset.json").read_bytes() == (tmp_path / "ref" / "dataset.json").read_bytes()

    # a changed content parameter recomputes everything; a changed executor does not
    _, called = _run(_params(backend="local"), out, tmp_path / "c5", monkeypatch)
    assert called == set()
    _, called = _run(_params(perturb_radius_m=0.02), out, tmp_path / "c6", monkeypatch)
    assert called == set(keys)


def test_cell_seeds_do_not_depend_on_other_cells(tmp_path, monkeypatch):
    out = tmp_path / "grow"
    _run(_params(), out, tmp_path / "c1", monkeypatch)
    before = _shard_bytes(out)
    more = [*OBJECTS, "061_foam_brick"]
    summary, called = _run(_params(more), out, tmp_path / "c2", monkeypatch)
    new = set(_keys(["061_foam_brick"]))
    assert called == new and set(summary["skipped"]) == set(_keys())
    after = _shard_bytes(out)
    assert {k: v for k, v in after.items() if k in before} == before
    _run(_params(["061_foam_brick"]), tmp_path / "alone", tmp_path / "c3", monkeypatch)
    alone = _shard_bytes(tmp_path / "alone")
    assert alone == {k: v for k, v in after.items() if k in alone} and len(alone) == 2 * len(new)

    # the hash ignores the cell lists and the profile's name, not the content parameters
    p = _params()
    assert datagen_params_hash(p) == datagen_params_hash({**_params(more, contexts=["shelf"]), "profile": "paper"})
    assert datagen_params_hash(p) != datagen_params_hash(_params(mu=0.4))
    assert datagen_params_hash(p) != datagen_params_hash(p, generator_version="2")


def test_failing_cell_leaves_the_others(tmp_path, monkeypatch):
    out = tmp_path / "out"
    monkeypatch.setenv("FAKE_DATAGEN_FAIL", "003_cracker_box")
    bad = _keys(["003_cracker_box"])
    with pytest.raises(StageError, match="2 of 4 cells failed") as err:
        _run(_params(), out, tmp_path / "c1", monkeypatch)
    for k in bad:
        assert k in str(err.value)
    assert "no seed grasp found for 003_cracker_box" in str(err.value)
    good = _keys(["013_apple"])
    assert all(read_shard(out / "shards" / k).batch.object_id == "013_apple" for k in good)
    assert not any(shard_paths(out / "shards", k)[1].exists() for k in bad)
    manifest = json.loads((out / "dataset.json").read_text())
    assert [r["cell_key"] for r in manifest["cells"]] == good and manifest["cells_missing"] == bad
    assert set(manifest["failed"]) == set(bad)
    assert set(load_dataset(out).object_id) == {"013_apple"}

    monkeypatch.delenv("FAKE_DATAGEN_FAIL")  # fixed: the rerun computes only the failed cells
    summary, called = _run(_params(), out, tmp_path / "c2", monkeypatch)
    assert called == set(bad) and summary["skipped"] == good


def test_malformed_batch_is_rejected_naming_the_field(tmp_path):
    b = fake_generate("013_apple", "table", (1.0, 1.0, 1.0), 6, 10, 3, {})
    b.normals = b.normals * 2
    with pytest.raises(StageError, match="field 'normals': normals are not unit vectors"):
        write_shard(tmp_path, b, seed=3, params_hash="x")
    b = fake_generate("013_apple", "table", (1.0, 1.0, 1.0), 6, 10, 3, {})
    b.hand_q = b.hand_q[:, :27]
    with pytest.raises(StageError, match=r"013_apple__table__s1.000-1.000-1.000.npz, field 'hand_q'"):
        write_shard(tmp_path, b, seed=3, params_hash="x")
    b = fake_generate("013_apple", "table", (1.0, 1.0, 1.0), 6, 10, 3, {})
    b.accepted += 1
    with pytest.raises(StageError, match="field 'accepted'"):
        write_shard(tmp_path, b, seed=3, params_hash="x")
    assert not any(tmp_path.iterdir())


def test_bad_datagen_params(tmp_path):
    with pytest.raises(UnknownNameError, match="unknown object 'nope'"):
        plan_cells(_params(["013_apple", "nope"]))
    with pytest.raises(UnknownNameError, match="unknown context 'moon'"):
        plan_cells(_params(contexts=["table", "moon"]))
    with pytest.raises(ManifestError, match="duplicate cell"):
        plan_cells(_params(["013_apple", "013_apple"]))
    with pytest.raises(ManifestError, match="field 'datagen.grasps_per_cell'"):
        plan_cells(_params(grasps_per_cell=0), params_path="p.yaml")
    assert len(plan_cells({**_params(), "datagen": {**_params()["datagen"], "objects": "all"}})) >= 2 * 17
    with pytest.raises(UnknownNameError, match="unknown cell 'x'"):
        run_datagen(_params(), tmp_path / "out", generate=fake_generate, cells=["x"])
    assert not (tmp_path / "out").exists()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "pregrasp.cli.main", *args], capture_output=True, text=True)


def test_cli_errors_are_one_line_and_write_nothing(tmp_path):
    r = _cli("datagen", "--params", str(ROOT / "params.yaml"), "--profile", "huge", "--out", str(tmp_path / "a"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "unknown profile 'huge'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "a").exists()
    base = yaml.safe_load((ROOT / "params.yaml").read_text())
    base["profiles"]["tiny"] = {"datagen": {"objects": ["013_apple", "nope"], "contexts": ["table"]}}
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(base))
    r = _cli("datagen", "--params", str(params), "--profile", "tiny", "--out", str(tmp_path / "b"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "unknown object 'nope'" in r.stderr and "field 'datagen.objects'" in r.stderr and str(params) in r.stderr
    assert not (tmp_path / "b").exists()


def test_cli_runs_selected_cells(tmp_path, monkeypatch, capsys):
    import datagen.stage
    from pregrasp.cli.main import main

    monkeypatch.setattr(datagen.stage, "_default_generate", _fake_default)
    base = yaml.safe_load((ROOT / "params.yaml").read_text())
    base["executor"] = {"backend": "serial"}
    base["profiles"]["tiny"] = {"datagen": {"objects": OBJECTS, "contexts": ["table"], "grasps_per_cell": 4}}
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(base))
    key = cell_key("013_apple", "table", (1, 1, 1))
    out = tmp_path / "out"
    rc = main(["datagen", "--params", str(params), "--profile", "tiny", "--out", str(out), "--cells", key])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0 and len(lines) == 1
    assert "2 cells: 1 done, 0 skipped (current), 0 failed, 1 not selected" in lines[0]
    assert str(out / "dataset.json") in lines[0]
    assert [p.name for p in (out / "shards").glob("*.npz")] == [f"{key}.npz"]
    assert main(["datagen", "--params", str(params), "--profile", "tiny", "--out", str(out), "--cells", "x"]) == 2
    assert "unknown cell 'x'" in capsys.readouterr().err


def test_corrupt_shard_is_detected_naming_the_file(tmp_path, monkeypatch):
    out = tmp_path / "out"
    _run(_params(["013_apple"]), out, tmp_path / "c", monkeypatch)
    npz, meta, _ = shard_paths(out / "shards", _keys(["013_apple"])[0])
    good = npz.read_bytes()

    npz.write_bytes(good[: len(good) // 2])  # truncated
    for load in (read_shard, lambda p: load_dataset(out)):
        with pytest.raises(StageError, match="corrupt or partly written") as err:
            load(npz)
        assert str(npz) in str(err.value)

    npz.write_bytes(b"not a zip at all")  # garbage whose record was updated to match
    rec = json.loads(meta.read_text())
    from pregrasp.io.content_hash import file_sha256

    meta.write_text(json.dumps({**rec, "npz_sha256": file_sha256(npz)}))
    with pytest.raises(StageError, match="not a readable .npz") as err:
        read_shard(npz)
    assert str(npz) in str(err.value)

    npz.write_bytes(good)
    meta.write_text("{ truncated")
    with pytest.raises(StageError, match="not valid JSON") as err:
        read_shard(npz)
    assert str(meta) in str(err.value)
    meta.unlink()
    with pytest.raises(StageError, match="incomplete shard"):
        load_dataset(out)

    with pytest.raises(StageError, match="dataset folder not found"):
        load_dataset(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(StageError, match="dataset.json missing"):
        load_dataset(tmp_path / "empty")
    (tmp_path / "empty" / "dataset.json").write_text("[]")
    with pytest.raises(StageError, match="dataset.json: expected a JSON object"):
        load_dataset(tmp_path / "empty")


def test_dvc_declares_datagen_stage():
    st = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]["datagen"]
    assert st["cmd"] == "pregrasp datagen --params params.yaml --out data/datagen"
    assert "data/assets/summary.json" in st["deps"] and "datagen" in st["deps"]
    assert set(st["params"]) == {"profile", "datagen", "profiles", "processing"}
    assert st["outs"] == [{"data/datagen": {"persist": True}}]


def seeded_generate(object_id, context_id, scale, n_target, max_attempts, seed, params, manifests_root=None,
                    seed_grasps=None):
    """``fake_generate`` (its seed shifted by $FAKE_SALT) that also takes seeds from earlier
    contexts, and notes how many it was given and their contact sum in ``<key>.seeds``."""
    salt = int(os.environ.get("FAKE_SALT", "0"))
    b = fake_generate(object_id, context_id, scale, n_target, max_attempts, seed + salt, params, manifests_root)
    if seed_grasps is not None:
        key = cell_key(object_id, context_id, scale)
        (Path(os.environ["FAKE_DATAGEN_CALLS"]) / f"{key}.seeds").write_text(
            f"{len(seed_grasps.contacts)} {float(seed_grasps.contacts.sum())!r}")
    return b


def test_later_contexts_take_seeds_from_earlier_ones_and_follow_them(tmp_path, monkeypatch):
    out, calls = tmp_path / "out", tmp_path / "calls"
    calls.mkdir()
    monkeypatch.setenv("FAKE_DATAGEN_CALLS", str(calls))
    params = _params(objects=["013_apple"], contexts=("wall", "table"))  # listed out of order on purpose
    run_datagen(params, out, generate=seeded_generate)
    table, wall = _keys(["013_apple"], ("table", "wall"))
    t_meta = json.loads(shard_paths(out / "shards", table)[1].read_text())
    w_meta = json.loads(shard_paths(out / "shards", wall)[1].read_text())
    assert t_meta["seed_source"] is None  # the table goes first, whatever the params' order
    assert w_meta["seed_source"] == [{"cell": table, "npz_sha256": t_meta["npz_sha256"]}]
    given = (calls / f"{wall}.seeds").read_text().split()
    t = read_shard(shard_paths(out / "shards", table)[0])
    assert int(given[0]) == len(t.batch.contacts) and float(given[1]) == float(t.batch.contacts.sum())
    assert not (calls / f"{table}.seeds").exists()
    # a rerun resumes both; a regenerated source with other grasps makes its dependent stale
    before = _shard_bytes(out)
    for f in calls.iterdir():
        f.unlink()
    run_datagen(params, out, generate=seeded_generate)
    assert not any(calls.iterdir()) and _shard_bytes(out) == before
    for p in shard_paths(out / "shards", table):
        p.unlink(missing_ok=True)
    monkeypatch.setenv("FAKE_SALT", "1")
    run_datagen(params, out, generate=seeded_generate)
    assert {table, wall} <= {f.name for f in calls.iterdir()}
    w2 = json.loads(shard_paths(out / "shards", wall)[1].read_text())
    assert w2["seed_source"][0]["npz_sha256"] != t_meta["npz_sha256"]


def library_generate(object_id, context_id, scale, n_target, max_attempts, seed, params, manifests_root=None,
                     seed_grasps=None, library=None):
    """``fake_generate`` that notes the seed library it was given (grasps, bounding-box extents)."""
    b = fake_generate(object_id, context_id, scale, n_target, max_attempts, seed, params, manifests_root)
    if library is not None:
        key = cell_key(object_id, context_id, scale)
        (Path(os.environ["FAKE_DATAGEN_CALLS"]) / f"{key}.library").write_text(
            json.dumps({"n": len(library), "extent": library.box_extent[0].tolist()}))
    return b


def test_seed_library_cells_go_first_and_feed_the_others(tmp_path, monkeypatch):
    from pregrasp.geometry.processed_object import ProcessingConfig, process_object
    from pregrasp.manifest.object_registry import ObjectRegistry

    out, calls = tmp_path / "out", tmp_path / "calls"
    calls.mkdir()
    monkeypatch.setenv("FAKE_DATAGEN_CALLS", str(calls))
    params = _params(objects=["003_cracker_box", "013_apple"], contexts=("table", "wall"),
                     seed_library={"objects": ["013_apple"], "context": "wall", "seeds": 2})
    run_datagen(params, out, generate=library_generate)
    lib_key = cell_key("013_apple", "wall", (1.0, 1.0, 1.0))
    lib_meta = json.loads(shard_paths(out / "shards", lib_key)[1].read_text())
    assert lib_meta["library_source"] is None and lib_meta["seed_source"] is None  # ahead of the apple's table
    ref = [{"cell": lib_key, "npz_sha256": lib_meta["npz_sha256"]}]
    for key in _keys(["003_cracker_box", "013_apple"]):
        if key == lib_key:
            continue
        meta = json.loads(shard_paths(out / "shards", key)[1].read_text())
        assert meta["library_source"] == ref, key
        got = json.loads((calls / f"{key}.library").read_text())
        assert got["n"] == lib_meta["n_grasps"]
        v = process_object(ObjectRegistry().get("013_apple"), (1.0, 1.0, 1.0),
                           ProcessingConfig.from_dict(params["processing"])).vertices
        assert np.allclose(got["extent"], np.ptp(v, 0))
    # the apple's table cell takes seeds from its wall cell, the library pass being earlier
    t_meta = json.loads(shard_paths(out / "shards", cell_key("013_apple", "table", (1.0, 1.0, 1.0)))[1].read_text())
    assert t_meta["seed_source"] == ref
    before = _shard_bytes(out)
    for f in calls.iterdir():
        f.unlink()
    run_datagen(params, out, generate=library_generate)
    assert not any(calls.iterdir()) and _shard_bytes(out) == before


def test_seed_library_names_must_exist():
    with pytest.raises(UnknownNameError, match="datagen.seed_library.objects"):
        plan_cells(_params(seed_library={"objects": ["no_such_object"]}))
    with pytest.raises(UnknownNameError, match="datagen.seed_library.context"):
        plan_cells(_params(seed_library={"objects": ["013_apple"], "context": "attic"}))
    # a library object the plan leaves out is no error: the library then holds none of its grasps
    plan = plan_cells(_params(["003_cracker_box"], seed_library={"objects": ["013_apple"]}))
    from datagen.stage import library_source_keys

    assert all(library_source_keys(c, plan, {"seed_library": {"objects": ["013_apple"]}}) == [] for c in plan)
    with pytest.raises(ManifestError, match="datagen.seed_library.seeds"):
        plan_cells(_params(seed_library={"objects": ["013_apple"], "seeds": 0}))
