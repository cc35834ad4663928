"""The ``train_cvae`` stage: three grasp generators from a datagen dataset, and their completion
feasibility rate on held-out grasps of training objects and on objects never trained on.

Outputs in ``OUT``: ``cvae_<mode>.ckpt`` (Lightning checkpoints) and ``metrics.json``.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from datagen.dataset import load_dataset
from datagen.grasp_library import GraspLibrary
from datagen.shard_io import read_json_record
from pregrasp.errors import StageError
from pregrasp.executor import make_executor
from train.completion import CompletionCheck, generators_for, given_fingers
from train.completion_jobs import RECALL, CheckSettings, run_checks
from train.cvae import MODES, CvaeConfig
from train.fitting import make_trainer, save_checkpoint, seed_all
from train.generator_metrics import write_generator_metrics
from train.grasp_split import make_split
from train.inference import load_generators
from train.lit_cvae import LitCvae
from train.object_clouds import ObjectBank, scale_key
from train.train_params import stage_hash, train_section


def _loader(split, mask, batch: int, shuffle: bool, seed: int, repeat: np.ndarray | None = None) -> DataLoader | None:
    """The grasps of ``mask`` (n,) bool as batches; ``repeat`` (n,) int: how many times each
    grasp is in an epoch (the focus objects' oversampling, :func:`focus_repeats`; default once)."""
    if not mask.any():
        return None
    rows = np.flatnonzero(mask)
    if repeat is not None:
        rows = np.repeat(rows, repeat[rows])
    data = TensorDataset(torch.as_tensor(split.cloud_idx[rows]), torch.as_tensor(split.tips[rows]).float(),
                         torch.as_tensor(split.hands[rows]).float())
    return DataLoader(data, batch_size=batch, shuffle=shuffle, generator=torch.Generator().manual_seed(seed))


def focus_repeats(object_ids, cc: dict, params_path=None) -> np.ndarray | None:
    """(n,) int: each grasp's copies in a training epoch, ``train.cvae.focus_repeat`` for the
    grasps of ``train.cvae.focus_objects``, 1 for the rest; None without focus objects. A new
    object's few hundred grasps among tens of thousands would hardly move a fine-tuned
    generator (``init_from``); the others stay in every epoch so it keeps what it knew."""
    focus = list(cc.get("focus_objects") or [])
    if not focus:
        return None
    k = cc.get("focus_repeat", 1)
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise StageError(f"expected a whole number at least 1, got {k!r}", path=params_path,
                         field="train.cvae.focus_repeat")
    ids = np.asarray(object_ids)
    missing = sorted(set(focus) - set(ids.tolist()))
    if missing:
        raise StageError(f"no grasps of {', '.join(missing)} in the dataset", path=params_path,
                         field="train.cvae.focus_objects")
    return np.where(np.isin(ids, focus), k, 1)


def start_weights(model: LitCvae, cc: dict, mode: str, params_path=None) -> None:
    """With ``train.cvae.init_from`` (a folder of ``cvae_<mode>.ckpt``), ``model`` starts from that
    generator's weights (fine-tuning: the same architecture, refused otherwise); else unchanged."""
    init = cc.get("init_from")
    if not init:
        return
    from train.checkpoint import load_model

    path = Path(init) / f"cvae_{mode}.ckpt"
    start = load_model(path, "cvae")
    try:
        model.load_state_dict(start.state_dict())
    except RuntimeError:
        raise StageError("its generator's layers differ from train.cvae's (fine-tuning needs the same "
                         "architecture)", path=path, field="train.cvae.init_from") from None


def novel_conditions(ds, split, mode: str, tolerance_m: float) -> np.ndarray:
    """(n,) bool: held-out grasps of training objects whose given fingers (``mode``) lie farther
    than ``tolerance_m`` from the same fingers of every training grasp of that object at that
    scale, in any context (for two fingers: the farther of the two).

    The perturbation walk moves a few fingers at a time, so most of its grasps share their thumb
    and index with a neighbour: measured on the paper dataset, the median held-out grasp's thumb
    lies 0 mm from a training grasp's thumb of its cell, and 90 % within 3.5 mm. Completing such a
    condition tests recall of the training set; only these "novel" conditions test completion
    from a contact the generator has not seen on an object it has."""
    f = np.flatnonzero(given_fingers(mode))
    keys = np.array([scale_key(o, s) for o, s in zip(ds.object_id, ds.scale)])
    train = split.split == "train"
    novel = np.zeros(len(keys), bool)
    for k in np.unique(keys[split.split == "seen"]):
        rows = np.flatnonzero((keys == k) & (split.split == "seen"))
        ref = split.tips[(keys == k) & train][:, f]  # (m, F, 3)
        if len(ref) == 0:
            novel[rows] = True
            continue
        d = np.linalg.norm(split.tips[rows][:, None, f] - ref[None], axis=-1).max(-1)  # (r, m)
        novel[rows] = d.min(1) > tolerance_m
    return novel


def failure_shares(reasons: Counter, n: int) -> dict:
    """The share of ``n`` completions that failed first at each criterion of the check
    (:attr:`datagen.grasp_check.CheckResult.reason` counted), by criterion name."""
    return {k: round(c / n, 4) for k, c in sorted(reasons.items())} if n else {}


SPLITS = ("seen", "unseen", "seen_novel")


def completion_rates(models: dict, ds, split, params: dict, cc: dict, seed: int, manifests_root=None,
                     splits: tuple = SPLITS, modes: tuple = MODES) -> dict:
    """Feasible fraction of ``cc['samples']`` completions per held-out grasp, per mode and split,
    and the fraction of the held-out grasps themselves that pass the same check (with the same IK
    warm starts from the training grasps): what a perfect generator would score.

    Splits: ``seen`` (held-out grasps of training objects), ``unseen`` (held-out objects) and
    ``seen_novel``: per mode, the held-out grasps of training objects whose given fingers are
    farther than the IK tip tolerance from every training grasp's (:func:`novel_conditions`).
    Only ``splits`` and ``modes`` are evaluated; the others are still drawn, so a split's draw is
    the same whichever are asked for (the recall is over every drawn grasp of a split either way).
    Each mode also gives the share of completions that failed at each criterion of the check
    (``failures``) and its rate per object (``by_object``: object id -> rate and grasps). The
    checks run on ``params.yaml: executor`` (:mod:`train.completion_jobs`), one per grasp and mode
    however many splits draw the grasp; ``checks_per_s`` is per worker."""
    train = split.split == "train"
    library = GraspLibrary(ds.contacts[train], ds.hand_q[train], ds.object_pose[train], ds.object_id[train])
    rng = np.random.default_rng(seed)
    check = CompletionCheck.from_dict(params["train"].get("completion_check"))
    models = generators_for(models, check)

    def draw(mask: np.ndarray) -> list[int]:
        rows = []
        for key in sorted(set(ds.cell_key[mask])):
            idx = np.flatnonzero((ds.cell_key == key) & mask)
            rows.extend(rng.permutation(idx)[: int(cc["eval_grasps_per_cell"])].tolist())
        cap = int(cc.get("eval_max_grasps", len(rows)))
        return sorted(rng.permutation(rows)[:cap].tolist()) if len(rows) > cap else rows

    # every draw first, in one order, so a split's rows do not depend on which splits are asked for
    drawn = {which: {mode: rows for mode in MODES} for which in ("seen", "unseen")
             for rows in [draw(split.split == which)]}
    novel_of_seen = {}
    if "seen_novel" in splits:
        seen = split.split == "seen"
        drawn["seen_novel"] = {}
        tol = float(params.get("datagen", {}).get("ik", {}).get("tip_tolerance_m", 0.005))
        for mode in MODES:
            novel = novel_conditions(ds, split, mode, tol)
            drawn["seen_novel"][mode] = draw(novel)
            novel_of_seen[mode] = round(float(novel[seen].mean()), 4) if seen.any() else None
    # one check per (grasp, mode) and per grasp for the recall, however many splits draw it
    tasks = {(i, m) for which in splits for m, rows in drawn[which].items() if m in modes for i in rows}
    tasks |= {(i, RECALL) for which in splits for rows in drawn[which].values() for i in rows}
    settings = CheckSettings(models, library, check, ds.manifest, params, int(cc["samples"]), int(cc["check_restarts"]),
                             seed, manifests_root)
    executor = make_executor(params.get("executor"))
    done = run_checks(tasks, ds.cell_key, split.clouds, split.cloud_idx, split.tips, settings, executor,
                      params.get("executor"))

    def rate(mode: str, rows: list[int]) -> dict:
        got = [done[(i, mode)] for i in rows]
        reasons = sum((g[1] for g in got), Counter())
        n_done = len(got) * int(cc["samples"])
        objects, rates = ds.object_id[np.asarray(rows, int)], np.array([g[0] for g in got], float)
        by_object = {str(o): {"rate": round(float(rates[objects == o].mean()), 4), "grasps": int((objects == o).sum())}
                     for o in sorted(set(objects.tolist()))}
        return {"rate": round(float(np.mean([g[0] for g in got])), 4) if got else None, "grasps": len(got),
                "checks_per_s": round(n_done / max(sum(g[2] for g in got), 1e-9), 2),  # per worker
                "failures": failure_shares(reasons, n_done), "by_object": by_object}

    def summary(by_mode: dict, rows: list[int]) -> dict:
        ok = [m["rate"] for m in by_mode.values() if m["rate"] is not None]
        # the ceiling the check itself puts on these rates: the held-out grasps as they are
        recall = [done[(i, RECALL)][0] for i in rows]
        return {"by_mode": by_mode, "mean": round(float(np.mean(ok)), 4) if ok else None,
                "check_recall_on_dataset_grasps": round(float(np.mean(recall)), 4) if recall else None}

    out: dict = {}
    for which in ("seen", "unseen"):
        if which in splits:
            out[which] = summary({mode: rate(mode, drawn[which][mode]) for mode in modes}, drawn[which]["thumb"])
    if "seen_novel" in splits:
        by_mode = {mode: {**rate(mode, drawn["seen_novel"][mode]), "of_seen": novel_of_seen[mode]} for mode in modes}
        union = sorted({i for rows in drawn["seen_novel"].values() for i in rows})
        out["seen_novel"] = {**summary(by_mode, union), "tolerance_m": tol}
    return out


def sampling_rate(model, cloud: np.ndarray, batch: int = 256, n: int = 20) -> float:
    """Completions per second, batched (``batch`` conditions x ``n`` samples on one cloud)."""
    c = torch.as_tensor(cloud).float()
    thumb = c[torch.arange(batch) % len(c)]
    t = time.perf_counter()
    model.complete(c, thumb, thumb, n, torch.Generator().manual_seed(0))
    return batch * n / (time.perf_counter() - t)


def _split(ds, params: dict, tc: dict, cc: dict, manifests_root=None):
    """The generators' train / seen / unseen split of ``ds`` (``train.cvae`` hold-outs, seeded)."""
    return make_split(ds, ObjectBank(params, manifests_root), int(tc["cloud_points"]),
                      list(cc.get("holdout_objects") or []), float(cc["holdout_fraction"]), int(tc["seed"]))


def stage_modes(modes: tuple) -> tuple:
    """``modes`` (names of :data:`train.cvae.MODES`) in the stage's order; unknown or none is a
    :class:`StageError` naming the valid ones."""
    bad = sorted(set(modes) - set(MODES))
    if bad or not modes:
        raise StageError(f"unknown mode(s) {', '.join(bad) or '(none given)'}; valid: {', '.join(MODES)}")
    return tuple(m for m in MODES if m in modes)


def run_train_cvae(params: dict, dataset_dir: Path, out: Path, params_path=None, manifests_root=None,
                   progress: bool = True, modes: tuple = MODES) -> dict:
    """Train the generators and write checkpoints and ``metrics.json`` into ``out``.

    ``modes``: only these generators are fitted and checked (the others' checkpoints in ``out``,
    if any, are left as they are). Each mode is seeded as in the full run, so a generator fitted
    alone is the one the full run fits (tested); ``metrics.json`` records ``modes``, and merges
    into a record of the other modes already in ``out`` (:mod:`train.generator_metrics`): the
    three fitted one at a time, even side by side, leave the full run's figures. Returns the
    record as written."""
    modes = stage_modes(modes)
    if "both" not in modes and CompletionCheck.from_dict(params["train"].get("completion_check")).cascade:
        raise StageError("the cascade completes with the pair generator: fit it too (--modes ...,both)",
                         path=params_path, field="train.completion_check.cascade")
    tc = train_section(params, params_path)
    cc = tc["cvae"]
    ds = load_dataset(dataset_dir)
    if len(ds) == 0:
        raise StageError("the dataset holds no grasps", path=Path(dataset_dir) / "dataset.json")
    phash = stage_hash(params, "cvae", upstream=ds.params_hash)
    split = _split(ds, params, tc, cc, manifests_root)
    train, seen = split.split == "train", split.split == "seen"
    if not train.any():
        raise StageError("no training grasps left after the hold-out split", path=params_path,
                         field="train.cvae.holdout_objects")
    repeat = focus_repeats(ds.object_id, cc, params_path)

    def generator(mode: str) -> LitCvae:
        model = LitCvae(encoder=tc["encoder"], cvae={k: cc[k] for k in CvaeConfig.__dataclass_fields__ if k in cc},
                        mode=mode, lr=float(cc["lr"]), params_hash=phash)
        start_weights(model, cc, mode, params_path)
        return model

    if cc.get("init_from"):
        for mode in modes:  # a generator that cannot start there is refused before anything is written
            generator(mode)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clouds = torch.as_tensor(split.clouds).float()
    models, metrics = {}, {"params_hash": phash, "dataset_params_hash": ds.params_hash,
                           "grasps": {k: int((split.split == k).sum()) for k in ("train", "seen", "unseen")},
                           "models": {}}
    for mode in modes:
        seed_all(int(tc["seed"]) + MODES.index(mode))
        model = generator(mode)
        model.clouds = clouds
        trainer = make_trainer(f"cvae[{mode}]", int(cc["epochs"]), tc.get("accelerator", "cpu"), progress)
        t0 = time.perf_counter()
        trainer.fit(model, _loader(split, train, int(cc["batch"]), True, int(tc["seed"]), repeat),
                    _loader(split, seen, int(cc["batch"]), False, 0))
        fit_s = time.perf_counter() - t0
        save_checkpoint(trainer, out / f"cvae_{mode}.ckpt")
        model.eval()
        cm = {k: round(float(v), 6) for k, v in trainer.callback_metrics.items()}
        metrics["models"][mode] = {**cm, "fit_s": round(fit_s, 2), "epochs": int(cc["epochs"]),
                                   **({"init_from": str(cc["init_from"])} if cc.get("init_from") else {}),
                                   "completions_per_s": round(sampling_rate(model, split.clouds[0]), 1)}
        models[mode] = model
    t0 = time.perf_counter()
    metrics["completion_feasibility"] = completion_rates(models, ds, split, params, cc, int(tc["seed"]),
                                                         manifests_root, modes=modes)
    metrics["modes"] = list(modes)
    metrics["completion_eval_s"] = round(time.perf_counter() - t0, 2)
    # as applied, defaults too: the generators' hash leaves the sampling-only keys out, so two
    # such files can share a hash and still differ in how their figures were drawn
    metrics["completion_check"] = dataclasses.asdict(CompletionCheck.from_dict(params["train"].get("completion_check")))
    return write_generator_metrics(out, metrics, partial=set(modes) != set(MODES))


def evaluate_generators(params: dict, dataset_dir: Path, cvae_dir: Path, grasps_per_cell: int | None = None,
                        max_grasps: int | None = None, params_path=None, manifests_root=None,
                        other_dataset: bool = False, check_override: dict | None = None,
                        splits: tuple = SPLITS, modes: tuple = MODES) -> dict:
    """Completion feasibility of the saved generators in ``cvae_dir`` on ``dataset_dir``'s hold-out
    split: the split, check and seed of :func:`run_train_cvae`, with ``grasps_per_cell`` and
    ``max_grasps`` (default: ``train.cvae``'s) in place of its evaluation size. The training run's
    evaluation draws few conditions (28 unseen on the paper profile, each scoring about 0 or 1), so
    two generators are better compared on a larger draw than on their own metrics.

    ``other_dataset``: the generators were trained on another dataset (to compare two chains on
    one draw); they are checked against the dataset their ``metrics.json`` names instead of this
    one. Only the unseen-object split is then a clean comparison: held-out grasps of training
    objects are drawn per grasp, so this dataset's may include grasps the other one trained on.

    ``check_override``: keys of ``train.completion_check`` to evaluate with instead (``{"refine":
    true}``: what refinement would give these generators; ``{"cascade": true}``: the
    single-finger generators cascaded into the pair one, :mod:`train.cascade`). The generators
    load with the params' own hash, which covers the check they were trained and evaluated with.

    ``modes``: only these generators are loaded and checked (one refitted generator against the
    others' figures of an earlier run: the draw is the same)."""
    bad = sorted(set(splits) - set(SPLITS))
    if bad or not splits:
        raise StageError(f"unknown split(s) {', '.join(bad) or '(none given)'}; valid: {', '.join(SPLITS)}")
    modes = stage_modes(modes)
    tc = train_section(params, params_path)
    cc = dict(tc["cvae"])
    if grasps_per_cell is not None:
        cc["eval_grasps_per_cell"] = int(grasps_per_cell)
    if max_grasps is not None:
        cc["eval_max_grasps"] = int(max_grasps)
    ds = load_dataset(dataset_dir)
    trained_on = ds.params_hash
    if other_dataset:
        mpath = Path(cvae_dir) / "metrics.json"
        if not mpath.is_file():
            raise StageError("generator metrics missing (they name the dataset the generators were trained on)",
                             path=mpath)
        trained_on = read_json_record(mpath, {"dataset_params_hash": str}, format_version=None)["dataset_params_hash"]
    check = dict(params["train"].get("completion_check") or {})
    if check_override:
        check.update(check_override)
    applied = CompletionCheck.from_dict(check)  # an unknown key fails here, naming the field, before the long run
    load = set(modes) | ({"both"} if applied.cascade else set())  # the cascade completes through the pair one
    # loaded with the params' own hash, before the override
    models = {m: g.eval() for m, g in load_generators(params, Path(cvae_dir), trained_on, tuple(load)).items()}
    split = _split(ds, params, tc, cc, manifests_root)
    if check_override:
        params = {**params, "train": {**params["train"], "completion_check": check}}
    t0 = time.perf_counter()
    rates = completion_rates(models, ds, split, params, cc, int(tc["seed"]), manifests_root, tuple(splits), modes)
    return {"completion_feasibility": rates, "eval_grasps_per_cell": int(cc["eval_grasps_per_cell"]),
            "eval_max_grasps": int(cc.get("eval_max_grasps", 0)), "eval_s": round(time.perf_counter() - t0, 2),
            "cvae_dir": str(cvae_dir), "dataset_params_hash": ds.params_hash,
            "generators_dataset_params_hash": trained_on, "modes": list(modes),
            "completion_check": dataclasses.asdict(applied)}  # as applied, defaults too
