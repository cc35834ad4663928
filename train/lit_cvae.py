"""Lightning wrapper of one :class:`~train.cvae.GraspCVAE` (one mode)."""

from __future__ import annotations

import lightning as L
import torch

from train.condition_jitter import jitter_given
from train.contact_frame import contact_frames, depth_grid, principal_axis
from train.cvae import CvaeConfig, GraspCVAE, condition, given_fingers, predicted_fingers
from train.hand_fk import HandFK, hand_rows_from, rows_from_frame, wrist_points, wrist_pose
from train.pointnet2 import EncoderConfig
from train.principal_frame import from_frame, principal_frame, to_frame
from train.rotations import random_rotation
from train.stretch import random_stretch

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
        fk = None
        if cfg.hand_decoder:
            from pregrasp.hand.hand_model import load_hand

            hand = load_hand()
            fk = HandFK(hand.kinematics, hand.meta.lower_np, hand.meta.upper_np)
        self.net = GraspCVAE(EncoderConfig.from_dict(encoder), cfg, n_out=len(self.fingers), fingers=self.fingers,
                             fk=fk)
        self.clouds = None

    @property
    def clouds(self) -> torch.Tensor | None:
        """(U, N, 3) the training clouds that batches index, object frame."""
        return self._clouds

    @clouds.setter
    def clouds(self, clouds: torch.Tensor | None) -> None:
        self._clouds = clouds
        self._frames = principal_frame(clouds[..., :3]) if clouds is not None and self.net.cfg.principal_frame else None

    def _into_frames(self, x: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """Points x (B, ..., 3) of the clouds ``rows`` (B,) in those clouds' principal frames (as they
        are without ``principal_frame``)."""
        return x if self._frames is None else to_frame(x, self._frames[0][rows], self._frames[1][rows])

    def _step(self, batch, stage: str, rot: torch.Tensor | None = None):
        """Loss of one batch (cloud index (B,), tips (B, 5, 3)[, the certified hands (B, J + 12),
        :func:`train.hand_fk.hand_rows`]); ``rot`` (3, 3) maps its clouds, fingertips and wrists
        first (a rotation, a stretch, or both)."""
        idx, tips = batch[:2]
        if len(batch) > 2 and self.net.fk is not None:  # the certified wrist, as points, through every change of frame
            tips = torch.cat([tips, wrist_points(batch[2].to(tips.dtype))], 1)
        turn = (lambda x: x) if rot is None else (lambda x: x @ rot.to(x.dtype).T)
        tips = turn(self._into_frames(tips, idx))
        cond = condition(tips[:, 0], tips[:, 1], self.mode)
        if self.net.cfg.contact_frame:  # the object's encoding, the grasp in its contact frame
            u, inv = torch.unique(idx, return_inverse=True)
            clouds = turn(self._into_frames(self.clouds[u], u))
            feat, tips, _ = self._contact_features(self.net.encode_clouds(clouds)[inv], clouds[inv],
                                                   self._frame_axis(clouds)[inv], cond, tips)
            cond = condition(tips[:, 0], tips[:, 1], self.mode)
        elif self.net.crops:
            feat = self.net.encode_crops(turn(self._into_frames(self.clouds[idx], idx)), cond)
        else:
            u, inv = torch.unique(idx, return_inverse=True)
            feat = self.net.encode_clouds(turn(self._into_frames(self.clouds[u], u)))[inv]
        target = tips[:, list(self.fingers)].reshape(len(tips), -1)
        recon, mu, logvar, hand = self.net(feat, cond, target)
        loss, parts = self.net.loss(recon, target, mu, logvar)
        if self.net.cfg.spacing_weight > 0:
            short = self.net.spacing_loss(recon, cond) + self.net.spacing_loss(self.net.prior_decode(feat, cond), cond)
            loss = loss + self.net.cfg.spacing_weight * short
            self.log(f"{stage}_spacing", short.detach(), on_epoch=True, on_step=False, batch_size=len(tips))
        if hand is not None:
            if len(batch) < 3:
                raise ValueError("a hand decoder trains on batches with the dataset's finger joints")
            extra, hparts = self.net.hand_loss(hand, cond, batch[2][:, :hand.joints.shape[-1]].to(recon.dtype),
                                               *wrist_pose(tips[:, 5:]))
            loss = loss + extra
            self.log(f"{stage}_given_rmse_mm", 1e3 * torch.sqrt(hparts["given_mse"] / 3), on_epoch=True,
                     on_step=False, batch_size=len(tips))
            self.log(f"{stage}_wrist_rmse_mm", 1e3 * torch.sqrt(hparts["wrist_mse"] / 3), on_epoch=True,
                     on_step=False, batch_size=len(tips))
            self.log(f"{stage}_joint_rmse_rad", torch.sqrt(hparts["joint_mse"] / hand.joints.shape[-1]),
                     on_epoch=True, on_step=False, batch_size=len(tips))
        self.log(f"{stage}_loss", loss, prog_bar=True, on_epoch=True, on_step=False, batch_size=len(tips))
        self.log(f"{stage}_tip_rmse_mm", 1e3 * torch.sqrt(parts["tip_mse"] / 3), on_epoch=True, on_step=False,
                 batch_size=len(tips))
        self.log(f"{stage}_kl", parts["kl"], on_epoch=True, on_step=False, batch_size=len(tips))
        return loss

    def training_step(self, batch, _):
        cfg = self.net.cfg  # one rotation and one stretch per batch, from the stage-seeded global RNG
        if cfg.condition_jitter_m > 0:
            moved = jitter_given(self.clouds[batch[0]], batch[1], given_fingers(self.mode), cfg.condition_jitter_m)
            batch = (batch[0], moved, *batch[2:])
        if cfg.rotation_augment == "none" and cfg.stretch_augment == 0:
            return self._step(batch, "train")
        turn = torch.eye(3) if cfg.rotation_augment == "none" else random_rotation(cfg.rotation_augment)
        if cfg.stretch_augment > 0:
            turn = random_stretch(cfg.stretch_augment) @ turn
        return self._step(batch, "train", turn)

    def validation_step(self, batch, _):
        self._step(batch, "val")

    def configure_optimizers(self):
        wd = self.net.cfg.weight_decay
        opt = (torch.optim.AdamW(self.parameters(), lr=self.hparams.lr, weight_decay=wd) if wd > 0
               else torch.optim.Adam(self.parameters(), lr=self.hparams.lr))
        if self.net.cfg.lr_schedule != "cosine":
            return opt
        epochs = max(1, int(self.trainer.max_epochs)) if self._trainer is not None else 1
        return {"optimizer": opt, "lr_scheduler": torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs)}

    @torch.no_grad()
    def complete(self, cloud: torch.Tensor, thumb: torch.Tensor, index: torch.Tensor, n: int,
                 generator: torch.Generator | None = None, latent_scale: float = 1.0, with_hand: bool = False):
        """``n`` five-finger completions (B, n, 5, 3) for B conditions on one cloud (N, 3): the
        given thumb/index (B, 3) each and the sampled fingers (:attr:`fingers`); an absent finger
        that is not predicted is returned as the invalid token. Object frame, metres.
        ``latent_scale``: the spread of the latent samples (:meth:`train.cvae.GraspCVAE.sample`).
        ``with_hand``: also the decoded hands (B, n, J + 12) in the object frame
        (:func:`train.hand_fk.hand_rows` layout), None without ``hand_decoder``."""
        cond = condition(thumb.float(), index.float(), self.mode)
        if len(cond) == 0:
            out = torch.zeros(0, n, 5, 3)
            hands = None if self.net.fk is None else torch.zeros(0, n, self.net.fk.n_joints + 12)
            return (out, hands) if with_hand else out
        cloud = cloud.float()
        if self.net.cfg.principal_frame:  # complete in the cloud's principal frame, answer in the object's
            c, r = principal_frame(cloud[None, :, :3])
            local, hands = self._complete(to_frame(cloud[None], c, r)[0], to_frame(thumb.float()[None], c, r)[0],
                                          to_frame(index.float()[None], c, r)[0], n, generator, latent_scale)
            out = self._complete_output(cond, n)
            out[:, :, list(self.fingers)] = from_frame(local[:, :, list(self.fingers)], c.expand(len(cond), 3),
                                                       r.expand(len(cond), 3, 3))
            if hands is not None:
                hands = rows_from_frame(hands, c.expand(len(cond), 3), r.expand(len(cond), 3, 3))
        else:
            out, hands = self._complete(cloud, thumb.float(), index.float(), n, generator, latent_scale)
        return (out, hands) if with_hand else out

    def _complete_output(self, cond: torch.Tensor, n: int) -> torch.Tensor:
        """(B, n, 5, 3): the conditions' given fingers (or tokens), zeros for the predicted ones."""
        return torch.cat([cond.reshape(-1, 1, 2, 3).expand(-1, n, -1, -1),
                          torch.zeros(len(cond), n, 3, 3, dtype=cond.dtype)], dim=2).clone()

    def _frame_axis(self, clouds: torch.Tensor) -> torch.Tensor:
        """(U, 3) the direction a one-finger contact frame takes its x from, per cloud (U, N, 3):
        the cloud's principal axis, or the object frame's z (``train.cvae.frame_axis``)."""
        if self.net.cfg.frame_axis == "z":
            return torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand(len(clouds), 3)
        return principal_axis(clouds)

    def _contact_features(self, feat: torch.Tensor, clouds: torch.Tensor, axis: torch.Tensor, cond: torch.Tensor,
                          x: torch.Tensor):
        """(features (B, F + GRID_FEATURES x scales + 3), points x (B, ..., 3) in the contact frames, the
        frames (origin, R)) for object encodings (B, F + 3) of clouds (B, N, 3) with their
        principal axes (B, 3) and conditions (B, 6): the encoding, the depth map from the contact
        (:func:`train.contact_frame.contact_frames` at the given fingers), and a zero centre
        (positions are relative to the contact)."""
        c = cond.reshape(-1, 2, 3)
        o, r = contact_frames(clouds, c[:, 1] if self.mode == "index" else c[:, 0],
                              c[:, 1] if self.mode == "both" else None, axis)
        local = to_frame(clouds, o, r)
        grid = torch.cat([depth_grid(local, float(m)) for m in self.net.cfg.grid_cell_m], -1)
        code = feat[:, :-3] if self.net.cfg.object_code else torch.zeros_like(feat[:, :-3])
        return torch.cat([code, grid, torch.zeros_like(feat[:, -3:])], -1), to_frame(x, o, r), (o, r)

    def _complete_in_contact_frames(self, cloud, thumb, index, n, generator, latent_scale):
        """:meth:`_complete` with ``contact_frame``: each condition completed in its own frame."""
        cond = condition(thumb, index, self.mode)
        out = self._complete_output(cond, n)
        if len(cond) == 0:
            return out, None
        enc = self.net.encode_clouds(cloud[None])
        clouds = cloud[None].expand(len(cond), -1, -1)
        feat, given_f, (o, r) = self._contact_features(enc.expand(len(cond), -1), clouds,
                                                       self._frame_axis(cloud[None]).expand(len(cond), -1), cond,
                                                       torch.stack([thumb, index], 1))
        y, hand = self.net.sample(feat, condition(given_f[:, 0], given_f[:, 1], self.mode), n, generator,
                                  latent_scale, with_hand=True)
        out[:, :, list(self.fingers)] = from_frame(y, o, r)
        return out, None if hand is None else hand_rows_from(hand, o, r)

    def _complete(self, cloud, thumb, index, n, generator, latent_scale=1.0):
        """(completions (B, n, 5, 3), decoded hands (B, n, J + 12) or None), both in the frame of
        ``cloud``."""
        if self.net.cfg.contact_frame:
            return self._complete_in_contact_frames(cloud, thumb, index, n, generator, latent_scale)
        cond = condition(thumb, index, self.mode)
        if self.net.crops:  # one crop per condition, in chunks that bound the grouped tensors
            feat = torch.cat([self.net.encode_crops(cloud[None].expand(len(c), -1, -1), c)
                              for c in cond.split(CROP_CHUNK)])
        else:
            feat = self.net.encode_clouds(cloud[None]).expand(len(thumb), -1)
        out = self._complete_output(cond, n)
        out[:, :, list(self.fingers)], hand = self.net.sample(feat, cond, n, generator, latent_scale, with_hand=True)
        return out, None if hand is None else hand_rows_from(hand)

    @property
    def decodes_hands(self) -> bool:
        """Whether completions come with decoded hands (``train.cvae.hand_decoder``)."""
        return self.net.fk is not None

    @property
    def contacts(self) -> "torch.Tensor":
        """(5,) bool: the fingers in contact in this generator's completions."""
        m = torch.zeros(5, dtype=torch.bool)
        m[list(self.fingers)] = True
        m[[f for f, given in ((0, self.mode != "index"), (1, self.mode != "thumb")) if given]] = True
        return m
