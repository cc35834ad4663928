"""``pregrasp plan-labels``: score labels at the states the planner's own search reaches.

Why: the planner maximises the score (graph nodes by s_c, then MPPI on Eq. 3), so the states it
ends in are where the score over-estimates most, and neither the first labels (the dataset's
contexts) nor a hard-negative round (:mod:`train.label_mining`, the same contexts) holds them.
Measured on the paper profile: the mined score function fixed the sanity objects' start poses
and then pushed them 7-17 cm or knocked them over, states no label had seen. A run's
``states.npz`` (:func:`plan.run_output.path_states`) holds the object pose and finger contacts
at the start of every stage and at the end of every path tried; this module labels each such
state the way :mod:`train.score_labels` labels a context cell, with the planner's own completion
check there (:func:`plan.planner.complete_at`): the label of a condition is feasible / P.

Per state the conditions are the path's own contacts there (what the search scored), and per
mode (thumb, index, both) the ``per_mode`` exposed conditions the planner's score ranks highest
of :data:`plan.pose_probe.TOP_SCORED_POOL` times as many random ones, at least
:data:`MIN_SPACING_M` apart: where the score would send the search next.

Output, in :mod:`train.score_labels`'s layout (``OUT/shards/<key>.npz`` + ``.json`` per state,
``OUT/labels.json``), so ``pregrasp train score --labels A B OUT`` fits a score function on the
dataset's labels and these together. A state's shard is kept on a rerun while its record holds
the current hash (plan settings, the models' recorded hashes, the planner's code, this stage's
options and the run's ``states.npz``).

Which runs to label is the user's choice, and it decides what a table built afterwards means:
states of the scenes a table reports teach the score those very scenes. Label runs of training
scenes (the sanity and ladder scenes: training objects) to keep the paper scenes held out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pregrasp.errors import StageError
from pregrasp.executor import Failure, make_executor
from pregrasp.io.atomic_write import atomic_path, write_json
from pregrasp.io.content_hash import file_sha256, params_hash

STATES_FILE = "states.npz"
MIN_SPACING_M = 0.01
"""Top-scored conditions of one mode at one state differ by at least this much (thumb or index), m."""
STATES_PER_JOB = 8
"""States one worker call labels (each state draws its own seed: the split does not change a label)."""
STATE_KEYS = ("path", "stage", "object_pose", "contacts", "scenario", "object_scale")


@dataclass(frozen=True)
class StateLabelConfig:
    """The stage's options (``pregrasp plan-labels``)."""

    per_mode: int = 2
    """Top-scored conditions labelled per mode and state, beside the path's own contacts."""
    completions: int = 20
    """Generator samples per condition (P of the paper)."""
    seed: int = 0
    """Root seed; each state draws its own from it and its key."""
    certified: int = 0
    """Per state, the thumb-index pair and each finger alone of up to this many grasps the
    datagen seed search certifies there (:func:`plan.pose_probe.grasps_exist`): the positives
    the score's own picks miss where it ranks the state's good contacts low. 0: none."""


@dataclass(frozen=True)
class RunStates:
    """One run's ``states.npz``: S states (see :func:`plan.run_output.path_states`)."""

    folder: Path
    scenario: str
    object_scale: tuple[float, float, float]
    path: np.ndarray  # (S,)
    stage: np.ndarray  # (S,) N: the final state
    object_pose: np.ndarray  # (S, 4, 4) world
    contacts: np.ndarray  # (S, 2, 3) object frame, invalid token where detached
    seed: int  # the run's
    sha256: str  # of states.npz (of the scene manifest for pose states)
    labels: tuple[str, ...] = ()  # pose states (:func:`pose_states`): each state's label; () for a run


