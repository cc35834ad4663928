"""The ``score_labels`` stage: labels for the score function, made as the paper makes them.

For every context cell of the dataset (and, with ``labels.free_context``, every object and scale
with no environment at all, the input of the context-free score s_n) it draws
``labels.per_cell`` conditions: a mode (thumb, index or both) and the thumb and/or index contact,
taken from a dataset grasp of the cell (fraction ``labels.from_dataset``) or from random surface
points a pad can touch. The matching generator completes ``labels.completions`` (P) grasps; each
is checked in the cell's context (:mod:`datagen.grasp_check`); the label is feasible / P.

A mining round (``score_dir`` given, :mod:`train.label_mining`) draws each cell's conditions
instead from where a trained score function is most confident, to correct its false positives.

Output ``OUT/shards/<cell_key>.npz`` (+ ``.json`` record) per cell and ``OUT/labels.json``.
Resume: a shard whose record has the stage's hash and the cell's seed is kept. A label shard
depends on the generators' *parameters* (their recorded hash), not on their weights, so adding
an object to the dataset (which retrains the generators) labels only the new object's cells; and
on the source that decides a label (:data:`LABEL_SOURCES`), so an edit of the check relabels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.contexts import CONTEXTS
from datagen.grasp_library import GraspLibrary
from datagen.shard_io import cell_key, read_json_record
from datagen.stage import cell_seed
from datagen.state_contexts import is_state, make_any_context, parse_state
from pregrasp.errors import StageError
from pregrasp.executor import Failure, make_executor
from pregrasp.geometry.environment_distance import box_arrays
from pregrasp.io.atomic_write import atomic_path, write_json
from pregrasp.io.content_hash import file_sha256, source_hash
from train.cvae import INVALID_TOKEN, MODES
from train.train_params import stage_hash, train_section

SHARDS = "shards"
DATASET_CONTEXTS = frozenset(CONTEXTS) - {"free"}
MANIFEST = "labels.json"


@dataclass(frozen=True)
class LabelCell:
    key: str
    object_id: str
    context_id: str
    scale: tuple[float, float, float]
    seed: int


@dataclass(frozen=True)
class _Job:
    cell: LabelCell
    params: dict
    phash: str
    dataset_dir: str
    cvae_dir: str
    out: str
    manifests_root: str | None
    score_dir: str | None = None  # a mining round (train/label_mining.py): conditions from this score function


def plan_label_cells(ds_manifest: dict, params: dict) -> list[LabelCell]:
    """The dataset's cells (their own seeds), then per (object, scale) one 'free' cell and one cell
    per state context of ``train.labels.states`` (``edge@0.5``, ``tilt@30``: datagen/state_contexts.py)."""
    cells = [LabelCell(r["cell_key"], r["object_id"], r["context_id"], tuple(r["scale"]), int(r["seed"]))
             for r in ds_manifest["cells"]]
    lc = params["train"]["labels"]
    extra = (["free"] if lc.get("free_context", True) else []) + list(lc.get("states") or [])
    for ctx in extra:
        if is_state(ctx):
            parse_state(ctx)  # an unknown or out-of-range state fails here, before any work
    seen = {c.key for c in cells}
    for r in ds_manifest["cells"]:
        for ctx in extra:
            k = cell_key(r["object_id"], ctx, r["scale"])
            if k not in seen:
                seen.add(k)
                seed = cell_seed(int(ds_manifest["seed"]), k)
                cells.append(LabelCell(k, r["object_id"], ctx, tuple(r["scale"]), seed))
    return cells


_CACHE: dict = {}


def _worker_state(job: _Job):
    """Dataset, grasp library and generators, loaded once per worker process."""
    key = (job.dataset_dir, job.cvae_dir)
    if key not in _CACHE:
        import torch

        from datagen.dataset import load_dataset
        from train.checkpoint import load_model

        torch.set_num_threads(1)
        ds = load_dataset(job.dataset_dir)
        lib = GraspLibrary(ds.contacts, ds.hand_q, ds.object_pose, ds.object_id)
        models = {m: load_model(Path(job.cvae_dir) / f"cvae_{m}.ckpt", "cvae") for m in MODES}
        _CACHE.clear()
        _CACHE[key] = (ds, lib, models)
    return _CACHE[key]


def _score_model(job: _Job):
    """The score function a mining round ranks conditions with, loaded once per worker process."""
    from train.checkpoint import load_model
    from train.label_mining import MiningConfig

    variant = MiningConfig.from_dict(job.params["train"].get("mining")).variant
    key = ("score", job.score_dir, variant)
    if key not in _CACHE:
        _CACHE[key] = load_model(Path(job.score_dir) / f"score_{variant}.ckpt", "score")
    return _CACHE[key]


def _state_geometry(c: LabelCell, bank):
    """The geometry of a state cell (datagen/state_contexts.py), placed by the processed object of
    ``bank`` (a :class:`~train.object_clouds.ObjectBank`, the same processing as
    :class:`~datagen.cell.PreparedCell`); None for the dataset's contexts."""
    if not is_state(c.context_id):
        return None
    obj = bank.get(c.object_id, c.scale)
    return make_any_context(c.context_id, obj.vertices, [v for v, _ in obj.parts])


