"""The grasp generator g_phi: a conditional VAE per condition (paper Section 4.3, Figure 4).

Condition: the object cloud (object frame, xyz only) and the given fingertip(s) as a (6,) vector
thumb xyz, index xyz, metres, object frame; an absent finger is the invalid token
[100, 100, 100] (paper 4.2). Target: the fingertips the condition does not give, in finger order
(:func:`predicted_fingers`): the middle, ring and little fingertips, and with
``predict_absent`` also the absent one of thumb and index.

Why ``predict_absent`` (on in ``params.yaml``): the paper's generator maps (p1, p2, O) to all five
fingertips (Section 4, g_phi). Predicting only middle, ring and little leaves an index-only
completion without a thumb; four fingers side by side are almost never in wrench closure, and the
index-only generator was measured at 0.0 feasible completions on held-out grasps. With the absent
finger predicted as well, every completion is a five-finger grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from pregrasp.config_dict import config_from_dict
from pregrasp.errors import ManifestError
from train.contact_frame import GRID_FEATURES
from train.hand_fk import HandFK, HandPose, rotation_6d
from train.point_ops import ball_query, gather
from train.pointnet2 import EncoderConfig, PointNet2Encoder, mlp
from train.rotations import ROTATION_KINDS

MODES = ("thumb", "index", "both")
"""The three generators: conditioned on the thumb only, the index finger only, or both."""


def given_fingers(mode: str) -> tuple[int, ...]:
    """Finger indices (thumb 0, index 1) a generator of ``mode`` is given."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
    return {"thumb": (0,), "index": (1,), "both": (0, 1)}[mode]


def predicted_fingers(mode: str, predict_absent: bool) -> tuple[int, ...]:
    """Finger indices (0 thumb .. 4 little) a generator of ``mode`` predicts, in order."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
    absent = {"thumb": (1,), "index": (0,), "both": ()}[mode] if predict_absent else ()
    return (*absent, 2, 3, 4)
LR_SCHEDULES = ("constant", "cosine")
INVALID_TOKEN = 100.0
POSITION_SCALE_M = 0.1
"""Positions enter and leave the networks in units of 10 cm (unit-scale inputs train well)."""


def given(cond: torch.Tensor) -> torch.Tensor:
    """(B, 2, 1) bool for conditions (B, 6): which of thumb and index are given (not the token)."""
    return (cond.reshape(-1, 2, 3).abs() < INVALID_TOKEN / 2).all(-1, keepdim=True)


def encode_condition(cond: torch.Tensor) -> torch.Tensor:
    """Network input (B, 8) for a condition (B, 6): per finger its position / POSITION_SCALE_M, or
    zeros when it is the invalid token, and a presence flag. The token stays the interface (as in
    the paper); a raw 100 inside an MLP would swamp every other input."""
    c = cond.reshape(-1, 2, 3)
    present = given(cond)
    pos = torch.where(present, c / POSITION_SCALE_M, torch.zeros_like(c))
    return torch.cat([pos.reshape(-1, 6), present.reshape(-1, 2).to(cond.dtype)], -1)


def centre_condition(cond: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
    """Conditions (B, 6) with the given fingers expressed relative to ``centre`` (B, 3) (the frame
    of a centred encoder); invalid tokens stay tokens."""
    c = cond.reshape(-1, 2, 3)
    return torch.where(given(cond), c - centre[:, None], c).reshape(-1, 6)


def condition(thumb: torch.Tensor, index: torch.Tensor, mode: str) -> torch.Tensor:
    """(B, 6) condition vector for fingertips (B, 3) each; the absent finger becomes the token."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
    tok = torch.full_like(thumb, INVALID_TOKEN)
    return torch.cat([thumb if mode != "index" else tok, index if mode != "thumb" else tok], -1)


def anchor(cond: torch.Tensor) -> torch.Tensor:
    """(B, 3) mean of the given fingers of conditions (B, 6), metres, object frame (the absent
    finger's token left out); what :attr:`CvaeConfig.relative` predicts offsets from."""
    present = given(cond).to(cond.dtype)
    return (cond.reshape(-1, 2, 3) * present).sum(1) / present.sum(1).clamp(min=1.0)


