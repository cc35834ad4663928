"""Principal frames (``train.cvae.principal_frame``): the frame is a proper rotation that turns
with the object, so a generator that completes in it gives completions that turn with the object;
the object-frame generator does not."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from train.lit_cvae import LitCvae  # noqa: E402
from train.principal_frame import from_frame, principal_frame, to_frame  # noqa: E402
from train.rotations import random_rotation  # noqa: E402

ENC = dict(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=[8, 16], sa2_centres=4, sa2_radius_m=0.1,
           sa2_neighbours=6, sa2_mlp=[16, 16], global_mlp=[16, 24], centred=True)


def _banana_like(n=256, seed=0):
    """An asymmetric cloud (distinct spreads, skewed along every axis), object frame, metres."""
    g = np.random.default_rng(seed)
    x = g.gamma(2.0, size=(n, 3)) * np.array([0.04, 0.02, 0.008])
    return torch.as_tensor(x + np.array([0.1, -0.05, 0.02])).float()


def test_frame_is_proper_and_turns_with_the_cloud():
    cloud = _banana_like()
    c, r = principal_frame(cloud[None])
    assert torch.allclose(r[0].T @ r[0], torch.eye(3), atol=1e-5)
    assert abs(float(torch.linalg.det(r[0])) - 1.0) < 1e-5
    local = to_frame(cloud[None], c, r)[0]
    var = local.var(0)
    assert var[0] > var[1] > var[2]  # largest spread along x
    assert torch.allclose(from_frame(local[None], c, r)[0], cloud, atol=1e-6)
    g = torch.Generator().manual_seed(2)
    for _ in range(5):
        rot = random_rotation("so3", g)
        moved = cloud @ rot.T + torch.tensor([0.3, 0.1, -0.2])
        c2, r2 = principal_frame(moved[None])
        assert torch.allclose(to_frame(moved[None], c2, r2)[0], local, atol=1e-5)


@pytest.mark.parametrize("principal", [True, False])
def test_completions_turn_with_the_object(principal):
    torch.manual_seed(0)
    m = LitCvae(encoder=ENC, cvae={"latent": 3, "hidden": [32], "predict_absent": True,
                                   "principal_frame": principal}, mode="thumb", lr=1e-3, params_hash="x")
    cloud = _banana_like()
    thumb = cloud[:3]
    rot, shift = random_rotation("so3", torch.Generator().manual_seed(4)), torch.tensor([0.2, 0.0, 0.1])
    a = m.complete(cloud, thumb, thumb, 4, torch.Generator().manual_seed(1))
    b = m.complete(cloud @ rot.T + shift, thumb @ rot.T + shift, thumb @ rot.T + shift, 4,
                   torch.Generator().manual_seed(1))
    pred = list(m.fingers)
    assert torch.allclose(b[:, :, 0], thumb[:, None] @ rot.T + shift, atol=1e-5)  # the given thumb as given
    same = torch.allclose(b[:, :, pred], a[:, :, pred] @ rot.T + shift, atol=1e-4)
    assert same == principal


def test_training_sees_the_principal_frame():
    """A principal-frame model's loss on a batch does not change when the batch's clouds and tips
    are turned; the object-frame model's does."""
    g = np.random.default_rng(0)
    clouds = torch.stack([_banana_like(128, 0), _banana_like(128, 1)])
    tips = torch.as_tensor(g.normal(scale=0.03, size=(4, 5, 3))).float() + clouds[:, :1].repeat(2, 1, 1)
    idx = torch.tensor([0, 1, 0, 1])
    rot = random_rotation("so3", torch.Generator().manual_seed(7))
    for principal in (True, False):
        torch.manual_seed(0)
        m = LitCvae(encoder=ENC, cvae={"latent": 3, "hidden": [32], "principal_frame": principal}, mode="both",
                    lr=1e-3, params_hash="x")
        m.clouds = clouds
        torch.manual_seed(3)
        a = m._step((idx, tips), "val")
        m.clouds = clouds @ rot.T
        torch.manual_seed(3)
        b = m._step((idx, tips @ rot.T), "val")
        assert torch.allclose(a, b, atol=1e-4) == principal