def pose_states(scenario: str, poses, params: dict) -> RunStates:
    """States of ``scenario``'s object at hand-made poses (:class:`plan.pose_probe.ProbePose`,
    each the start pose turned and moved), no finger on it: where a push the planner should find
    takes the object (a box slid over a table edge), to label beside the states runs reach. The
    poses are taken as given, not settled in the simulation: give poses where the object rests.
    A pose that puts the object more than :data:`POSE_MAX_OVERLAP_M` into the environment, or two
    poses of one label, is a StageError naming the pose."""
    from plan.pose_probe import environment_overlap_m
    from plan.scene import load_scene
    from train.cvae import INVALID_TOKEN

    scene = load_scene(scenario, params)
    labels = [p.label for p in poses]
    if len(set(labels)) != len(labels):
        raise StageError(f"two poses of {scenario} share a label", field="--pose")
    T = np.stack([p.pose(scene.object_pose) for p in poses])
    for p, t in zip(poses, T):
        if (d := environment_overlap_m(scene, t)) > POSE_MAX_OVERLAP_M:
            raise StageError(f"pose {p.label!r} puts the object {d * 1000:.1f} mm into the environment",
                             path=scene.path, field="--pose")
    S = len(poses)
    return RunStates(scene.path, scene.manifest.id, tuple(float(v) for v in scene.obj.scale),
                     np.full(S, -1), np.full(S, -1), T, np.full((S, 2, 3), INVALID_TOKEN), 0, file_sha256(scene.path),
                     tuple(labels))


def label_poses_of(manifest) -> dict:
    """{scenario: [:class:`plan.pose_probe.ProbePose`, ...]} of a
    :class:`pregrasp.manifest.label_poses_manifest.LabelPosesManifest`: every scene at every pose."""
    from plan.pose_probe import ProbePose

    poses = [ProbePose(p.label, tuple(p.move_m), tuple(p.turn_deg), None if p.pivot_m is None else tuple(p.pivot_m))
             for p in manifest.poses]
    return {sc: list(poses) for sc in manifest.scenarios}


POSE_MAX_OVERLAP_M = 0.002
"""A given pose may sit at most this deep in the environment (m): resting contact, not inside."""


def read_states(folder) -> RunStates:
    """A run folder's states; a missing or malformed ``states.npz`` (a run made before it was
    written, or not a plan run) is a StageError naming the file and the array."""
    import json

    folder = Path(folder)
    f, m = folder / STATES_FILE, folder / "metrics.json"
    if not f.is_file() or not m.is_file():
        raise StageError(f"not a plan run with states (rerun it: {STATES_FILE} and metrics.json are written by "
                         "`pregrasp plan`)", path=f if m.is_file() else m)
    with np.load(f) as z:
        missing = [k for k in STATE_KEYS if k not in z.files]
        if missing:
            raise StageError(f"missing arrays {missing}", path=f, field=missing[0])
        a = {k: z[k] for k in STATE_KEYS}
    S = len(a["path"])
    shapes = {"stage": (S,), "object_pose": (S, 4, 4), "contacts": (S, 2, 3), "object_scale": (3,)}
    for k, shape in shapes.items():
        if a[k].shape != shape:
            raise StageError(f"expected shape {shape}, got {a[k].shape}", path=f, field=k)
    for k in ("object_pose", "contacts"):
        if not np.all(np.isfinite(a[k])):
            raise StageError("not finite", path=f, field=k)
    seed = json.loads(m.read_text()).get("seed")
    if not isinstance(seed, int):
        raise StageError("expected an integer run seed", path=m, field="seed")
    return RunStates(folder, str(a["scenario"]), tuple(float(v) for v in a["object_scale"]), a["path"], a["stage"],
                     a["object_pose"], a["contacts"], seed, file_sha256(f))


def find_runs(roots) -> list[Path]:
    """Every plan run under ``roots`` (run folders or folders of them, e.g. an experiment's): the
    folders whose ``metrics.json`` names a scenario, a seed and its paths; sorted. A root with
    none is a StageError naming it."""
    import json

    runs = []
    for r in map(Path, roots):
        found = []
        for m in sorted(r.rglob("metrics.json")):
            try:
                d = json.loads(m.read_text())
            except (OSError, ValueError):
                continue
            if isinstance(d, dict) and {"scenario", "seed", "paths"} <= d.keys():
                found.append(m.parent)
        if not found:
            raise StageError("no plan runs (folders whose metrics.json has scenario, seed and paths) under it", path=r)
        runs += found
    return sorted(set(runs))


