"""Contact frames (``train.cvae.contact_frame``): the frame sits on the contact with z into the
object, its depth map reads the object's thickness under each cell, and both turn with the
object; a generator that sees only the frame (``object_code: false``) completes grasps that turn
with the object, and the given fingers come back as given."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from train.contact_frame import (  # noqa: E402
    DEPTH_SCALE_M,
    GRID_CELL_M,
    GRID_CELLS,
    contact_frames,
    depth_grid,
    principal_axis,
)
from train.lit_cvae import LitCvae  # noqa: E402
from train.principal_frame import from_frame, to_frame  # noqa: E402
from train.rotations import random_rotation  # noqa: E402

ENC = dict(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=[8, 16], sa2_centres=4, sa2_radius_m=0.1,
           sa2_neighbours=6, sa2_mlp=[16, 16], global_mlp=[16, 24], centred=True)
EXTENT = np.array([0.20, 0.10, 0.05])


def _box(n=3000, seed=0):
    """Surface samples (n, 3) of an axis-aligned 20 x 10 x 5 cm box with a corner at the origin."""
    g = np.random.default_rng(seed)
    p = g.uniform(size=(n, 3)) * EXTENT
    face = g.integers(3, size=n)
    p[np.arange(n), face] = g.integers(2, size=n) * EXTENT[face]
    return torch.as_tensor(p).float()


def _turned(x, rot, shift):
    return x @ rot.T + shift


def test_frame_sits_on_the_contact_and_looks_into_the_object():
    cloud = _box()
    thumb = torch.tensor([[0.10, 0.05, 0.0]])  # middle of the bottom face
    o, r = contact_frames(cloud[None], thumb, None, principal_axis(cloud[None]))
    assert torch.allclose(o, thumb)
    assert torch.allclose(r[0].T @ r[0], torch.eye(3), atol=1e-5)
    assert abs(float(torch.linalg.det(r[0])) - 1.0) < 1e-5
    assert torch.allclose(r[0][:, 2], torch.tensor([0.0, 0.0, 1.0]), atol=1e-3)  # inward normal of z = 0
    assert abs(float(r[0][0, 0])) > 0.99  # x along the box's long side (its principal axis)
    local = to_frame(cloud[None], o, r)[0]
    assert float(local[:, 2].min()) > -1e-4 and abs(float(local[:, 2].max()) - EXTENT[2]) < 1e-4


def test_depth_grid_reads_the_thickness_under_each_cell():
    cloud = _box()
    thumb = torch.tensor([[0.10, 0.05, 0.0]])
    o, r = contact_frames(cloud[None], thumb, None, principal_axis(cloud[None]))
    g = depth_grid(to_frame(cloud[None], o, r))[0]
    cells = GRID_CELLS * GRID_CELLS
    deep, shallow, occupied = g[:cells], g[cells:2 * cells], g[2 * cells:]
    # the box spans the whole grid along x (20 cm > 17.5 cm) and 10 cm across: the middle columns
    half = GRID_CELLS * GRID_CELL_M / 2
    across = (torch.arange(GRID_CELLS) + 0.5) * GRID_CELL_M - half
    inside = (across.abs() < EXTENT[1] / 2 - GRID_CELL_M / 2)
    want = torch.zeros(GRID_CELLS, GRID_CELLS, dtype=torch.bool)
    want[:, inside] = True
    occ = occupied.reshape(GRID_CELLS, GRID_CELLS) > 0
    assert (occ[want]).all()
    assert torch.allclose(deep.reshape(GRID_CELLS, GRID_CELLS)[want],
                          torch.full((int(want.sum()),), EXTENT[2] / DEPTH_SCALE_M), atol=1e-3)
    assert (shallow.reshape(GRID_CELLS, GRID_CELLS)[want] < 0.01).all()
    beyond = across.abs() > EXTENT[1] / 2 + GRID_CELL_M / 2
    assert beyond.sum() == 2 and not occ[:, beyond].any()  # nothing beyond the sides


def test_a_coarser_depth_map_sees_the_box_end_the_finer_one_does_not():
    cloud = _box()
    thumb = torch.tensor([[0.10, 0.05, 0.0]])  # the middle of the 20 cm face
    o, r = contact_frames(cloud[None], thumb, None, principal_axis(cloud[None]))
    local = to_frame(cloud[None], o, r)
    cells = GRID_CELLS * GRID_CELLS
    fine = depth_grid(local, GRID_CELL_M)[0, 2 * cells:].reshape(GRID_CELLS, GRID_CELLS) > 0
    coarse = depth_grid(local, 2 * GRID_CELL_M)[0, 2 * cells:].reshape(GRID_CELLS, GRID_CELLS) > 0
    # rows run along the frame's x, the principal axis, the box's 20 cm side: the 17.5 cm fine map
    # is full along it, the 35 cm coarse map's end rows (beyond 12.5 cm from the middle) hold nothing
    assert fine.any(1).all() and not coarse[[0, -1]].any() and coarse[1:-1].any(1).all()
    two_maps = {"latent": 3, "hidden": [32], "contact_frame": True, "grid_cell_m": [GRID_CELL_M, 2 * GRID_CELL_M]}
    m = LitCvae(encoder=ENC, cvae=two_maps, mode="thumb", lr=1e-3, params_hash="x")  # both maps feed the network
    out = m.complete(cloud, cloud[:3], cloud[3:6], 2, torch.Generator().manual_seed(0))
    assert out.shape == (3, 2, 5, 3) and torch.isfinite(out).all()


def test_frame_and_depth_map_turn_with_the_object():
    cloud = _box(seed=1)
    contact = cloud[:4]
    o, r = contact_frames(cloud[None].expand(4, -1, -1), contact, None, principal_axis(cloud[None]).expand(4, -1))
    g0 = depth_grid(to_frame(cloud[None].expand(4, -1, -1), o, r))
    for seed in range(3):
        rot = random_rotation("so3", torch.Generator().manual_seed(seed))
        shift = torch.tensor([0.3, -0.1, 0.2])
        moved = _turned(cloud, rot, shift)
        o2, r2 = contact_frames(moved[None].expand(4, -1, -1), _turned(contact, rot, shift), None,
                                principal_axis(moved[None]).expand(4, -1))
        assert torch.allclose(to_frame(moved[None].expand(4, -1, -1), o2, r2),
                              to_frame(cloud[None].expand(4, -1, -1), o, r), atol=1e-4)
        assert torch.allclose(depth_grid(to_frame(moved[None].expand(4, -1, -1), o2, r2)), g0, atol=1e-4)


@pytest.mark.parametrize("mode", ["thumb", "index", "both"])
def test_frame_only_completions_turn_with_the_object(mode):
    torch.manual_seed(0)
    m = LitCvae(encoder=ENC, cvae={"latent": 3, "hidden": [32], "predict_absent": True, "contact_frame": True,
                                   "object_code": False}, mode=mode, lr=1e-3, params_hash="x")
    cloud = _box(600, seed=2)
    thumb, index = cloud[:3], cloud[3:6]
    rot, shift = random_rotation("so3", torch.Generator().manual_seed(4)), torch.tensor([0.2, 0.0, 0.1])
    a = m.complete(cloud, thumb, index, 4, torch.Generator().manual_seed(1))
    b = m.complete(_turned(cloud, rot, shift), _turned(thumb, rot, shift), _turned(index, rot, shift), 4,
                   torch.Generator().manual_seed(1))
    assert a.shape == (3, 4, 5, 3)
    pred = list(m.fingers)
    if mode != "index":
        assert torch.allclose(b[:, :, 0], _turned(thumb, rot, shift)[:, None].expand(-1, 4, -1), atol=1e-5)
    if mode != "thumb":
        assert torch.allclose(b[:, :, 1], _turned(index, rot, shift)[:, None].expand(-1, 4, -1), atol=1e-5)
    assert torch.allclose(b[:, :, pred], _turned(a[:, :, pred], rot, shift), atol=1e-4)


def test_training_in_contact_frames_learns_a_frame_relative_grasp():
    """Fingers placed at fixed offsets in the contact frame on two differently placed boxes: the
    frame-only generator fits both with one rule (errors far below the offsets themselves)."""
    torch.manual_seed(0)
    box = _box(400, seed=3)
    rot = random_rotation("so3", torch.Generator().manual_seed(9))
    clouds = torch.stack([box, _turned(box, rot, torch.tensor([0.1, 0.2, 0.0]))])
    g = np.random.default_rng(0)
    rows = []
    for k in range(64):
        c = k % 2
        i = int(g.integers(len(box)))
        o, r = contact_frames(clouds[c][None], clouds[c][i][None], None, principal_axis(clouds[c][None]))
        local = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.03, 0.05], [0.02, 0.0, 0.05], [0.0, -0.02, 0.05],
                              [-0.02, 0.0, 0.05]])
        rows.append(from_frame(local[None], o, r)[0])
    tips, idx = torch.stack(rows), torch.arange(64) % 2
    m = LitCvae(encoder=ENC, cvae={"latent": 2, "hidden": [64, 64], "predict_absent": True, "contact_frame": True,
                                   "object_code": False}, mode="thumb", lr=3e-3, params_hash="x")
    m.clouds = clouds
    m.log = lambda *a, **k: None
    opt = m.configure_optimizers()
    for _ in range(300):
        opt.zero_grad()
        loss = m._step((idx, tips), "train")
        loss.backward()
        opt.step()
    m.eval()
    out = torch.cat([m.complete(clouds[c], tips[idx == c, 0], tips[idx == c, 1], 2, torch.Generator().manual_seed(0))
                     for c in (0, 1)])
    want = torch.cat([tips[idx == c] for c in (0, 1)])
    err = (out[:, 0, 1:] - want[:, 1:]).norm(dim=-1)
    assert float(err.mean()) < 0.01  # the offsets are 3-6 cm
