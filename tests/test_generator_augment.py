"""Training-time augmentation of the grasp generator. Rotations (``train.cvae.rotation_augment``):
proper and of the kind asked for, the training step turns cloud and fingertips by the same one,
validation is never turned, an unknown kind is a one-line error naming the field. Stretches
(``stretch_augment``) and weight decay (``weight_decay``) likewise; the given-finger jitter
(``condition_jitter_m``) moves only the given fingers, along the surface."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pregrasp.errors import ManifestError  # noqa: E402
from train.condition_jitter import jitter_given  # noqa: E402
from train.cvae import CvaeConfig  # noqa: E402
from train.lit_cvae import LitCvae  # noqa: E402
from train.rotations import random_rotation  # noqa: E402
from train.stretch import random_stretch  # noqa: E402

ENC = dict(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=[8, 16], sa2_centres=4, sa2_radius_m=0.1,
           sa2_neighbours=6, sa2_mlp=[16, 16], global_mlp=[16, 24], centred=True)


@pytest.mark.parametrize("kind", ["z", "so3"])
def test_rotations_are_proper(kind):
    g = torch.Generator().manual_seed(0)
    for _ in range(50):
        r = random_rotation(kind, g)
        assert torch.allclose(r @ r.T, torch.eye(3), atol=1e-5)
        assert abs(float(torch.linalg.det(r)) - 1.0) < 1e-5
        if kind == "z":
            assert torch.allclose(r[:, 2], torch.tensor([0.0, 0.0, 1.0]), atol=1e-6)


def test_so3_turns_every_direction_about_evenly():
    """Uniform rotations send a fixed axis to a uniform direction: mean near 0, and each
    coordinate's second moment near 1/3 (a z-only rotation keeps z, so it fails this)."""
    g = torch.Generator().manual_seed(1)
    for kind, uniform in (("so3", True), ("z", False)):
        v = torch.stack([random_rotation(kind, g)[:, 2] for _ in range(4000)])
        ok = bool((v.mean(0).abs() < 0.05).all() and ((v ** 2).mean(0) - 1 / 3).abs().max() < 0.05)
        assert ok == uniform


def test_unknown_kind_names_the_field():
    with pytest.raises(ManifestError, match="train.cvae.rotation_augment"):
        CvaeConfig.from_dict({"rotation_augment": "xyz"})


def _model(kind):
    torch.manual_seed(0)
    m = LitCvae(encoder=ENC, cvae={"latent": 3, "hidden": [32], "predict_absent": True, "rotation_augment": kind},
                mode="both", lr=1e-3, params_hash="x")
    g = np.random.default_rng(0)
    m.clouds = torch.as_tensor(g.normal(scale=0.05, size=(2, 64, 3))).float()
    tips = torch.as_tensor(g.normal(scale=0.05, size=(6, 5, 3))).float()
    return m, (torch.tensor([0, 1, 0, 1, 0, 1]), tips)


def test_training_step_turns_cloud_and_tips_together():
    m, (idx, tips) = _model("so3")
    torch.manual_seed(5)
    turned = m.training_step((idx, tips), 0)
    torch.manual_seed(5)
    r = random_rotation("so3")  # the same draw the step made
    plain, _ = _model("none")
    plain.clouds = m.clouds @ r.T
    torch.manual_seed(5)
    random_rotation("so3")  # keep the posterior noise draw aligned with the augmented step
    by_hand = plain.training_step((idx, tips @ r.T), 0)
    assert torch.allclose(turned, by_hand, atol=1e-5)
    assert not torch.allclose(turned, plain.training_step((idx, tips), 0), atol=1e-4)  # the turn mattered


def test_validation_is_not_turned():
    m, batch = _model("so3")
    plain, _ = _model("none")
    torch.manual_seed(5)
    a = m._step(batch, "val")
    torch.manual_seed(5)
    b = plain._step(batch, "val")
    assert torch.equal(a, b)