@dataclass(frozen=True)
class CvaeConfig:
    """``params.yaml: train.cvae`` (model part)."""

    latent: int = 3
    hidden: tuple[int, ...] = (256, 256)
    kl_weight: float = 0.01
    tip_weight: float = 10.0
    predict_absent: bool = False
    """Also predict the absent one of thumb and index (see the module docstring)."""
    relative: bool = False
    """Predict the fingertips as offsets from the given fingers (their mean), not as object-frame
    positions: the hand's shape around a contact is much the same from one object to the next,
    where it sits in the object frame is not (see :func:`anchor`)."""

    crop_radius_m: float = 0.0
    """> 0: the encoder sees only the cloud within this radius of the given fingers (their mean),
    one crop per condition, instead of the whole object (see :meth:`GraspCVAE.encode_crops`)."""
    crop_points: int = 128
    """Points per crop (the nearest inside the radius; missing ones repeat the nearest)."""
    principal_frame: bool = False
    """Express every cloud and its fingertips in the cloud's principal frame before encoding, and
    the completions back in the object frame (see :mod:`train.principal_frame`). Measured on the
    paper profile (20 epochs): completion feasibility 0.77 on seen and 0.04 on unseen objects,
    against 0.72 and 0.15 without, and no better on the scene objects; off."""
    rotation_augment: str = "none"
    """Training batches turned by one random rotation each, cloud and fingertips together:
    ``none``, ``z`` or ``so3`` (see :mod:`train.rotations`). Measured with ``so3`` (paper profile,
    30 epochs): 0.12 seen, 0.10 unseen; the one-finger generators stop fitting (28 mm fingertip
    error against 11 mm) and use their latent, and prior samples miss; off."""

    stretch_augment: float = 0.0
    """> 0: each training batch's clouds and fingertips stretched together per axis by factors
    exp(u), u uniform in [-this, this] (see :mod:`train.stretch`), after any rotation. Measured on
    the paper profile (thumb alone, 0.15, 20 epochs): 0.346 seen and 0.133 unseen against 0.523
    and 0.165 without (held-out tip error 16.5 mm against 13.6); off."""
    weight_decay: float = 0.0
    """> 0: decoupled weight decay (AdamW) of every weight, per step times the learning rate.
    Measured on the paper profile (thumb alone, 0.05, 20 epochs): 0.539 seen and 0.141 unseen
    against 0.523 and 0.165 without, the fit unchanged (13.4 mm); off."""
    condition_jitter_m: float = 0.0
    """> 0: each training grasp's given finger(s) moved along the surface by Gaussian noise of this
    many metres per axis (:mod:`train.condition_jitter`), the fingers to predict left in place.
    Measured on the paper profile (thumb alone, 20 epochs): 0.426 seen and 0.155 unseen at 5 mm,
    0.409 and 0.098 at 10 mm, against 0.523 and 0.165 without; off."""

    contact_frame: bool = False
    """Condition on, and predict in, the frame at the given finger's contact, with a depth map of
    the object seen from there (see :mod:`train.contact_frame`)."""
    frame_axis: str = "principal"
    """With ``contact_frame`` and one finger given: the frame's x is the cloud's principal axis
    (``principal``) or the object frame's z (``z``, up in the upright contexts) on the tangent
    plane. A near-round cloud (the spheres, a cube, at their isotropic scales) has no steady
    principal axis, so the same grasp takes a different frame from one cloud of it to the next.
    Measured on the paper profile (20 epochs): thumb alone 0.591 seen and 0.328 unseen with ``z``
    against 0.523 and 0.165, index alone 0.644 and 0.450 against 0.610 and 0.303; params.yaml
    sets ``z`` (this default keeps checkpoints made before the option as they were made)."""
    object_code: bool = True
    """With ``contact_frame``: also feed the object's PointNet++ encoding (else only the depth map
    from the contact, :func:`train.contact_frame.depth_grid`)."""
    grid_cell_m: tuple[float, ...] = (0.025,)
    """With ``contact_frame``: the depth maps' cell sizes (m), one 7 x 7 map per size, all
    centred on the contact (a larger cell sees more of the object around the hand)."""

    hand_decoder: bool = False
    """Decode a hand (wrist pose and finger joints within their limits) and give its fingertips
    by forward kinematics (:mod:`train.hand_fk`), instead of free fingertip positions: every
    completion is then a shape the hand can take. Trained on the fingertips (the given ones too:
    the decoded hand must touch them) and on the certified hand's wrist pose and joints
    (:meth:`GraspCVAE.hand_loss`). Measured on the paper profile: worse (README, Models)."""
    joint_weight: float = 0.01
    """With ``hand_decoder``: weight of the squared finger-joint error (square radians, summed over
    the joints) against the dataset's certified hand, beside ``tip_weight`` x the fingertips'."""
    lr_schedule: str = "constant"
    """``constant`` or ``cosine`` (the learning rate annealed to 0 over the epochs). Measured with
    the hand decoder at a constant rate: the held-out fingertip error jumps by up to 1.8x from one
    epoch to the next (thumb alone: 14.3 mm at epoch 19 of 20, 26.0 mm at 20), and the checkpoint
    is the last epoch's; annealing ends the fit at the bottom of the last descent instead."""
    spacing_weight: float = 0.0
    """> 0: also penalize contacting fingertips closer than ``spacing_margin_m`` (given and
    predicted ones, each pair's squared shortfall in square metres times this weight), on the
    posterior's reconstruction and on one decode of a prior sample per grasp, which is what
    sampling returns (:meth:`GraspCVAE.spacing_loss`). The completion check rejects a grasp with
    two contacts nearer than ``datagen.cell.MIN_CONTACT_SPACING_M`` (12 mm); a decoder unsure
    where the fingers go puts them near their mean, and so nearer one another than any dataset
    grasp does. Measured on the paper profile (thumb alone, weight 20, 20 epochs): 0.506 seen,
    0.058 unseen against 0.523 and 0.165 without; the spacing failures fall little (unseen 0.23
    against 0.27-0.31) and tip error rises (0.45 against 0.31): fingers pushed apart land where
    the hand cannot put them. Off."""
    spacing_margin_m: float = 0.015

    @classmethod
    def from_dict(cls, d: dict | None) -> "CvaeConfig":
        cfg = config_from_dict(cls, d, "train.cvae", strict=False)
        if cfg.lr_schedule not in LR_SCHEDULES:
            raise ManifestError(f"expected one of {', '.join(LR_SCHEDULES)}, got {cfg.lr_schedule!r}",
                                field="train.cvae.lr_schedule")
        if cfg.rotation_augment not in ROTATION_KINDS:
            raise ManifestError(f"expected one of {', '.join(ROTATION_KINDS)}, got {cfg.rotation_augment!r}",
                                field="train.cvae.rotation_augment")
        if cfg.frame_axis not in ("principal", "z"):
            raise ManifestError(f"expected principal or z, got {cfg.frame_axis!r}", field="train.cvae.frame_axis")
        for bad in ("stretch_augment", "weight_decay", "condition_jitter_m"):
            if getattr(cfg, bad) < 0:
                raise ManifestError(f"must be >= 0, got {getattr(cfg, bad)}", field=f"train.cvae.{bad}")
        return cfg


