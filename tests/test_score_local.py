"""Contact-local features of the score function (train.score.local)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pregrasp.errors import ManifestError  # noqa: E402
from train.cvae import INVALID_TOKEN  # noqa: E402
from train.pointnet2 import EncoderConfig  # noqa: E402
from train.score_net import ContactLocal, LocalConfig, ScoreNet  # noqa: E402

SMALL = EncoderConfig(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=(8, 16), sa2_centres=4,
                      sa2_radius_m=0.1, sa2_neighbours=4, sa2_mlp=(16, 16), global_mlp=(16, 24))
LOCAL = LocalConfig(enabled=True, radius_m=0.03, neighbours=8, mlp=(8, 12))


def _cloud(n=128, seed=0):
    g = np.random.default_rng(seed)
    return torch.as_tensor(np.concatenate([g.normal(scale=0.05, size=(n, 3)), g.random((n, 1))], 1)).float()


def _net(variant="full"):
    torch.manual_seed(0)
    return ScoreNet(SMALL, variant, (16,), LOCAL).eval()


def test_local_features_see_only_points_near_the_given_fingers():
    cloud = _cloud()[None]
    tok = [INVALID_TOKEN] * 3
    cond = torch.tensor([[0.0, 0.0, 0.0] + tok])  # thumb only, at the origin
    mod = ContactLocal(LOCAL, "xyz_sdf").eval()
    far = torch.linalg.norm(cloud[0, :, :3], dim=1) > 0.05
    moved = cloud.clone()
    moved[0, far, 3] += 5.0  # the distance channel changes only away from the thumb
    with torch.no_grad():
        a, b = mod(cloud, cond), mod(moved, cond)
        near = cloud.clone()
        near[0, ~far, 3] += 5.0
        c = mod(near, cond)
    assert a.shape == (1, 2 * 12 + 4)
    assert torch.allclose(a, b)
    assert not torch.allclose(a, c)
    assert torch.count_nonzero(a[0, 12:]) == 0  # the absent index and the pair offset are zeros


def test_score_with_local_features_is_invariant_to_point_order_and_keeps_one_encoding_many_conditions():
    net = _net()
    cloud = _cloud()
    perm = torch.randperm(len(cloud), generator=torch.Generator().manual_seed(1))
    cond = torch.tensor([[0.01, 0.0, 0.02, -0.01, 0.0, 0.03], [0.02, 0.01, 0.0] + [INVALID_TOKEN] * 3])
    with torch.no_grad():
        s = net(cloud[None].expand(2, -1, -1), cond)
        s_perm = net(cloud[perm][None].expand(2, -1, -1), cond)
        feat = net.features(cloud[None])
        s_one = net.score(feat.expand(2, -1), cond)  # the planner's call: one encoding, many conditions
    assert feat.shape == (1, 24 + 3 + 4 * len(cloud))  # encoding, its frame's centre, the cloud
    torch.testing.assert_close(s, s_perm, atol=1e-5, rtol=0)
    torch.testing.assert_close(s, s_one)
    assert ((s > 0) & (s < 1)).all()


def test_one_cloud_many_conditions_groups_each_fingertip_once_and_scores_as_row_by_row():
    """The graph's call (one encoding, conditions repeating fingertips across modes and pairs):
    the same scores as the encoding repeated per row, within float rounding."""
    net = _net()
    cloud = _cloud()
    g = np.random.default_rng(5)
    spots = g.normal(scale=0.04, size=(6, 3))
    tok = [INVALID_TOKEN] * 3
    rows = [[*spots[i], *spots[j]] for i in range(6) for j in range(6) if i != j]
    rows += [[*spots[i], *tok] for i in range(6)] + [[*tok, *spots[i]] for i in range(6)]
    cond = torch.tensor(rows, dtype=torch.float32)
    with torch.no_grad():
        feat = net.features(cloud[None])[0]
        one = net.score(feat, cond)
        each = net.score(feat.expand(len(cond), -1), cond)
    torch.testing.assert_close(one, each, atol=1e-6, rtol=0)
    assert one.std() > 1e-4  # the conditions do score differently


def test_no_sdf_with_local_features_stays_blind_to_the_distance_channel():
    net = _net("no_sdf")
    cloud = _cloud()[None]
    other = cloud.clone()
    other[..., 3] = torch.rand(cloud.shape[1], generator=torch.Generator().manual_seed(4))
    cond = torch.tensor([[0.01, 0.0, 0.02, -0.01, 0.0, 0.03]])
    with torch.no_grad():
        assert torch.allclose(net(cloud, cond), net(other, cond))
        assert not torch.allclose(_net("full")(cloud, cond), _net("full")(other, cond))


def test_local_config_rejects_unknown_keys():
    with pytest.raises(ManifestError, match="radius"):
        LocalConfig.from_dict({"enabled": True, "radius": 0.03})
