"""Trained models for inference, checked against the current parameters: the one call the
planner uses. A checkpoint trained with other ``params.yaml`` settings (or on another dataset
configuration) is refused with a one-line error naming the file."""

from __future__ import annotations

import json
from pathlib import Path

from train.checkpoint import load_model
from train.cvae import MODES
from train.train_params import stage_hash


def load_generators(params: dict, cvae_dir: Path, dataset_params_hash: str, modes: tuple = MODES) -> dict:
    """Mode -> LitCvae for ``modes`` (default all three), each checked against
    ``stage_hash(params, 'cvae', upstream=dataset hash)``."""
    want = stage_hash(params, "cvae", upstream=dataset_params_hash)
    return {m: load_model(Path(cvae_dir) / f"cvae_{m}.ckpt", "cvae", expect_hash=want) for m in MODES if m in modes}


def load_score(params: dict, score_dir: Path, labels_dir, variant: str):
    """The LitScore of ``variant``, checked against the current params and the labels it was fitted
    on: ``labels_dir`` is one label folder or the list of them (a mining round's included)."""
    from train.score_stage import label_sets_hash

    want = stage_hash(params, "score", "pretrain", upstream=label_sets_hash(labels_dir))
    return load_model(Path(score_dir) / f"score_{variant}.ckpt", "score", expect_hash=want)


def score_label_dirs(train_dir: Path) -> list[Path]:
    """The label folders under ``train_dir`` the score function in ``train_dir/score`` was fitted
    on, as its metrics record them (``label_sets``, folder names); ``[train_dir/labels]`` for
    score functions trained before that was recorded."""
    m = Path(train_dir) / "score" / "metrics.json"
    names = (json.loads(m.read_text()).get("label_sets") if m.is_file() else None) or ["labels"]
    return [Path(train_dir) / n for n in names]
