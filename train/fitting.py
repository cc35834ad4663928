"""Lightning trainers the way every model here is fitted: CPU by default, seeded and
deterministic (a CPU rerun gives the same weights and metrics), no loggers, one summary line per
epoch, and checkpoints written atomically."""

from __future__ import annotations

import logging
import os
import warnings
from pathlib import Path

import lightning as L
import torch


class EpochSummary(L.Callback):
    """Prints ``<name> epoch e/E: metric=value ...`` after every epoch (after validation)."""

    def __init__(self, name: str):
        self.name = name

    def on_train_epoch_end(self, trainer, module):
        m = {k: float(v) for k, v in trainer.callback_metrics.items()}
        body = " ".join(f"{k}={v:.4g}" for k, v in sorted(m.items()))
        print(f"{self.name} epoch {trainer.current_epoch + 1}/{trainer.max_epochs}: {body}", flush=True)


def make_trainer(name: str, max_epochs: int, accelerator: str = "cpu", progress: bool = True) -> L.Trainer:
    warnings.filterwarnings("ignore", ".*does not have many workers.*")
    warnings.filterwarnings("ignore", ".*LeafSpec.*")
    # Lightning's info lines (device banner, logger tips, "max_epochs reached") on every fit
    # bury the one summary line per epoch that EpochSummary prints
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    return L.Trainer(max_epochs=max_epochs, accelerator=accelerator, devices=1, deterministic=True, logger=False,
                     enable_checkpointing=False, enable_model_summary=False, num_sanity_val_steps=0,
                     enable_progress_bar=progress, callbacks=[EpochSummary(name)])


def seed_all(seed: int) -> None:
    L.seed_everything(int(seed), workers=True, verbose=False)
    torch.use_deterministic_algorithms(True, warn_only=True)


def save_checkpoint(trainer: L.Trainer, path: str | Path) -> Path:
    """``trainer``'s checkpoint at ``path``, written to a temporary file and renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    trainer.save_checkpoint(tmp)
    os.replace(tmp, path)
    return path