STATE_GRASPS = ("dataset", "certified")
"""Where a state cell's grasp-drawn conditions come from (``train.labels.state_grasps``): the
object's dataset grasps of every context, or grasps the datagen seed search certifies in the
state itself."""


def _certified_in_state(cell, params: dict) -> np.ndarray:
    """(m, 5, 3) contacts, object frame, of up to ``train.labels.state_seeds`` grasps the datagen
    seed search certifies in a state cell (``cell``, a PreparedCell with the state's geometry).

    Measured on a dataset of upright contexts only: lying flat on a table (``flat@V``) most of
    its grasps press a face that lies on the table (the cracker box: none of its 640 grasps at
    scale 1 has all five contacts exposed a fifth of its length over the edge), so a state cell
    drawn from them sees almost no positive. The ``lying`` contexts put lying grasps in the
    dataset itself."""
    from datagen.seed_search import find_seeds

    lc = params["train"]["labels"]
    found, _ = find_seeds(cell, int(lc.get("state_seeds", 3)),
                          max_rounds=int(params.get("datagen", {}).get("seed_rounds", 90)))
    return np.stack([cell.pts[np.asarray(a[0])] for a in found]) if found else np.zeros((0, 5, 3))


def label_cell(job: _Job) -> dict:
    """Worker: label one cell and write its shard; returns its record."""
    from datagen.cell import PreparedCell
    from train.completion import CompletionCheck, feasible_completions, generators_for
    from train.object_clouds import ObjectBank

    t0 = time.perf_counter()
    c, lc = job.cell, job.params["train"]["labels"]
    ds, lib, models = _worker_state(job)
    bank = ObjectBank(job.params, job.manifests_root)
    cell = PreparedCell(c.object_id, c.context_id, c.scale, c.seed, job.params, job.manifests_root,
                        geometry=_state_geometry(c, bank))
    cloud = bank.cloud(c.object_id, c.scale, int(job.params["train"]["cloud_points"]))
    same = (ds.object_id == c.object_id) & np.all(np.isclose(ds.scale, c.scale), axis=1)
    # a dataset cell draws from its own grasps; 'free' and the states, which no dataset cell holds,
    # from every grasp of the object at this scale
    own = np.flatnonzero(same & (ds.cell_key == c.key)) if c.context_id in DATASET_CONTEXTS else np.flatnonzero(same)
    pool = ds.contacts[own]  # (m, 5, 3) the grasps conditions are drawn from
    if is_state(c.context_id) and lc.get("state_grasps", "dataset") == "certified":
        pool = _certified_in_state(cell, job.params)
    rng = np.random.default_rng(c.seed)
    eligible = np.flatnonzero(cell.clear_of_obstacles)
    if job.score_dir is not None:
        from train.label_mining import MiningConfig, mine_conditions

        obj_pts = bank.get(c.object_id, c.scale).points
        modes, thumb, index, _ = mine_conditions(_score_model(job), obj_pts, cell,
                                                 int(job.params["train"]["cloud_points"]),
                                                 MiningConfig.from_dict(job.params["train"].get("mining")), rng, c.seed)
        n = len(modes)
        from_ds = np.zeros(n, bool)
    else:
        n = int(lc.get("state_per_cell") or lc["per_cell"]) if is_state(c.context_id) else int(lc["per_cell"])
        modes = rng.integers(len(MODES), size=n)
        from_ds = (rng.random(n) < float(lc["from_dataset"])) & (len(pool) > 0)
        thumb, index = np.zeros((n, 3)), np.zeros((n, 3))
        for i in range(n):
            if from_ds[i]:
                g = rng.integers(len(pool))
                thumb[i], index[i] = pool[g, 0], pool[g, 1]
            else:
                thumb[i], index[i] = cell.pts[eligible[rng.integers(len(eligible), size=2)]]
    labels = np.zeros(n)
    P = int(lc["completions"])
    check = CompletionCheck.from_dict(job.params["train"].get("completion_check"))
    models = generators_for(models, check)
    for i in range(n):
        m = models[MODES[modes[i]]]
        f = feasible_completions(m, cell, cloud, thumb[i:i + 1], index[i:i + 1], P, c.seed + i, lib,
                                 int(lc["check_restarts"]), check, str(lc.get("closure", "all")))
        labels[i] = f.mean()
    thumb[modes == MODES.index("index")] = INVALID_TOKEN
    index[modes == MODES.index("thumb")] = INVALID_TOKEN
    box_poses, box_half = box_arrays(cell.ctx.boxes)
    arrays = {"mode": modes.astype(np.int64), "thumb": thumb, "index": index, "label": labels,
              "from_dataset": from_ds, "object_pose": cell.T, "env_box_poses": box_poses,
              "env_box_half_extents": box_half, "scale": np.asarray(c.scale, float)}
    shards = Path(job.out) / SHARDS
    npz = shards / f"{c.key}.npz"
    with atomic_path(npz) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    rec = {"cell_key": c.key, "object_id": c.object_id, "context_id": c.context_id, "scale": list(c.scale),
           "seed": c.seed, "params_hash": job.phash, "n_labels": n,
           "mean_label": round(float(labels.mean()), 6) if n else 0.0,
           "npz_sha256": file_sha256(npz)}
    write_json(shards / f"{c.key}.json", rec)
    write_json(shards / f"{c.key}.timing.json", {"wall_s": round(time.perf_counter() - t0, 3),
                                                 "checks": n * P})
    return rec


