"""Lightning wrapper of the score function (one variant)."""

from __future__ import annotations

import lightning as L
import torch

from train.pointnet2 import EncoderConfig
from train.score_net import VARIANTS, LocalConfig, ScoreNet


class LitScore(L.LightningModule):
    """Batches are (cloud index (B,), condition (B, 6), label (B,)); ``clouds`` (U, N, 4) is set
    before fitting. Loss: binary cross-entropy on the logit against the soft label (feasible / P).
    The public implementation uses MSE on the sigmoid output; with most labels near 0 that
    saturates the sigmoid early and every variant collapses to a constant (seen here: the same
    MSE for all four). Cross-entropy keeps a gradient there; MSE stays the reported metric.
    A frozen encoder (pretrained variants) runs without gradients."""

    def __init__(self, encoder: dict, hidden: list, variant: str, lr: float, params_hash: str, kind: str = "score",
                 local: dict | None = None):
        super().__init__()
        self.save_hyperparameters()
        self.net = ScoreNet(EncoderConfig.from_dict(encoder), variant, tuple(hidden), LocalConfig.from_dict(local))
        self.frozen = VARIANTS[variant][1]
        self.clouds: torch.Tensor | None = None
        self._features: torch.Tensor | None = None  # frozen encoder: every cloud encoded once

    def freeze_encoder(self, state: dict) -> None:
        self.net.encoder.load_state_dict(state)
        for p in self.net.encoder.parameters():
            p.requires_grad_(False)

    def _logit(self, idx, cond):
        if self.frozen:  # the clouds are fixed during fitting, so are their encodings
            if self._features is None:
                with torch.no_grad():
                    self._features = torch.cat([self.net.features(c) for c in self.clouds.split(64)])
            return self.net.logit(self._features[idx], cond)
        u, inv = torch.unique(idx, return_inverse=True)
        return self.net.logit(self.net.features(self.clouds[u])[inv], cond)

    def training_step(self, batch, _):
        idx, cond, y = batch
        z = self._logit(idx, cond)
        loss = torch.nn.functional.binary_cross_entropy_with_logits(z, y)
        self.log("train_bce", loss, on_epoch=True, on_step=False, prog_bar=True, batch_size=len(y))
        self.log("train_mse", ((torch.sigmoid(z) - y) ** 2).mean(), on_epoch=True, on_step=False, batch_size=len(y))
        return loss

    def validation_step(self, batch, _):
        idx, cond, y = batch
        self.log("val_mse", ((torch.sigmoid(self._logit(idx, cond)) - y) ** 2).mean(), on_epoch=True,
                 batch_size=len(y))

    def configure_optimizers(self):
        return torch.optim.Adam([p for p in self.parameters() if p.requires_grad], lr=self.hparams.lr)

    @torch.no_grad()
    def predict(self, clouds: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """Scores (B,) for clouds (B, N, 4) and conditions (B, 6) (object frame, tokens for absent fingers)."""
        return self.net(clouds.float(), cond.float())