def state_key(run: RunStates, i: int) -> str:
    """The shard name of state ``i``: scenario, run seed, the first digits of the states file's
    hash (two runs of one scene and seed, in different experiments, stay apart), path, stage; for
    pose states the scenario, the pose's label and the first digits of a hash of the manifest and
    the pose (one pose added to a scene's list keeps the others' shards)."""
    if run.labels:
        h = params_hash({"manifest": run.sha256, "pose": np.round(run.object_pose[i], 9).tolist()}, length=8)
        return f"{run.scenario}__pose-{run.labels[i]}__{h}"
    return f"{run.scenario}__seed{run.seed}__{run.sha256[:8]}__p{int(run.path[i]):02d}__s{int(run.stage[i])}"


def spaced_top(scores: np.ndarray, conds: np.ndarray, k: int, min_spacing_m: float = MIN_SPACING_M) -> np.ndarray:
    """Indices of up to ``k`` of ``conds`` (n, 2, 3) by descending ``scores`` (n,), each at least
    ``min_spacing_m`` from every one picked before in thumb or index (max over coordinates)."""
    picked: list[int] = []
    for i in np.argsort(-np.asarray(scores), kind="stable"):
        if len(picked) == k:
            break
        if all(np.abs(conds[i] - conds[j]).max() >= min_spacing_m for j in picked):
            picked.append(int(i))
    return np.asarray(picked, np.int64)