def _current(out: Path, c: LabelCell, phash: str) -> dict | None:
    meta = out / SHARDS / f"{c.key}.json"
    npz = out / SHARDS / f"{c.key}.npz"
    if not meta.is_file() or not npz.is_file():
        return None
    try:
        rec = read_json_record(meta, {"params_hash": str, "seed": int, "npz_sha256": str}, format_version=None)
    except StageError:
        return None
    if (rec["params_hash"], rec["seed"]) != (phash, c.seed) or file_sha256(npz) != rec["npz_sha256"]:
        return None
    return rec


LABEL_SOURCES = ("train/score_labels.py", "train/label_mining.py", "train/completion.py", "train/cascade.py",
                 "train/latent_scale.py", "train/hand_fk.py",
                 "train/lit_cvae.py", "train/cvae.py", "train/contact_frame.py", "train/principal_frame.py",
                 "train/pointnet2.py", "train/point_ops.py", "train/clouds.py", "train/object_clouds.py",
                 "datagen/cell.py", "datagen/grasp_check.py", "datagen/grasp_refine.py", "datagen/grasp_library.py",
                 "datagen/surface_projection.py", "datagen/contexts.py", "datagen/state_contexts.py",
                 "pregrasp/feasibility/*.py", "pregrasp/hand/*.py")
"""The source that decides what a label is (the conditions drawn, the completions, the check),
relative to the repository root: a shard made by other code (docstrings, comments and layout
aside, :func:`pregrasp.io.content_hash.python_source_key`) is recomputed, not resumed (the
stage is resumable and DVC keeps its output, so after an edit of the check DVC reruns it and,
without this, every shard made before the edit would have been kept)."""


def code_version() -> str:
    """Hash of :data:`LABEL_SOURCES`."""
    return source_hash(Path(__file__).resolve().parents[1], LABEL_SOURCES)


def labels_hash(params: dict, cvae_hash: str, score_hash: str | None, code: str) -> str:
    """The stage's hash, of the parameters, the generators' hash and the code version (``code``,
    :func:`code_version`); a mining round (``score_hash`` not None) also hashes ``train.mining``
    and the mined score function."""
    up = f"{cvae_hash}/code:{code}"
    if score_hash is None:
        return stage_hash(params, "labels", upstream=up)
    return stage_hash(params, "labels", "mining", upstream=f"{up}/mined:{score_hash}")


STATE_ONLY = ("state_grasps", "state_seeds", "state_per_cell")
"""``train.labels`` keys that change only the state cells' labels."""


