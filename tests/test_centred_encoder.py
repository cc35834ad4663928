"""Centred encoders (``train.encoder.centred``): moving an object's frame moves the generator's
completions with it and leaves the score unchanged; without centring it does not."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from train.cvae import INVALID_TOKEN, CvaeConfig, GraspCVAE, condition  # noqa: E402
from train.pointnet2 import EncoderConfig  # noqa: E402
from train.score_net import LocalConfig, ScoreNet  # noqa: E402

SMALL = EncoderConfig(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=(8, 16), sa2_centres=4,
                      sa2_radius_m=0.1, sa2_neighbours=6, sa2_mlp=(16, 16), global_mlp=(16, 24))
SHIFT = torch.tensor([0.07, -0.04, 0.11])
"""A frame offset like the YCB meshes' (they stand on z = 0 with their origin off-centre)."""


def _cloud(n=96, seed=0):
    g = np.random.default_rng(seed)
    return torch.as_tensor(np.concatenate([g.normal(scale=0.05, size=(n, 3)), g.random((n, 1))], 1)).float()


def _moved(cloud):
    out = cloud.clone()
    out[:, :3] += SHIFT
    return out


@pytest.mark.parametrize("mode", ["thumb", "index", "both"])
@pytest.mark.parametrize("centred", [True, False])
def test_centred_generator_moves_its_completions_with_the_frame(mode, centred):
    torch.manual_seed(0)
    net = GraspCVAE(dataclasses.replace(SMALL, centred=centred), CvaeConfig(latent=3, hidden=(32,)))
    cloud = _cloud()[:, :3]
    thumb, index = torch.randn(4, 3) * 0.05, torch.randn(4, 3) * 0.05
    c = condition(thumb, index, mode)
    c_moved = condition(thumb + SHIFT, index + SHIFT, mode)
    assert ((c_moved == INVALID_TOKEN) == (c == INVALID_TOKEN)).all()  # tokens are not moved
    with torch.no_grad():
        s = net.sample(net.encode_clouds(cloud[None].expand(4, -1, -1)), c, 5, torch.Generator().manual_seed(3))
        s_moved = net.sample(net.encode_clouds(_moved(cloud)[None].expand(4, -1, -1)), c_moved, 5,
                             torch.Generator().manual_seed(3))
    same = torch.allclose(s_moved, s + SHIFT, atol=1e-5)
    assert same == centred


@pytest.mark.parametrize("local", [True, False])
def test_centred_score_does_not_depend_on_where_the_frame_sits(local):
    enc = dataclasses.replace(SMALL, centred=True)
    torch.manual_seed(0)
    net = ScoreNet(enc, "full", (16,), LocalConfig(enabled=local, radius_m=0.03, neighbours=8, mlp=(8, 12))).eval()
    torch.manual_seed(0)
    plain = ScoreNet(SMALL, "full", (16,), LocalConfig(enabled=local, radius_m=0.03, neighbours=8,
                                                         mlp=(8, 12))).eval()
    cloud = _cloud()
    cond = torch.tensor([[0.01, 0.0, 0.02, -0.01, 0.0, 0.03], [0.02, 0.01, 0.0] + [INVALID_TOKEN] * 3])
    moved = cond.clone()
    moved[0] += SHIFT.repeat(2)
    moved[1, :3] += SHIFT
    with torch.no_grad():
        a = net(cloud[None].expand(2, -1, -1), cond)
        b = net(_moved(cloud)[None].expand(2, -1, -1), moved)
        assert not torch.allclose(plain(cloud[None].expand(2, -1, -1), cond),
                                  plain(_moved(cloud)[None].expand(2, -1, -1), moved), atol=1e-4)
    torch.testing.assert_close(a, b, atol=1e-5, rtol=0)


@pytest.mark.parametrize("mode", ["thumb", "both"])
def test_cropping_generator_sees_only_the_patch_around_the_given_fingers(mode):
    """With ``crop_radius_m`` the completions do not change when the object changes beyond the
    crop, and they follow the frame like a centred encoder's; points inside the crop matter."""
    from train.lit_cvae import LitCvae

    enc = dataclasses.asdict(dataclasses.replace(SMALL, centred=True))
    torch.manual_seed(0)
    lit = LitCvae(enc, {"latent": 3, "hidden": [32], "crop_radius_m": 0.05, "crop_points": 16}, mode, 1e-3, "h")
    cloud = _cloud(n=256)[:, :3]
    thumb, index = torch.tensor([[0.02, 0.0, 0.0]]), torch.tensor([[-0.02, 0.0, 0.0]])
    far = (cloud - torch.tensor([0.0, 0.0, 0.0])).norm(dim=1) > 0.12
    assert far.any() and (~far).sum() > 16
    bent = cloud.clone()
    bent[far] *= 1.5
    near = cloud.clone()
    near[~far] += 0.01

    def run(c, t=thumb, i=index):
        return lit.complete(c, t, i, 6, torch.Generator().manual_seed(2))

    base = run(cloud)
    torch.testing.assert_close(run(bent), base)
    assert not torch.allclose(run(near), base, atol=1e-4)
    moved = run(cloud + SHIFT, thumb + SHIFT, index + SHIFT)
    real = (base.abs() < INVALID_TOKEN / 2).all(-1)  # a thumb-only completion keeps the index token
    torch.testing.assert_close(moved[real], base[real] + SHIFT, atol=1e-5, rtol=0)