class GraspCVAE(nn.Module):
    """q(z | O, c, y) and p(y | O, c, z) with a shared PointNet++ cloud encoder."""

    def __init__(self, enc: EncoderConfig, cfg: CvaeConfig, n_out: int = 3, fingers: tuple[int, ...] | None = None,
                 fk: "HandFK | None" = None):
        """``n_out`` predicted fingertips (3, or 4 when the absent finger is predicted too);
        with ``hand_decoder``, ``fingers`` (their indices, thumb 0 .. little 4) and ``fk`` (the
        hand's :class:`~train.hand_fk.HandFK`) are required."""
        super().__init__()
        self.cfg = cfg
        self.n_out = int(n_out)
        self.encoder = PointNet2Encoder(enc, in_feat=0, use_xyz=True)
        f = enc.out_dim + (GRID_FEATURES * len(cfg.grid_cell_m) if cfg.contact_frame else 0)
        d = 3 * self.n_out
        self.posterior = mlp([f + 8 + d, *cfg.hidden, 2 * cfg.latent], last_relu=False)
        self.fk = None
        if cfg.hand_decoder:
            if fk is None or fingers is None or len(fingers) != self.n_out:
                raise ValueError("a hand decoder needs the hand's kinematics and the predicted fingers")
            self.fk, self.fingers = fk, tuple(fingers)
            d = 9 + fk.n_joints  # wrist position, wrist rotation (6D), finger joints
        self.decoder = mlp([f + 8 + cfg.latent, *cfg.hidden, d], last_relu=False)

    def decode(self, x: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, HandPose | None]:
        """(predicted fingertips (..., 3 n_out) metres, the decoded hand or None) for decoder
        inputs x (..., F + 8 + latent) and output offsets a (..., 3 n_out) metres (all in the
        frame the generator works in)."""
        out = self.decoder(x)
        if self.fk is None:
            return out * POSITION_SCALE_M + a, None
        t = out[..., :3] * POSITION_SCALE_M + a[..., :3]
        rot = rotation_6d(out[..., 3:9])
        joints = self.fk.joints_from_unit(out[..., 9:])
        tips = (rot[..., None, :, :] @ self.fk(joints)[..., None])[..., 0] + t[..., None, :]  # (..., 5, 3)
        hand = HandPose(rot, t, joints, tips)
        return tips[..., list(self.fingers), :].flatten(-2), hand

    def encode_clouds(self, clouds: torch.Tensor) -> torch.Tensor:
        """Cloud features (U, F + 3) for clouds (U, N, 3): the encoding, then the centre its frame
        is relative to (the cloud's mean with a centred encoder, else zeros)."""
        xyz = clouds[..., :3]
        return torch.cat([self.encoder(xyz), self.encoder.centre(xyz)], -1)

    @property
    def crops(self) -> bool:
        """Whether the encoding is of a crop around each condition (:attr:`CvaeConfig.crop_radius_m`)."""
        return self.cfg.crop_radius_m > 0

    def encode_crops(self, clouds: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """Features (B, F + 3) of the crops of clouds (B, N, 3) around conditions (B, 6): the
        ``crop_points`` points nearest the given fingers' mean within ``crop_radius_m``, encoded
        (and centred, with a centred encoder) as a cloud of their own, then the origin of the
        encoding's frame. A hand touches a hand-sized patch of an object, and a patch of a 40 cm
        book looks like a patch of a 20 cm box, while the whole book looks like nothing the
        generator was trained on."""
        xyz = clouds[..., :3]
        idx = ball_query(xyz, anchor(cond)[:, None], self.cfg.crop_radius_m, self.cfg.crop_points)[:, 0]
        crop = gather(xyz, idx)
        return torch.cat([self.encoder(crop), self.encoder.centre(crop)], -1)

    def _inputs(self, feat: torch.Tensor, cond: torch.Tensor):
        """(encoding (B, F), encoded condition (B, 8), output offset (B, 3 n_out) metres) for
        features (B, F + 3) from :meth:`encode_clouds` and conditions (B, 6) in the object frame.
        The offset is what the decoder's output is relative to: the anchor of the given fingers
        (``relative``), else the encoder's centre."""
        code, centre = feat[:, :-3], feat[:, -3:]
        a = anchor(cond) if self.cfg.relative else centre
        return code, encode_condition(centre_condition(cond, centre)), a.repeat(1, self.n_out)

    def forward(self, feat: torch.Tensor, cond: torch.Tensor, target: torch.Tensor):
        """Reconstruction (B, 3 n_out) metres, mean and log-variance (B, latent) for features
        (B, F + 3), conditions (B, 6) and targets (B, 3 n_out) metres, object frame."""
        code, c, a = self._inputs(feat, cond)
        mu, logvar = self.posterior(torch.cat([code, c, (target - a) / POSITION_SCALE_M], -1)).chunk(2, -1)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        recon, hand = self.decode(torch.cat([code, c, z], -1), a)
        return recon, mu, logvar, hand

    def loss(self, recon, target, mu, logvar) -> tuple[torch.Tensor, dict]:
        """tip_weight x squared fingertip error (square metres, summed over the 9 coordinates)
        + kl_weight x KL(q || N(0, I)), the public implementation's weights in its units (summed over
        the predicted coordinates: 9, or 12 with the absent finger).

        Measured: with the error in units of POSITION_SCALE_M instead (100 x larger), the KL
        term is too weak, the posterior drifts from the prior, and completions sampled from the
        prior land 5 cm from the grasps (0.8 % feasible) although the reconstruction error is 6 mm."""
        tip = ((recon - target) ** 2).sum(-1).mean()
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(-1)).mean()
        loss = self.cfg.tip_weight * tip + self.cfg.kl_weight * kl
        return loss, {"tip_mse": tip.detach(), "kl": kl.detach()}

    def spacing_loss(self, pred: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """Sum over pairs of fingertips of (spacing_margin_m - their distance)^2 where positive
        (square metres), averaged over the batch, for predicted fingertips (B, 3 n_out) and
        conditions (B, 6) (their present fingers; any one frame)."""
        pts = torch.cat([cond.reshape(-1, 2, 3), pred.reshape(len(pred), -1, 3)], 1)
        keep = torch.cat([given(cond)[..., 0], torch.ones(len(pred), self.n_out, dtype=torch.bool,
                                                           device=pred.device)], 1)
        gap = torch.cdist(pts, pts)
        pair = keep[:, :, None] & keep[:, None, :]
        pair = torch.triu(pair, diagonal=1)
        short = torch.relu(self.cfg.spacing_margin_m - gap) ** 2
        return torch.where(pair, short, torch.zeros_like(short)).sum((-1, -2)).mean()

    def decode_latent(self, feat: torch.Tensor, cond: torch.Tensor, z: torch.Tensor
                      ) -> tuple[torch.Tensor, HandPose | None]:
        """:meth:`decode` of latents z (B, [n,] latent) for features (B, F + 3) and conditions
        (B, 6): fingertips (B, [n,] 3 n_out) metres and the decoded hand (or None)."""
        code, c, a = self._inputs(feat, cond)
        lead = z.shape[1:-1]

        def along(x):  # (B, D) -> (B, [n,] D), a view
            return x.reshape(len(x), *([1] * len(lead)), -1).expand(-1, *lead, -1)

        return self.decode(torch.cat([along(code), along(c), z], -1), along(a))

    def prior_decode(self, feat: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """One completion (B, 3 n_out) metres per condition from z ~ N(0, I) (the global RNG), with
        gradients: what :meth:`sample` returns, for a loss on it."""
        z = torch.randn(len(cond), self.cfg.latent, dtype=cond.dtype, device=cond.device)
        return self.decode_latent(feat, cond, z)[0]

    def hand_loss(self, hand: HandPose, cond: torch.Tensor, joints: torch.Tensor, rot: torch.Tensor,
                  pos: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """With ``hand_decoder``, against the certified hand: tip_weight x (squared error of the
        decoded hand's given fingertips against the condition (B, 6) + squared wrist position
        error against ``pos`` (B, 3)) (square metres) + joint_weight x (squared finger-joint
        error against ``joints`` (B, J) (square radians) + squared Frobenius error of the wrist
        rotation against ``rot`` (B, 3, 3)), each summed per grasp, averaged over the batch."""
        present = given(cond)[..., 0]  # (B, 2)
        err = ((hand.tips[:, :2] - cond.reshape(-1, 2, 3)) ** 2).sum(-1)
        tip = torch.where(present, err, torch.zeros_like(err)).sum(-1).mean()
        wrist = ((hand.pos - pos) ** 2).sum(-1).mean()
        joint = ((hand.joints - joints) ** 2).sum(-1).mean()
        turn = ((hand.rot - rot) ** 2).sum((-1, -2)).mean()
        loss = self.cfg.tip_weight * (tip + wrist) + self.cfg.joint_weight * (joint + turn)
        return loss, {"given_mse": tip.detach(), "wrist_mse": wrist.detach(), "joint_mse": joint.detach(),
                      "rot_mse": turn.detach()}

    @torch.no_grad()
    def sample(self, feat: torch.Tensor, cond: torch.Tensor, n: int, generator: torch.Generator | None = None,
               latent_scale: float = 1.0, with_hand: bool = False):
        """``n`` completions (B, n, n_out, 3) (the predicted fingers, object frame) per condition row
        (B, 6), for features (B, F + 3) from :meth:`encode_clouds`; z ~ N(0, latent_scale^2 I)
        (1: the prior the CVAE was trained against; the same random draw at every scale).
        ``with_hand``: also the decoded hands (:class:`HandPose`, leading shape (B, n); None
        without ``hand_decoder``)."""
        B = cond.shape[0]
        z = torch.randn(B, n, self.cfg.latent, generator=generator, dtype=cond.dtype)
        if latent_scale != 1.0:
            z = z * latent_scale
        y, hand = self.decode_latent(feat, cond, z)
        y = y.reshape(B, n, self.n_out, 3)
        return (y, hand) if with_hand else y
