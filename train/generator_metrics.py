"""One ``metrics.json`` for generators fitted one mode at a time (``pregrasp train cvae --modes``).

Each mode is seeded and checked as in the full run (:func:`train.cvae_stage.run_train_cvae`), so
the figures of ``--modes thumb`` then ``--modes index`` then ``--modes both`` into one folder are
the full run's: this merges each run's record into the one already there, instead of the last run
overwriting the others' figures (which left the labels stage, that reads the folder's
``metrics.json``, with a record naming one generator of three). Runs side by side into one folder
take a lock for the read-merge-write.
"""

from __future__ import annotations

import fcntl
import json
from contextlib import contextmanager
from pathlib import Path

from pregrasp.io.atomic_write import write_json
from train.cvae import MODES

SAME_RUN_KEYS = ("params_hash", "dataset_params_hash", "grasps", "completion_check")
"""A record merges into the one on disk only when these agree (same generators' settings, dataset,
split and completion check); otherwise the new one replaces it, as a full run's would."""


def merge_generator_metrics(old: dict, new: dict) -> dict:
    """``new`` (a run over some modes) with the other modes of ``old`` kept: models, per-mode
    completion figures, and each split's mean recomputed over the modes now present.

    The draw of every split is the same whichever modes a run checks, so the split-level recall
    figure is the same in both; ``completion_eval_s`` adds up the runs' evaluation time."""
    if any(old.get(k) != new.get(k) for k in SAME_RUN_KEYS):
        return new
    out = {**new, "models": {**old.get("models", {}), **new["models"]}}
    present = set(out["models"])
    out["modes"] = [m for m in MODES if m in present]
    cf_old, cf_new = old.get("completion_feasibility", {}), new["completion_feasibility"]
    cf = {}
    for which in sorted(set(cf_old) | set(cf_new)):
        o, n = cf_old.get(which), cf_new.get(which)
        if o is None or n is None:
            cf[which] = n if o is None else o
            continue
        merged = {**o["by_mode"], **n["by_mode"]}
        by_mode = {m: merged[m] for m in MODES if m in merged}
        rates = [b["rate"] for b in by_mode.values() if b["rate"] is not None]
        cf[which] = {**n, "by_mode": by_mode, "mean": round(sum(rates) / len(rates), 4) if rates else None}
    out["completion_feasibility"] = cf
    out["completion_eval_s"] = round(float(old.get("completion_eval_s", 0.0)) + float(new["completion_eval_s"]), 2)
    return out


@contextmanager
def _locked(folder: Path):
    with open(folder / ".metrics.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def write_generator_metrics(folder: Path, metrics: dict, partial: bool) -> dict:
    """Write ``metrics`` as ``folder/metrics.json``; ``partial`` (a run over fewer than all modes):
    merged into the record already there (:func:`merge_generator_metrics`). Returns what was written."""
    folder = Path(folder)
    target = folder / "metrics.json"
    if not partial:  # a full run's record stands alone: nothing to merge, no lock file in the output
        write_json(target, metrics)
        return metrics
    with _locked(folder):
        if target.is_file():
            try:
                old = json.loads(target.read_text())
            except (OSError, ValueError):
                old = {}
            metrics = merge_generator_metrics(old, metrics) if isinstance(old, dict) else metrics
        write_json(target, metrics)
    return metrics