def _shard_params(params: dict, state: bool) -> dict:
    """``params`` as one shard's hash covers them: without the state list (a cell's labels do not
    depend on which other cells are labelled), and for a dataset or free cell without the
    options that only change state cells."""
    lab = {k: v for k, v in params["train"]["labels"].items() if state or k not in STATE_ONLY}
    return {**params, "train": {**params["train"], "labels": {**lab, "states": []}}}


def run_score_labels(params: dict, dataset_dir: Path, cvae_dir: Path, out: Path, params_path=None,
                     manifests_root=None, score_dir: Path | None = None) -> dict:
    """Label every planned cell that has no current shard; write ``labels.json``; returns it.

    ``score_dir``: a mining round (:mod:`train.label_mining`): each cell's conditions are the
    ones that score function ranks highest, not the dataset/random draw. Write it to its own
    folder and train the score function on both (``pregrasp train score --labels A B``)."""
    from datagen.dataset import read_dataset_manifest

    train_section(params, params_path)
    t0 = time.perf_counter()
    ds_m = read_dataset_manifest(dataset_dir)
    metrics = Path(cvae_dir) / "metrics.json"
    if not metrics.is_file():
        raise StageError("generator metrics missing (run the train_cvae stage first)", path=metrics)
    cvae_hash = read_json_record(metrics, {"params_hash": str}, format_version=None)["params_hash"]
    score_hash = None
    if score_dir is not None:
        if "mining" not in params["train"]:
            raise StageError("a mining round needs a 'train.mining' section", path=params_path, field="train.mining")
        sm = Path(score_dir) / "metrics.json"
        if not sm.is_file():
            raise StageError("score metrics missing (run the train_score stage first)", path=sm)
        score_hash = read_json_record(sm, {"params_hash": str}, format_version=None)["params_hash"]
    code = code_version()
    phash = labels_hash(params, cvae_hash, score_hash, code)
    # adding a state computes the new state's cells only and resumes the rest (_shard_params)
    lc = params["train"]["labels"]
    if lc.get("state_grasps", "dataset") not in STATE_GRASPS:
        raise StageError(f"expected one of {', '.join(STATE_GRASPS)}, got {lc.get('state_grasps')!r}",
                         path=params_path, field="train.labels.state_grasps")
    shash = {s: labels_hash(_shard_params(params, s), cvae_hash, score_hash, code) for s in (False, True)}
    out = Path(out)
    (out / SHARDS).mkdir(parents=True, exist_ok=True)
    cells = plan_label_cells(ds_m, params)
    have = {c.key: r for c in cells if (r := _current(out, c, shash[is_state(c.context_id)])) is not None}
    todo = [c for c in cells if c.key not in have]
    if todo:
        (out / MANIFEST).unlink(missing_ok=True)
    root = str(manifests_root) if manifests_root else None
    jobs = [_Job(c, params, shash[is_state(c.context_id)], str(dataset_dir), str(cvae_dir), str(out), root,
                 None if score_dir is None else str(score_dir)) for c in todo]
    results = make_executor(params.get("executor")).map(label_cell, jobs, desc="score labels")
    failed = {}
    for j, r in zip(jobs, results):
        if isinstance(r, Failure):
            failed[j.cell.key] = r.error
        else:
            have[j.cell.key] = r
    rows = [have[c.key] for c in cells if c.key in have]
    wall = time.perf_counter() - t0
    n_new = sum(have[c.key]["n_labels"] for c in todo if c.key in have)
    manifest = {"params_hash": phash, "code_version": code, "cvae_params_hash": cvae_hash,
                "mined_score_params_hash": score_hash,
                "cells": rows,
                "failed": dict(sorted(failed.items())),
                "totals": {"cells": len(rows), "labels": sum(r["n_labels"] for r in rows),
                           "mean_label": round(float(np.mean([r["mean_label"] for r in rows])), 6) if rows else 0.0}}
    write_json(out / MANIFEST, manifest)
    write_json(out / "timings.json", {"wall_s": round(wall, 2), "cells_computed": len(todo) - len(failed),
                                      "cells_resumed": len(cells) - len(todo),
                                      "labels_per_s": round(n_new / wall, 3) if n_new else None})
    if failed:
        raise StageError(f"{len(failed)} label cells failed: " + "; ".join(f"{k}: {e}" for k, e in failed.items()))
    return manifest