def state_conditions(scene, sf, cell, pose: np.ndarray, own: np.ndarray, per_mode: int, reach_m: float,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(conditions (k, 2, 3) object frame, invalid token for an absent finger; their mode index
    into :data:`train.cvae.MODES` (k,); which is the path's own (k,) bool) at one state: ``own``
    (2, 3), the path's contacts, first when a finger is on, then per mode the ``per_mode`` exposed
    ones ``sf`` ranks highest (:func:`spaced_top` over :data:`plan.pose_probe.TOP_SCORED_POOL` x
    ``per_mode`` random ones)."""
    from plan.pose_probe import TOP_SCORED_POOL, condition_scores, exposed_contacts
    from train.cvae import INVALID_TOKEN, MODES

    conds, modes = [], []
    on = np.abs(own).max(axis=1) < INVALID_TOKEN / 2
    if on.any():
        conds.append(np.where(on[:, None], own, INVALID_TOKEN))
        modes.append(MODES.index("both" if on.all() else ("thumb" if on[0] else "index")))
    pools = [exposed_contacts(cell.pts, cell.nrm, pose, scene.boxes, per_mode * TOP_SCORED_POOL, reach_m, rng, m)
             for m in MODES]
    scores = np.split(condition_scores(scene, sf, np.concatenate(pools), pose),  # one encoding of the cloud
                      np.cumsum([len(pool) for pool in pools])[:-1])
    for m, pool, s in zip(MODES, pools, scores):
        top = spaced_top(s, pool, per_mode)
        conds += list(pool[top])
        modes += [MODES.index(m)] * len(top)
    is_own = np.zeros(len(conds), bool)
    is_own[:1] = on.any()
    return np.asarray(conds, float).reshape(-1, 2, 3), np.asarray(modes, np.int64), is_own


def certified_conditions(cell, params: dict, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(conditions (k, 2, 3) object frame, their mode index into :data:`train.cvae.MODES` (k,)):
    per grasp the datagen seed search certifies in ``cell`` (up to ``n``, palm approaches
    :data:`plan.pose_probe.CERTIFIED_MIN_ANGLE_DEG` apart) its thumb-index pair, its thumb alone
    and its index alone; none where the search finds no grasp."""
    from plan.pose_probe import CERTIFIED_MIN_ANGLE_DEG, certified_contacts, grasps_exist
    from train.cvae import MODES

    _, grasps = grasps_exist(cell, params, int(n), CERTIFIED_MIN_ANGLE_DEG)
    conds = [certified_contacts(grasps, m) for m in MODES]
    modes = [np.full(len(grasps), MODES.index(m), np.int64) for m in MODES]
    return np.concatenate(conds).reshape(-1, 2, 3), np.concatenate(modes)


@dataclass(frozen=True)
class _Job:
    run: RunStates
    keys: tuple[str, ...]  # the states of this run still to label (the rest are current)
    params: dict
    models: str
    dataset: str
    out: str
    phash: str
    cfg: StateLabelConfig


def _label_run(job: _Job) -> list[dict]:
    """Worker: label the states ``job.keys`` of one run and write their shards; their records."""
    from datagen.stage import cell_seed
    from plan.planner import complete_at, scene_cell, scene_score
    from plan.pose_probe import FALLBACK_REACH_M, MODE_ACTIVE
    from plan.scene import load_scene
    from plan.stage import _models
    from pregrasp.geometry.environment_distance import box_arrays
    from train.cvae import MODES
    from train.score_labels import SHARDS

    run, params = job.run, job.params
    models = _models(params, Path(job.models), Path(job.dataset))
    scene = load_scene(run.folder if run.labels else run.scenario, params,  # pose states: the manifest's path
                       scale=None if np.allclose(run.object_scale, 1.0) else run.object_scale)
    sf = scene_score(scene, models, params, run.seed)
    reach = float(models.reach[0, 1]) if models.reach is not None else FALLBACK_REACH_M
    box_poses, box_half = box_arrays(scene.boxes)
    restarts, P = int(params["plan"]["check_restarts"]), int(job.cfg.completions)
    rows = []
    for i in range(len(run.path)):
        key = state_key(run, i)
        if key not in job.keys:
            continue
        t0 = time.perf_counter()
        seed = cell_seed(job.cfg.seed, key)
        T = run.object_pose[i]
        cell = scene_cell(scene, T, seed, params)
        conds, modes, own = state_conditions(scene, sf, cell, T, run.contacts[i], job.cfg.per_mode, reach,
                                        np.random.default_rng(seed))
        cert = np.zeros(len(conds), bool)
        if job.cfg.certified:
            extra, extra_modes = certified_conditions(cell, params, job.cfg.certified)
            conds, modes = np.concatenate([conds, extra]), np.concatenate([modes, extra_modes])
            cert = np.concatenate([cert, np.ones(len(extra), bool)])
            own = np.concatenate([own, np.zeros(len(extra), bool)])
        labels = np.zeros(len(conds))
        for k, c in enumerate(conds):
            active = np.array(MODE_ACTIVE[MODES[modes[k]]])
            _, _, feas, _, _ = complete_at(scene, models, c, active, T, P, seed + k, params, restarts, cell)
            labels[k] = feas.mean()
        arrays = {"mode": modes, "thumb": conds[:, 0], "index": conds[:, 1], "label": labels,
                  "from_dataset": np.zeros(len(conds), bool), "own_contacts": own, "certified": cert, "object_pose": T,
                  "env_box_poses": box_poses, "env_box_half_extents": box_half,
                  "scale": np.asarray(scene.obj.scale, float)}
        npz = Path(job.out) / SHARDS / f"{key}.npz"
        with atomic_path(npz) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        rec = {"cell_key": key, "object_id": scene.obj.object_id, "context_id": f"run:{run.scenario}",
               "scale": [float(v) for v in scene.obj.scale], "seed": seed, "params_hash": job.phash,
               "run": str(run.folder), "path": int(run.path[i]), "stage": int(run.stage[i]),
               "pose": run.labels[i] if run.labels else None, "certified": int(cert.sum()),
               "modes": [MODES[m] for m in modes], "n_labels": int(len(conds)),
               "mean_label": round(float(labels.mean()), 6) if len(conds) else 0.0, "npz_sha256": file_sha256(npz),
               "wall_s": round(time.perf_counter() - t0, 3)}
        write_json(npz.with_suffix(".json"), rec)
        rows.append(rec)
    return rows


def _current(out: Path, key: str, phash: str) -> dict | None:
    """The record of a kept shard: its hash is ``phash`` and its npz is the one recorded."""
    from datagen.shard_io import read_json_record
    from train.score_labels import SHARDS

    meta, npz = out / SHARDS / f"{key}.json", out / SHARDS / f"{key}.npz"
    if not meta.is_file() or not npz.is_file():
        return None
    try:
        rec = read_json_record(meta, {"params_hash": str, "npz_sha256": str}, format_version=None)
    except StageError:
        return None
    return rec if rec["params_hash"] == phash and file_sha256(npz) == rec["npz_sha256"] else None


def state_labels_hash(params: dict, models_dir, cfg: StateLabelConfig, states_sha: str) -> str:
    """A state shard's hash: the plan hash (settings, the models' recorded hashes, the code:
    :func:`plan.stage.plan_hash`), the datagen check's friction and force, this stage's options and
    the run's states file."""
    from plan.stage import plan_hash

    dg = params.get("datagen", {})
    return params_hash({"plan": plan_hash(params, Path(models_dir)), "mu": dg.get("mu"), "f_min_N": dg.get("f_min_N"),
                        "cfg": vars(cfg), "states": states_sha})


def run_state_labels(roots, out, params: dict, models_dir, dataset_dir, cfg: StateLabelConfig,
                     poses: dict | None = None) -> dict:
    """Label every state of the plan runs under ``roots`` and of ``poses`` ({scenario: [ProbePose,
    ...]}, :func:`pose_states`) that has no current shard; write ``OUT/labels.json`` (the cells
    of :mod:`train.score_labels`'s manifest); returns it. Every run and pose is read (and a bad
    one refused) before any work."""
    from train.score_labels import MANIFEST, SHARDS

    t0 = time.perf_counter()
    if not roots and not poses:
        raise StageError("nothing to label: give plan runs or scenario poses", field="--runs")
    runs = [read_states(f) for f in find_runs(roots)] if roots else []
    runs += [pose_states(sc, ps, params) for sc, ps in (poses or {}).items()]
    if not any(len(r.path) for r in runs):
        raise StageError("the plan runs hold no simulated states", path=Path(roots[0]) if roots else None)
    out = Path(out)
    (out / SHARDS).mkdir(parents=True, exist_ok=True)
    keys, have, jobs = [], {}, []
    for r in runs:
        phash = state_labels_hash(params, models_dir, cfg, r.sha256)
        ks = [state_key(r, i) for i in range(len(r.path))]
        keys += ks
        have.update({k: rec for k in ks if (rec := _current(out, k, phash)) is not None})
        todo = tuple(k for k in ks if k not in have)
        for c in range(0, len(todo), STATES_PER_JOB):  # a scene's poses are many states of one "run"
            jobs.append(_Job(r, todo[c:c + STATES_PER_JOB], params, str(models_dir), str(dataset_dir), str(out),
                             phash, cfg))
    if len(set(keys)) != len(keys):
        raise StageError("two runs hold the same states (the same folder given twice?)",
                         path=Path(roots[0]) if roots else None)
    if jobs:
        (out / MANIFEST).unlink(missing_ok=True)
    failed = {}
    for j, res in zip(jobs, make_executor(params.get("executor")).map(_label_run, jobs, desc="state labels")):
        if isinstance(res, Failure):
            failed[str(j.run.folder)] = res.error
        else:
            have.update({rec["cell_key"]: rec for rec in res})
    if failed:
        raise StageError(f"{len(failed)} runs failed: " + "; ".join(f"{k}: {e}" for k, e in failed.items()))
    rows = [have[k] for k in keys]
    labels = np.concatenate([np.load(out / SHARDS / f"{k}.npz")["label"] for k in keys])
    manifest = {"params_hash": params_hash({"states": [r["params_hash"] + r["npz_sha256"] for r in rows]}),
                "kind": "planner states", "runs": [str(r.folder) for r in runs], "cells": rows,
                "failed": {},
                "totals": {"cells": len(rows), "labels": int(len(labels)),
                           "mean_label": round(float(labels.mean()), 6) if len(labels) else 0.0,
                           "positive": int((labels > 0).sum())}}
    write_json(out / MANIFEST, manifest)
    write_json(out / "timings.json", {"wall_s": round(time.perf_counter() - t0, 2),
                                      "states_computed": sum(len(j.keys) for j in jobs),
                                      "states_resumed": len(keys) - sum(len(j.keys) for j in jobs)})
    return manifest
