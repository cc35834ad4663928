"""Trained models for inference, checked against the current parameters: the one call the
planner uses. A checkpoint trained with other ``params.yaml`` settings (or on another dataset
configuration) is refused with a one-line error naming the file."""

from __future__ import annotations

from pathlib import Path

from datagen.shard_io import read_json_record
from train.checkpoint import load_model
from train.cvae import MODES
from train.train_params import stage_hash


def load_generators(params: dict, cvae_dir: Path, dataset_params_hash: str) -> dict:
    """Mode -> LitCvae, each checked against ``stage_hash(params, 'cvae', upstream=dataset hash)``."""
    want = stage_hash(params, "cvae", upstream=dataset_params_hash)
    return {m: load_model(Path(cvae_dir) / f"cvae_{m}.ckpt", "cvae", expect_hash=want) for m in MODES}


def load_score(params: dict, score_dir: Path, labels_dir: Path, variant: str):
    """The LitScore of ``variant``, checked against the current params and the labels it was fitted on."""
    labels = read_json_record(Path(labels_dir) / "labels.json", {"params_hash": str}, format_version=None)
    want = stage_hash(params, "score", "pretrain", upstream=labels["params_hash"])
    return load_model(Path(score_dir) / f"score_{variant}.ckpt", "score", expect_hash=want)
