"""The ``pretrain_encoder`` stage: a pretraining task for the score function's encoders.

Task: *fingertip clearance*. Given the encoded cloud of an object in a context (xyz plus the
environment-distance channel, occluded points removed) and a query point on the visible surface
with its outward normal, predict how far a fingertip could back away from that point along the
normal before it meets an obstacle (capped at ``D_MAX_M``, divided by it).

Why this task: the score function has to judge whether a finger placed at a point can be part of
a grasp in this context, and the first thing that decides it is whether the hand has room there.
Clearance needs both the shape (which way the surface faces) and the environment (where the
boxes are), its labels are exact and free (a ray-box test), so the encoder can see far more
contexts than there are score labels: every object and scale of the dataset in each context its
cells use and with no environment (:func:`pretrain_contexts`). One encoder is pretrained per
input layout (xyz + distance, xyz only, distance only), so each ablation variant gets a
pretrained encoder for exactly what it sees.

Outputs in ``OUT``: ``encoder_<layout>.ckpt`` and ``metrics.json`` (validation MSE against the
MSE of predicting the training mean, per layout).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from datagen.contexts import CONTEXTS, make_context
from pregrasp.errors import StageError
from pregrasp.geometry.environment_distance import OCCLUSION_M, box_arrays, box_distance, ray_clearance
from pregrasp.io.atomic_write import write_json
from train.clouds import D_MAX_M, context_cloud
from train.fitting import make_trainer, save_checkpoint, seed_all
from train.lit_pretrain import LitPretrain
from train.object_clouds import ObjectBank
from train.score_net import LAYOUTS
from train.train_params import stage_hash, train_section


def clearance_samples(obj, object_pose, boxes, n_points: int, n_queries: int, seed: int):
    """(cloud (n_points, 4), queries (n_queries, 6) object frame, targets (n_queries,) in [0, 1])."""
    poses, half = box_arrays(boxes)
    cloud = context_cloud(obj.points, object_pose, poses, half, n_points, seed)
    R, t = object_pose[:3, :3], object_pose[:3, 3]
    pw, nw = obj.points @ R.T + t, obj.normals @ R.T
    vis = np.flatnonzero(box_distance(pw, poses, half) > OCCLUSION_M)
    if len(vis) == 0:
        vis = np.arange(len(pw))
    q = np.random.default_rng(seed).choice(vis, size=n_queries, replace=len(vis) < n_queries)
    target = ray_clearance(pw[q] + 1e-4 * nw[q], nw[q], poses, half, D_MAX_M) / D_MAX_M
    return cloud, np.concatenate([obj.points[q], obj.normals[q]], 1), target


def pretrain_contexts(dataset_manifest: dict) -> list[str]:
    """The contexts a dataset pretrains on: those its cells use and ``free``, in the registry's
    order, so a context registered later, or one the profile leaves out, changes nothing."""
    used = {r["context_id"] for r in dataset_manifest["cells"]} | {"free"}
    return [c for c in CONTEXTS if c in used]


def run_pretrain(params: dict, dataset_dir: Path, out: Path, params_path=None, manifests_root=None,
                 progress: bool = True) -> dict:
    from datagen.dataset import read_dataset_manifest

    tc = train_section(params, params_path)
    pc = tc["pretrain"]
    m = read_dataset_manifest(dataset_dir)
    pairs = sorted({(r["object_id"], tuple(r["scale"])) for r in m["cells"]})
    contexts = pretrain_contexts(m)
    if not pairs:
        raise StageError("the dataset holds no cells", path=Path(dataset_dir) / "dataset.json")
    phash = stage_hash(params, "pretrain", upstream=m["params_hash"])
    bank = ObjectBank(params, manifests_root)
    clouds, queries, targets = [], [], []
    k = 0
    for oid, scale in pairs:
        obj = bank.get(oid, scale)
        for ctx in contexts:
            try:
                g = make_context(ctx, obj.vertices, [v for v, _ in obj.parts])
            except StageError:
                continue  # this context cannot hold this object
            for _ in range(int(pc["clouds_per_context"])):  # other point subsets and queries
                c, q, y = clearance_samples(obj, g.object_pose, g.boxes, int(tc["cloud_points"]),
                                            int(pc["queries_per_cloud"]), int(tc["seed"]) + k)
                clouds.append(c), queries.append(q), targets.append(y)
                k += 1
    if len(clouds) < 2:
        raise StageError(f"{len(clouds)} pretraining cloud(s): too few to hold one out (more objects, contexts "
                         "or clouds per context)", path=Path(dataset_dir) / "dataset.json",
                         field="train.pretrain.clouds_per_context")
    clouds_t = torch.as_tensor(np.stack(clouds)).float()
    q_t, y_t = torch.as_tensor(np.stack(queries)).float(), torch.as_tensor(np.stack(targets)).float()
    rng = np.random.default_rng(int(tc["seed"]))
    val = rng.random(len(clouds)) < 0.2
    if val.all() or not val.any():
        val = np.arange(len(clouds)) % 5 == 4
        val[-1] = True  # a dataset of a cell or two still validates on one cloud
    tr = ~val
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"params_hash": phash, "task": "fingertip clearance along the normal, capped at "
               f"{D_MAX_M} m", "clouds": {"train": int(tr.sum()), "val": int(val.sum())}, "layouts": {}}
    base = float(((y_t[val] - y_t[tr].mean()) ** 2).mean())
    for i, layout in enumerate(LAYOUTS):
        seed_all(int(tc["seed"]) + i)
        model = LitPretrain(encoder=tc["encoder"], layout=layout, lr=float(pc["lr"]), params_hash=phash)
        model.clouds = clouds_t
        idx = torch.arange(len(clouds))
        dl_tr = DataLoader(TensorDataset(idx[tr], q_t[tr], y_t[tr]), batch_size=int(pc["batch"]), shuffle=True,
                           generator=torch.Generator().manual_seed(int(tc["seed"])))
        dl_va = DataLoader(TensorDataset(idx[val], q_t[val], y_t[val]), batch_size=int(pc["batch"]))
        trainer = make_trainer(f"pretrain[{layout}]", int(pc["epochs"]), tc.get("accelerator", "cpu"), progress)
        t0 = time.perf_counter()
        trainer.fit(model, dl_tr, dl_va)
        save_checkpoint(trainer, out / f"encoder_{layout}.ckpt")
        metrics["layouts"][layout] = {"val_mse": round(float(trainer.callback_metrics["val_mse"]), 6),
                                      "mean_predictor_mse": round(base, 6),
                                      "fit_s": round(time.perf_counter() - t0, 2)}
    write_json(out / "metrics.json", metrics)
    return metrics
