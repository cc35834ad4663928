"""The ``train_score`` stage: one score function per variant (see :mod:`train.score_net`) on the
score labels, with held-out metrics and the variants ranked by each.

Outputs in ``OUT``: ``score_<variant>.ckpt`` and ``metrics.json``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from datagen.shard_io import read_json_record
from pregrasp.errors import StageError
from pregrasp.io.atomic_write import write_json
from pregrasp.io.content_hash import params_hash
from train.checkpoint import load_model
from train.clouds import context_cloud
from train.fitting import make_trainer, save_checkpoint, seed_all
from train.lit_score import LitScore
from train.object_clouds import ObjectBank
from train.score_labels import MANIFEST, SHARDS
from train.score_metrics import score_metrics
from train.score_net import VARIANTS
from train.train_params import stage_hash, train_section


def label_dirs(labels_dirs) -> list[Path]:
    """One label folder or several, as a list of paths."""
    return [Path(labels_dirs)] if isinstance(labels_dirs, (str, Path)) else [Path(d) for d in labels_dirs]


def _combined_hash(hashes: list[str]) -> str:
    """The one folder's own hash, or (several folders, e.g. a mining round) the hash of their hashes in order."""
    return hashes[0] if len(hashes) == 1 else params_hash({"label_sets": hashes})


def label_sets_hash(labels_dirs) -> str:
    """The hash a score function fitted on these label folders records as its upstream."""
    return _combined_hash([read_json_record(d / MANIFEST, {"params_hash": str}, format_version=None)["params_hash"]
                           for d in label_dirs(labels_dirs)])


def load_labels(labels_dirs, params: dict, bank: ObjectBank):
    """(clouds (U, N, 4) one per label cell, cloud index (n,), conditions (n, 6), labels (n,), cell
    keys (U,), labels hash) over one label folder or several (their cells in order)."""
    dirs = label_dirs(labels_dirs)
    n_pts, seed = int(params["train"]["cloud_points"]), int(params["train"]["seed"])
    clouds, idx, cond, y, keys, hashes = [], [], [], [], [], []
    for labels_dir in dirs:
        m = read_json_record(labels_dir / MANIFEST, {"params_hash": str, "cells": list}, format_version=None)
        hashes.append(m["params_hash"])
        for row in m["cells"]:
            u = len(clouds)
            z = np.load(labels_dir / SHARDS / f"{row['cell_key']}.npz")
            obj = bank.get(row["object_id"], row["scale"])
            clouds.append(context_cloud(obj.points, z["object_pose"], z["env_box_poses"],
                                        z["env_box_half_extents"], n_pts, seed + u))
            n = len(z["label"])
            idx.append(np.full(n, u)), cond.append(np.concatenate([z["thumb"], z["index"]], 1)), y.append(z["label"])
            keys.append(row["cell_key"])
    if not clouds:
        raise StageError("no score labels (run the score_labels stage first)", path=dirs[0] / MANIFEST)
    return (np.stack(clouds), np.concatenate(idx), np.concatenate(cond), np.concatenate(y), keys,
            _combined_hash(hashes))


def run_train_score(params: dict, labels_dir, pretrain_dir: Path, out: Path, params_path=None,
                    manifests_root=None, progress: bool = True) -> dict:
    tc = train_section(params, params_path)
    sc = tc["score"]
    bank = ObjectBank(params, manifests_root)
    clouds, idx, cond, y, keys, labels_hash = load_labels(labels_dir, params, bank)
    phash = stage_hash(params, "score", "pretrain", upstream=labels_hash)
    rng = np.random.default_rng(int(tc["seed"]))
    val = rng.random(len(y)) < float(sc["holdout_fraction"])
    if val.all() or not val.any():
        val = np.arange(len(y)) % 5 == 4
    tr = ~val
    t = [torch.as_tensor(a) for a in (idx, cond.astype(np.float32), y.astype(np.float32))]
    dl_tr = lambda: DataLoader(TensorDataset(*(a[tr] for a in t)), batch_size=int(sc["batch"]), shuffle=True,  # noqa: E731
                               generator=torch.Generator().manual_seed(int(tc["seed"])))
    dl_va = DataLoader(TensorDataset(*(a[val] for a in t)), batch_size=256)
    clouds_t = torch.as_tensor(clouds).float()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"params_hash": phash, "label_sets": [d.name for d in label_dirs(labels_dir)],
               "labels": {"train": int(tr.sum()), "val": int(val.sum()),
                                                "mean_label": round(float(y.mean()), 4)}, "variants": {}}
    baseline = score_metrics(y[val], np.full(int(val.sum()), y[tr].mean()))
    metrics["constant_predictor"] = baseline
    variants = list(sc["variants"])
    for v in variants:
        if v not in VARIANTS:
            raise StageError(f"unknown score variant '{v}'; valid: {', '.join(VARIANTS)}", path=params_path,
                             field="train.score.variants")
    for v in variants:
        seed_all(int(tc["seed"]) + list(VARIANTS).index(v))  # the same fit whichever others are listed
        model = LitScore(encoder=tc["encoder"], hidden=list(sc["hidden"]), variant=v, lr=float(sc["lr"]),
                         params_hash=phash, local=sc.get("local"))
        layout, pretrained = VARIANTS[v]
        if pretrained:
            enc = load_model(Path(pretrain_dir) / f"encoder_{layout}.ckpt", "pretrain")
            model.freeze_encoder(enc.encoder.state_dict())
        model.clouds = clouds_t
        trainer = make_trainer(f"score[{v}]", int(sc["epochs"]), tc.get("accelerator", "cpu"), progress)
        t0 = time.perf_counter()
        trainer.fit(model, dl_tr(), dl_va)
        fit_s = time.perf_counter() - t0
        save_checkpoint(trainer, out / f"score_{v}.ckpt")
        model.eval()
        with torch.no_grad():
            pred = model.predict(clouds_t[t[0][val]], t[1][val]).numpy()
        metrics["variants"][v] = {**score_metrics(y[val], pred), "fit_s": round(fit_s, 2)}
    mv = metrics["variants"]

    def rank(key: str, reverse: bool) -> list[str]:
        have = [v for v in mv if mv[v][key] is not None]
        return sorted(have, key=lambda v: mv[v][key], reverse=reverse)

    metrics["ranking"] = {"mse": rank("mse", False), "spearman": rank("spearman", True),
                          "roc_auc": rank("roc_auc", True)}
    write_json(out / "metrics.json", metrics)
    return metrics
