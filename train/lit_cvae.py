"""Lightning wrapper of one :class:`~train.cvae.GraspCVAE` (one mode)."""

from __future__ import annotations

import lightning as L
import torch

from train.cvae import CvaeConfig, GraspCVAE, condition, predicted_fingers
from train.pointnet2 import EncoderConfig

CROP_CHUNK = 256
"""Conditions encoded at once with crops (about 50 MB of grouped points per chunk)."""


class LitCvae(L.LightningModule):
    """Batches are (cloud index (B,), tips (B, 5, 3)); ``clouds`` (U, N, 3) is set before fitting
    and each distinct cloud of a batch is encoded once."""

    def __init__(self, encoder: dict, cvae: dict, mode: str, lr: float, params_hash: str, kind: str = "cvae"):
        super().__init__()
        self.save_hyperparameters()
        self.mode = mode
        cfg = CvaeConfig.from_dict(cvae)
        self.fingers = predicted_fingers(mode, cfg.predict_absent)
        self.net = GraspCVAE(EncoderConfig.from_dict(encoder), cfg, n_out=len(self.fingers))
        self.clouds: torch.Tensor | None = None

    def _step(self, batch, stage: str):
        idx, tips = batch
        cond = condition(tips[:, 0], tips[:, 1], self.mode)
        if self.net.crops:
            feat = self.net.encode_crops(self.clouds[idx], cond)
        else:
            u, inv = torch.unique(idx, return_inverse=True)
            feat = self.net.encode_clouds(self.clouds[u])[inv]
        target = tips[:, list(self.fingers)].reshape(len(tips), -1)
        recon, mu, logvar = self.net(feat, cond, target)
        loss, parts = self.net.loss(recon, target, mu, logvar)
        self.log(f"{stage}_loss", loss, prog_bar=True, on_epoch=True, on_step=False, batch_size=len(tips))
        self.log(f"{stage}_tip_rmse_mm", 1e3 * torch.sqrt(parts["tip_mse"] / 3), on_epoch=True, on_step=False,
                 batch_size=len(tips))
        self.log(f"{stage}_kl", parts["kl"], on_epoch=True, on_step=False, batch_size=len(tips))
        return loss

    def training_step(self, batch, _):
        return self._step(batch, "train")

    def validation_step(self, batch, _):
        self._step(batch, "val")

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)

    @torch.no_grad()
    def complete(self, cloud: torch.Tensor, thumb: torch.Tensor, index: torch.Tensor, n: int,
                 generator: torch.Generator | None = None) -> torch.Tensor:
        """``n`` five-finger completions (B, n, 5, 3) for B conditions on one cloud (N, 3): the
        given thumb/index (B, 3) each and the sampled fingers (:attr:`fingers`); an absent finger
        that is not predicted is returned as the invalid token. Object frame, metres."""
        cond = condition(thumb.float(), index.float(), self.mode)
        if len(cond) == 0:
            return torch.zeros(0, n, 5, 3)
        if self.net.crops:  # one crop per condition, in chunks that bound the grouped tensors
            feat = torch.cat([self.net.encode_crops(cloud[None].float().expand(len(c), -1, -1), c)
                              for c in cond.split(CROP_CHUNK)])
        else:
            feat = self.net.encode_clouds(cloud[None].float()).expand(len(thumb), -1)
        out = torch.cat([cond.reshape(-1, 1, 2, 3).expand(-1, n, -1, -1),
                         torch.zeros(len(thumb), n, 3, 3, dtype=cond.dtype)], dim=2).clone()
        out[:, :, list(self.fingers)] = self.net.sample(feat, cond, n, generator)
        return out

    @property
    def contacts(self) -> "torch.Tensor":
        """(5,) bool: the fingers in contact in this generator's completions."""
        m = torch.zeros(5, dtype=torch.bool)
        m[list(self.fingers)] = True
        m[[f for f, given in ((0, self.mode != "index"), (1, self.mode != "thumb")) if given]] = True
        return m
