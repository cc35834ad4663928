"""The hand decoder (``train.cvae.hand_decoder``): its torch forward kinematics is pinocchio's, the
wrist survives every change of frame as points, a decoded completion is the fingertips of a hand
within its joint limits, the decoded hand comes back in the object frame as an IK start that puts
the hand's fingertips where the completion says, and a generator without it ignores the hands."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from scipy.spatial.transform import Rotation  # noqa: E402

from pregrasp.hand.hand_model import load_hand  # noqa: E402
from train.hand_fk import (  # noqa: E402
    BASE_JOINTS,
    HandFK,
    base_joints,
    hand_rows,
    hand_starts,
    rotation_6d,
    wrist_points,
    wrist_pose,
    wrist_poses,
)
from train.lit_cvae import LitCvae  # noqa: E402
from train.principal_frame import to_frame  # noqa: E402

ENC = dict(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=[8, 16], sa2_centres=4, sa2_radius_m=0.1,
           sa2_neighbours=6, sa2_mlp=[16, 16], global_mlp=[16, 24], centred=True)


@pytest.fixture(scope="module")
def hand():
    try:
        return load_hand()
    except Exception as exc:  # noqa: BLE001 - the assets stage has not run here
        pytest.skip(f"hand assets missing: {exc}")


def _rot(seed: int) -> np.ndarray:
    return Rotation.random(random_state=seed).as_matrix()


def _pose(seed: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rot(seed)
    T[:3, 3] = np.random.default_rng(seed).uniform(-0.3, 0.3, 3)
    return T


def test_torch_kinematics_with_the_wrist_pose_is_pinocchio(hand):
    fk = HandFK(hand.kinematics, hand.meta.lower_np, hand.meta.upper_np).double()
    q = hand.random_q(np.random.default_rng(0), 16)
    R, t = wrist_poses(q)
    tips = np.einsum("nij,nfj->nfi", R, fk(torch.as_tensor(q[:, BASE_JOINTS:])).numpy()) + t[:, None]
    ref = np.stack([hand.fingertips_pinocchio(x) for x in q])
    assert np.abs(tips - ref).max() < 1e-7
    R2, t2 = wrist_poses(np.concatenate([base_joints(R, t), q[:, BASE_JOINTS:]], 1))
    assert np.allclose(R2, R, atol=1e-12) and np.allclose(t2, t)


def test_joints_from_unit_stay_inside_the_limits(hand):
    fk = HandFK(hand.kinematics, hand.meta.lower_np, hand.meta.upper_np)
    j = fk.joints_from_unit(torch.randn(1000, fk.n_joints) * 10)
    assert bool((j >= fk.lower).all() and (j <= fk.upper).all())
    r = rotation_6d(torch.randn(50, 6))
    assert torch.allclose(r @ r.transpose(1, 2), torch.eye(3).expand(50, 3, 3), atol=1e-5)
    assert torch.allclose(torch.linalg.det(r), torch.ones(50), atol=1e-5)


def test_hand_rows_put_the_hand_in_the_object_frame_and_hand_starts_undo_it(hand):
    """A certified hand's row in the object frame, its FK tips are the world tips taken into the
    object frame; the IK start made from the row is the hand itself."""
    fk = HandFK(hand.kinematics, hand.meta.lower_np, hand.meta.upper_np).double()
    q = hand.random_q(np.random.default_rng(1), 6)
    pose = np.stack([_pose(s) for s in range(6)])
    rows = hand_rows(q, pose)
    R, t = rows[:, -12:-3].reshape(-1, 3, 3), rows[:, -3:]
    tips_obj = np.einsum("nij,nfj->nfi", R, fk(torch.as_tensor(rows[:, :-12])).numpy()) + t[:, None]
    world = np.stack([hand.fingertips_pinocchio(x) for x in q])
    want = np.einsum("nji,nfj->nfi", pose[:, :3, :3], world - pose[:, None, :3, 3])
    assert np.abs(tips_obj - want).max() < 1e-7
    for k in range(6):
        back = hand_starts(rows[k:k + 1], pose[k])[0]
        assert np.allclose(hand.fingertips_pinocchio(back), world[k], atol=1e-7)


def test_wrist_points_follow_a_change_of_frame():
    rows = torch.zeros(4, 34, dtype=torch.float64)
    R = torch.as_tensor(np.stack([_rot(s) for s in range(4)]))
    rows[:, -12:-3] = R.reshape(4, 9)
    rows[:, -3:] = torch.randn(4, 3, dtype=torch.float64)
    o, r = torch.randn(4, 3, dtype=torch.float64), torch.as_tensor(np.stack([_rot(10 + s) for s in range(4)]))
    R2, t2 = wrist_pose(to_frame(wrist_points(rows), o, r))
    assert torch.allclose(R2, r.transpose(1, 2) @ R, atol=1e-12)
    assert torch.allclose(t2, ((rows[:, -3:] - o)[:, None] @ r)[:, 0], atol=1e-12)


def _data(hand, n=32, seed=0):
    """A cloud, n grasps of random hands about it (object frame = world) and their hand rows."""
    g = np.random.default_rng(seed)
    cloud = torch.as_tensor(g.normal(size=(400, 3)) * 0.03).float()
    q = hand.random_q(g, n, wrist_span_m=0.05)
    tips = torch.as_tensor(np.stack([hand.fingertips_pinocchio(x) for x in q])).float()
    rows = torch.as_tensor(hand_rows(q, np.tile(np.eye(4), (n, 1, 1)))).float()
    return cloud, tips, rows


@pytest.mark.parametrize("frame", ["object", "contact", "principal"])
def test_a_decoded_completion_is_the_fingertips_of_a_hand_in_its_limits(hand, frame):
    m = LitCvae(encoder=ENC, cvae={"latent": 3, "hidden": [32], "predict_absent": True, "hand_decoder": True,
                                   "contact_frame": frame == "contact", "principal_frame": frame == "principal"},
                mode="thumb", lr=1e-3, params_hash="x").eval()
    assert m.decodes_hands
    cloud, tips, _ = _data(hand, 4)
    out, hands = m.complete(cloud, tips[:, 0], tips[:, 1], 5, torch.Generator().manual_seed(0), with_hand=True)
    assert out.shape == (4, 5, 5, 3) and hands.shape == (4, 5, 22 + 12)
    assert torch.equal(out[:, :, 0], tips[:, None, 0].expand(-1, 5, -1))  # the given thumb as given
    j = hands[..., :-12]
    fk = m.net.fk
    assert bool((j >= fk.lower - 1e-6).all() and (j <= fk.upper + 1e-6).all())
    R, t = hands[..., -12:-3].reshape(4, 5, 3, 3), hands[..., -3:]
    fk_tips = (R[..., None, :, :] @ fk(j)[..., None])[..., 0] + t[..., None, :]
    assert torch.allclose(out[:, :, 1:], fk_tips[:, :, 1:], atol=1e-5)  # predicted fingers = the hand's
    # and the IK start made from the decoded hand reaches those fingertips (object at identity)
    q0 = hand_starts(hands.reshape(20, -1).double().numpy(), np.eye(4))
    world = np.stack([hand.fingertips_pinocchio(x) for x in q0])
    assert np.abs(world[:, 1:] - out.reshape(20, 5, 3)[:, 1:].numpy()).max() < 1e-5
    assert torch.equal(m.complete(cloud, tips[:, 0], tips[:, 1], 5, torch.Generator().manual_seed(0)), out)


def test_the_hand_terms_train_and_a_plain_generator_ignores_the_hands(hand):
    cloud, tips, rows = _data(hand, 32)
    idx = torch.zeros(32, dtype=torch.long)
    cfg = {"latent": 2, "hidden": [64, 64], "predict_absent": True, "contact_frame": True}
    plain = LitCvae(encoder=ENC, cvae=cfg, mode="both", lr=1e-3, params_hash="x")
    plain.clouds, plain.log = cloud[None], (lambda *a, **k: None)
    torch.manual_seed(0)
    a = plain._step((idx, tips), "val")
    torch.manual_seed(0)
    assert torch.equal(plain._step((idx, tips, rows), "val"), a)
    m = LitCvae(encoder=ENC, cvae={**cfg, "hand_decoder": True}, mode="both", lr=3e-3, params_hash="x")
    m.clouds, m.log = cloud[None], (lambda *a, **k: None)
    with pytest.raises(ValueError, match="finger joints"):
        m._step((idx, tips), "train")
    opt = m.configure_optimizers()
    first = float(m._step((idx, tips, rows), "train").detach())
    for _ in range(150):
        opt.zero_grad()
        loss = m._step((idx, tips, rows), "train")
        loss.backward()
        opt.step()
    assert float(loss) < 0.2 * first


@pytest.mark.parametrize("schedule", ["constant", "cosine"])
def test_the_cosine_schedule_anneals_the_rate_to_zero_over_the_epochs(hand, schedule):
    from torch.utils.data import DataLoader, TensorDataset

    from train.fitting import make_trainer

    cloud, tips, rows = _data(hand, 16)
    m = LitCvae(encoder=ENC, cvae={"latent": 2, "hidden": [16], "predict_absent": True, "hand_decoder": True,
                                   "lr_schedule": schedule}, mode="both", lr=1e-3, params_hash="x")
    m.clouds = cloud[None]
    trainer = make_trainer("t", 3, progress=False)
    trainer.fit(m, DataLoader(TensorDataset(torch.zeros(16, dtype=torch.long), tips, rows), batch_size=8))
    lr = trainer.optimizers[0].param_groups[0]["lr"]
    assert lr == pytest.approx(0.0 if schedule == "cosine" else 1e-3, abs=1e-12)