def test_stretch_is_diagonal_within_its_range_and_off_at_zero():
    g = torch.Generator().manual_seed(2)
    f = torch.stack([torch.diagonal(random_stretch(0.1, g)) for _ in range(500)])
    assert float(f.min()) >= np.exp(-0.1) - 1e-6 and float(f.max()) <= np.exp(0.1) + 1e-6
    assert float(f.min()) < 0.92 and float(f.max()) > 1.08  # the range is used, per axis
    assert torch.equal(random_stretch(0.0, g), torch.eye(3))
    with pytest.raises(ManifestError, match="train.cvae.stretch_augment"):
        CvaeConfig.from_dict({"stretch_augment": -0.1})
    with pytest.raises(ManifestError, match="train.cvae.weight_decay"):
        CvaeConfig.from_dict({"weight_decay": -1.0})


def test_training_step_stretches_cloud_and_tips_together():
    m, (idx, tips) = _model("none")
    m.net.cfg = CvaeConfig.from_dict({**vars(m.net.cfg), "stretch_augment": 0.2})
    torch.manual_seed(5)
    stretched = m.training_step((idx, tips), 0)
    plain, _ = _model("none")  # (seeds the global RNG itself)
    torch.manual_seed(5)
    s = random_stretch(0.2)  # the same draw the step made, then the same posterior noise
    plain.clouds = m.clouds @ s.T
    by_hand = plain.training_step((idx, tips @ s.T), 0)
    assert torch.allclose(stretched, by_hand, atol=1e-5)
    assert not torch.allclose(stretched, plain.training_step((idx, tips), 0), atol=1e-4)  # the stretch mattered


def test_weight_decay_picks_decoupled_adam():
    m, _ = _model("none")
    assert type(m.configure_optimizers()) is torch.optim.Adam
    m.net.cfg = CvaeConfig.from_dict({**vars(m.net.cfg), "weight_decay": 0.05})
    opt = m.configure_optimizers()
    assert type(opt) is torch.optim.AdamW and opt.param_groups[0]["weight_decay"] == 0.05


def test_jitter_moves_only_the_given_fingers_along_the_surface():
    g = torch.Generator().manual_seed(3)
    cloud = torch.nn.functional.normalize(torch.randn(8, 512, 3, generator=g), dim=-1) * 0.05  # a 5 cm sphere
    tips = cloud[:, :5].clone()
    out = jitter_given(cloud, tips, (0, 1), 0.005, g)
    for f in (0, 1):
        d = out[:, f] - tips[:, f]
        normal = tips[:, f] / tips[:, f].norm(dim=-1, keepdim=True)
        assert float(d.norm(dim=-1).mean()) > 0.003  # moved by about sigma x sqrt(2) in the plane
        off = (d * normal).sum(-1).abs() / d.norm(dim=-1)  # the cloud's normal is a 16-point estimate
        assert float(off.max()) < 0.1  # along the surface, not off it
    assert torch.equal(out[:, 2:], tips[:, 2:])
    assert torch.equal(jitter_given(cloud, tips, (0,), 0.0), tips)
    with pytest.raises(ManifestError, match="train.cvae.condition_jitter_m"):
        CvaeConfig.from_dict({"condition_jitter_m": -0.01})


def test_training_step_jitters_the_condition_not_validation():
    m, (idx, tips) = _model("none")
    m.mode = "thumb"
    m.net.cfg = CvaeConfig.from_dict({**vars(m.net.cfg), "condition_jitter_m": 0.01})
    torch.manual_seed(5)
    jittered = m.training_step((idx, tips), 0)
    torch.manual_seed(5)
    moved = jitter_given(m.clouds[idx], tips, (0,), 0.01)  # the same draw the step made
    assert torch.equal(moved[:, 1:], tips[:, 1:]) and not torch.equal(moved[:, 0], tips[:, 0])
    m.net.cfg = CvaeConfig.from_dict({**vars(m.net.cfg), "condition_jitter_m": 0.0})
    assert torch.allclose(jittered, m.training_step((idx, moved), 0), atol=1e-6)
    torch.manual_seed(5)
    a = m._step((idx, tips), "val")
    m.net.cfg = CvaeConfig.from_dict({**vars(m.net.cfg), "condition_jitter_m": 0.01})
    torch.manual_seed(5)
    assert torch.equal(a, m._step((idx, tips), "val"))
