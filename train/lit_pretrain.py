"""Lightning wrapper of the encoder pretraining task (see :mod:`train.pretrain_stage`)."""

from __future__ import annotations

import lightning as L
import torch

from train.cvae import POSITION_SCALE_M
from train.pointnet2 import EncoderConfig, mlp
from train.score_net import make_encoder


class LitPretrain(L.LightningModule):
    """Encoder + query head: (cloud (N, 4), query point (3), query normal (3)) -> clearance in [0, 1].

    Batches are (cloud index (B,), queries (B, Q, 6), targets (B, Q)); ``clouds`` (U, N, 4) is set
    before fitting."""

    def __init__(self, encoder: dict, layout: str, lr: float, params_hash: str, kind: str = "pretrain"):
        super().__init__()
        self.save_hyperparameters()
        cfg = EncoderConfig.from_dict(encoder)
        self.encoder = make_encoder(cfg, layout)
        self.head = mlp([cfg.out_dim + 6, 128, 128, 1], last_relu=False)
        self.clouds: torch.Tensor | None = None

    def clearance_logits(self, feat: torch.Tensor, queries: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
        """Logits (B, Q) of the clearances for encodings (B, F) and queries (B, Q, 6) (point,
        normal; object frame), the points taken relative to ``centre`` (B, 3) as the encoder's
        frame is."""
        q = torch.cat([(queries[..., :3] - centre[:, None]) / POSITION_SCALE_M, queries[..., 3:]], -1)
        f = feat[:, None].expand(-1, q.shape[1], -1)
        return self.head(torch.cat([f, q], -1))[..., 0]

    def predict_clearance(self, feat: torch.Tensor, queries: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
        """Clearances (B, Q) in [0, 1] (see :meth:`clearance_logits`)."""
        return torch.sigmoid(self.clearance_logits(feat, queries, centre))

    def _losses(self, batch) -> tuple[torch.Tensor, torch.Tensor]:
        """(cross-entropy against the soft targets, the trained-on loss; MSE, the reported figure).

        Not the MSE of the sigmoid: most queries face open space, where the clearance is capped
        (target 1), and the MSE's gradient vanishes once the sigmoid saturates there (measured on
        the smoke profile: logits near 20 for every query, the loss frozen from the 7th epoch and
        the held-out MSE 0.076 against 0.067 for the mean). The cross-entropy's gradient, sigmoid
        minus target, does not vanish while any target is below 1."""
        idx, queries, y = batch
        u, inv = torch.unique(idx, return_inverse=True)
        clouds = self.clouds[u]
        centre = self.encoder.centre(clouds)
        feat = self.encoder(clouds)[inv]
        z = self.clearance_logits(feat, queries, centre[inv])
        return (torch.nn.functional.binary_cross_entropy_with_logits(z, y),
                ((torch.sigmoid(z) - y) ** 2).mean())

    def training_step(self, batch, _):
        bce, mse = self._losses(batch)
        self.log("train_mse", mse, on_epoch=True, on_step=False, prog_bar=True, batch_size=len(batch[0]))
        return bce

    def validation_step(self, batch, _):
        self.log("val_mse", self._losses(batch)[1], on_epoch=True, batch_size=len(batch[0]))

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)
