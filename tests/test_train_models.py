"""The training stage's networks: PointNet++ against a slow reference, order invariance, CVAE
shapes and the invalid token, score variants seeing what they should, checkpoint errors."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pregrasp.errors import StageError  # noqa: E402
from train.pointnet2 import EncoderConfig, PointNet2Encoder  # noqa: E402

SMALL = EncoderConfig(sa1_centres=16, sa1_radius_m=0.05, sa1_neighbours=8, sa1_mlp=(8, 16), sa2_centres=4,
                      sa2_radius_m=0.1, sa2_neighbours=6, sa2_mlp=(16, 16), global_mlp=(16, 24))


def _cloud(n=64, seed=0, feat=1):
    g = np.random.default_rng(seed)
    xyz = g.normal(scale=0.05, size=(n, 3))
    return torch.as_tensor(np.concatenate([xyz, g.random((n, feat))], 1)).float()


def _reference_sa(layer, xyz, feat):
    """One set-abstraction level point by point: FPS, ball query by sorted distances, MLP, max."""
    n = len(xyz)
    chosen = [int(((xyz - xyz.mean(0)) ** 2).sum(1).argmax())]
    dist = ((xyz - xyz[chosen[0]]) ** 2).sum(1)
    while len(chosen) < min(layer.centres, n):
        nxt = int(dist.argmax())
        chosen.append(nxt)
        dist = torch.minimum(dist, ((xyz - xyz[nxt]) ** 2).sum(1))
    out_xyz, out_f = [], []
    for c in chosen:
        d = torch.sqrt(((xyz - xyz[c]) ** 2).sum(1))
        order = sorted(range(n), key=lambda j: float(d[j]))[: min(layer.neighbours, n)]
        group = [j if float(d[j]) <= layer.radius else order[0] for j in order]
        rows = []
        for j in group:
            parts = []
            if layer.use_xyz:
                parts.append((xyz[j] - xyz[c]) / layer.radius)
            if feat is not None:
                parts.append(feat[j])
            rows.append(layer.mlp(torch.cat(parts)))
        out_xyz.append(xyz[c])
        out_f.append(torch.stack(rows).max(0).values)
    return torch.stack(out_xyz), torch.stack(out_f)


@pytest.mark.parametrize("use_xyz,in_feat", [(True, 1), (True, 0), (False, 1)])
def test_encoder_matches_slow_reference(use_xyz, in_feat):
    torch.manual_seed(0)
    enc = PointNet2Encoder(SMALL, in_feat=in_feat, use_xyz=use_xyz)
    cloud = _cloud(feat=1)
    with torch.no_grad():
        fast = enc(cloud[None])[0]
        xyz, feat = cloud[:, :3], (cloud[:, 3:4] if in_feat else None)
        x1, f1 = _reference_sa(enc.sa1, xyz, feat)
        x2, f2 = _reference_sa(enc.sa2, x1, f1)
        g = torch.cat([x2, f2], 1) if use_xyz else f2
        slow = torch.stack([enc.glob(r) for r in g]).max(0).values
    assert torch.allclose(fast, slow, atol=1e-5)


def test_encoder_is_invariant_to_point_order():
    torch.manual_seed(0)
    enc = PointNet2Encoder(SMALL, in_feat=1)
    cloud = _cloud(n=128, seed=3)
    perm = torch.randperm(128, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        a, b = enc(cloud[None]), enc(cloud[perm][None])
    assert torch.allclose(a, b, atol=1e-5)
    with torch.no_grad():  # and it does depend on the points
        c = enc((cloud * 1.5)[None])
    assert not torch.allclose(a, c, atol=1e-4)


def test_encoder_groups_copies_of_a_cloud_once_and_encodes_each_on_its_own(monkeypatch):
    """Clouds that share their points (not their distance channel) are sampled and grouped once:
    the encodings are bit-identical to grouping every cloud itself, and each still follows its
    own channel."""
    import train.pointnet2 as pn

    torch.manual_seed(0)
    enc = PointNet2Encoder(SMALL, in_feat=1)
    base = [_cloud(seed=s) for s in range(3)]
    g = torch.Generator().manual_seed(2)
    clouds = []
    for k in (0, 1, 0, 2, 0, 1):  # three point sets, six clouds, each with its own distances
        c = base[k].clone()
        c[:, 3] = torch.rand(len(c), generator=g)
        clouds.append(c)
    clouds = torch.stack(clouds)
    rep, inv = pn.distinct_rows(clouds[..., :3])
    assert len(rep) == 3 and torch.equal(clouds[rep[inv], :, :3], clouds[..., :3])
    assert pn.distinct_rows(clouds[[0, 1, 3], :, :3]) is None  # all distinct
    with torch.no_grad():
        shared = enc(clouds)
        monkeypatch.setattr(pn, "distinct_rows", lambda xyz: None)
        alone = enc(clouds)
    assert torch.equal(shared, alone)
    assert not torch.allclose(shared[0], shared[2], atol=1e-4)  # same points, other distances


def test_cvae_shapes_and_invalid_token():
    from train.cvae import INVALID_TOKEN, CvaeConfig, GraspCVAE, condition, encode_condition

    torch.manual_seed(0)
    net = GraspCVAE(SMALL, CvaeConfig(latent=3, hidden=(32,)))
    thumb, index = torch.randn(5, 3) * 0.05, torch.randn(5, 3) * 0.05
    c = condition(thumb, index, "thumb")
    assert c.shape == (5, 6) and (c[:, 3:] == INVALID_TOKEN).all() and torch.equal(c[:, :3], thumb)
    assert (condition(thumb, index, "index")[:, :3] == INVALID_TOKEN).all()
    e = encode_condition(c)
    assert e.shape == (5, 8) and (e[:, 3:6] == 0).all() and (e[:, 6] == 1).all() and (e[:, 7] == 0).all()
    with pytest.raises(ValueError):
        condition(thumb, index, "little")
    feat = net.encode_clouds(_cloud(feat=0)[None, :, :3].expand(5, -1, -1))
    recon, mu, logvar, hand = net(feat, c, torch.zeros(5, 9))
    assert hand is None  # no hand decoder: fingertips only
    assert recon.shape == (5, 9) and mu.shape == logvar.shape == (5, 3)
    s = net.sample(feat, c, 20, torch.Generator().manual_seed(0))
    assert s.shape == (5, 20, 3, 3) and torch.isfinite(s).all()
    # the absent finger's position does not matter once it is the token
    c2 = condition(thumb, index * 7.0, "thumb")
    g = torch.Generator().manual_seed(0)
    assert torch.equal(net.sample(feat, c2, 20, g), s)


@pytest.mark.parametrize("mode", ["thumb", "index", "both"])
def test_relative_cvae_predicts_offsets_from_the_given_fingers(mode):
    """With ``relative`` the decoder's output is added to the mean of the given fingers: a decoder
    that outputs nothing puts every finger there (and at the origin without ``relative``)."""
    from train.cvae import CvaeConfig, GraspCVAE, anchor, condition

    torch.manual_seed(0)
    thumb, index = torch.randn(4, 3) * 0.05, torch.randn(4, 3) * 0.05
    c = condition(thumb, index, mode)
    want = {"thumb": thumb, "index": index, "both": (thumb + index) / 2}[mode]
    assert torch.allclose(anchor(c), want)
    feats = None
    for relative in (True, False):
        net = GraspCVAE(SMALL, CvaeConfig(latent=3, hidden=(32,), relative=relative))
        last = net.decoder[-1]
        torch.nn.init.zeros_(last.weight), torch.nn.init.zeros_(last.bias)
        if feats is None:
            feats = net.encode_clouds(_cloud(feat=0)[None, :, :3].expand(4, -1, -1)).detach()
        s = net.sample(feats, c, 6, torch.Generator().manual_seed(0))
        recon = net(feats, c, torch.zeros(4, 9))[0]
        expect = want[:, None, None].expand(-1, 6, 3, -1) if relative else torch.zeros(4, 6, 3, 3)
        assert torch.allclose(s, expect, atol=1e-7)
        assert torch.allclose(recon.reshape(4, 3, 3), expect[:, 0], atol=1e-7)


def test_lit_cvae_complete_returns_given_fingers():
    from train.lit_cvae import LitCvae

    torch.manual_seed(0)
    m = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32]}, mode="both", lr=1e-3,
                params_hash="x").eval()
    cloud = _cloud(feat=0)[:, :3]
    thumb, index = cloud[:3], cloud[3:6]
    out = m.complete(cloud, thumb, index, 4)
    assert out.shape == (3, 4, 5, 3)
    assert torch.allclose(out[:, :, 0], thumb[:, None].expand(-1, 4, -1))
    assert torch.allclose(out[:, :, 1], index[:, None].expand(-1, 4, -1))


@pytest.mark.parametrize("mode,absent", [("thumb", 1), ("index", 0)])
def test_lit_cvae_predicts_the_absent_finger(mode, absent):
    from train.completion import contact_mask
    from train.cvae import INVALID_TOKEN, predicted_fingers
    from train.lit_cvae import LitCvae

    assert predicted_fingers(mode, True) == (absent, 2, 3, 4) and predicted_fingers(mode, False) == (2, 3, 4)
    assert predicted_fingers("both", True) == (2, 3, 4)
    torch.manual_seed(0)
    cloud = _cloud(feat=0)[:, :3]
    thumb, index = cloud[:3], cloud[3:6]
    on = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32], "predict_absent": True}, mode=mode,
                 lr=1e-3, params_hash="x").eval()
    off = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32]}, mode=mode, lr=1e-3,
                  params_hash="x").eval()
    a, b = on.complete(cloud, thumb, index, 4), off.complete(cloud, thumb, index, 4)
    given = 1 - absent
    assert torch.allclose(a[:, :, given], (thumb, index)[given][:, None].expand(-1, 4, -1))
    assert (a[:, :, absent].abs() < 1.0).all() and (b[:, :, absent] == INVALID_TOKEN).all()
    assert contact_mask(on).all() and contact_mask(off).tolist() == [absent != 0, absent != 1, True, True, True]
    # the predicted absent finger is trained: its target enters the loss
    tips = torch.randn(6, 5, 3) * 0.05
    on.clouds = cloud[None]
    loss = on._step((torch.zeros(6, dtype=torch.long), tips), "train")
    loss.backward()
    assert on.net.decoder[-1].weight.grad.shape[0] == 12


def test_score_variants_see_what_they_should():
    from train.score_net import ScoreNet

    torch.manual_seed(0)
    cloud = _cloud(n=64, seed=2)[None]
    cond = torch.tensor([[0.01, 0.0, 0.02, -0.01, 0.0, 0.03]])
    other_sdf = cloud.clone()
    other_sdf[..., 3] = torch.rand(64, generator=torch.Generator().manual_seed(5))
    shifted = cloud.clone()
    shifted[..., :3] += torch.tensor([0.03, -0.02, 0.01])
    nets = {v: ScoreNet(SMALL, v, (32,)).eval() for v in ("full", "no_sdf", "no_shape", "no_pretrain")}
    with torch.no_grad():
        s = {v: (n(cloud, cond), n(other_sdf, cond), n(shifted, cond)) for v, n in nets.items()}
    assert torch.allclose(s["no_sdf"][0], s["no_sdf"][1])  # blind to the distance channel
    assert not torch.allclose(s["full"][0], s["full"][1])
    assert torch.allclose(s["no_shape"][0], s["no_shape"][2], atol=1e-6)  # blind to where the points are
    assert not torch.allclose(s["full"][0], s["full"][2])
    assert not torch.allclose(s["no_shape"][0], s["no_shape"][1])
    for v in s:
        assert 0.0 <= float(s[v][0]) <= 1.0


def test_checkpoint_errors(tmp_path):
    import lightning as L

    from train.checkpoint import load_model
    from train.lit_score import LitScore

    m = LitScore(encoder=dict(SMALL.__dict__), hidden=[16], variant="full", lr=1e-3, params_hash="abc")
    trainer = L.Trainer(max_epochs=0, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.strategy.connect(m)
    path = tmp_path / "score.ckpt"
    trainer.save_checkpoint(path)
    back = load_model(path, "score", expect_hash="abc")
    cloud, cond = _cloud()[None], torch.zeros(1, 6)
    assert torch.allclose(back.predict(cloud, cond), m.eval().predict(cloud, cond))
    with pytest.raises(StageError, match="expected def"):
        load_model(path, "score", expect_hash="def")
    with pytest.raises(StageError, match="holds a 'score' model"):
        load_model(path, "cvae")
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(StageError, match="not a readable checkpoint"):
        load_model(bad)
    with pytest.raises(StageError, match="not found"):
        load_model(tmp_path / "missing.ckpt")


def test_score_metrics():
    from train.score_metrics import roc_auc, score_metrics

    assert roc_auc(np.array([1, 1, 0, 0], bool), np.array([0.9, 0.8, 0.1, 0.2])) == 1.0
    assert roc_auc(np.array([1, 0], bool), np.array([0.1, 0.9])) == 0.0
    assert roc_auc(np.ones(3, bool), np.arange(3)) is None
    m = score_metrics(np.array([0.0, 0.5, 1.0]), np.array([0.1, 0.4, 0.9]))
    assert m["spearman"] == 1.0 and m["mse"] == pytest.approx(0.01)


def test_environment_distance_and_clearance():
    from pregrasp.geometry.environment_distance import box_distance, ray_clearance

    T = np.eye(4)
    half = np.array([[0.1, 0.1, 0.1]])
    pts = np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 0.0], [0.2, 0.2, 0.0]])
    d = box_distance(pts, T[None], half)
    assert d == pytest.approx([0.2, -0.1, np.hypot(0.1, 0.1)])
    assert box_distance(pts, np.zeros((0, 4, 4)), np.zeros((0, 3))).tolist() == [np.inf] * 3
    dirs = np.array([[-1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    c = ray_clearance(np.array([[0.3, 0, 0], [0.3, 0, 0], [0.0, 0, 0]]), dirs, T[None], half, 1.0)
    assert c == pytest.approx([0.2, 1.0, 0.0])


@pytest.mark.parametrize("mode,absent", [("thumb", 1), ("index", 0)])
def test_cascade_completes_from_the_given_finger_and_the_placed_one_on_the_cloud(mode, absent):
    """The pair generator is conditioned on the given finger as given and on the single-finger
    generator's placement of the other, moved to its nearest cloud point; the completion keeps both."""
    from train.cascade import CascadeGenerator
    from train.lit_cvae import LitCvae

    torch.manual_seed(0)
    cloud = _cloud(feat=0)[:, :3]
    thumb, index = cloud[:3], cloud[3:6]

    def gen(m):
        return LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32], "predict_absent": True},
                       mode=m, lr=1e-3, params_hash="x").eval()

    single, pair = gen(mode), gen("both")
    cas = CascadeGenerator(single, pair)
    assert cas.mode == mode and cas.contacts.all()
    g = torch.Generator().manual_seed(1)
    out = cas.complete(cloud, thumb, index, 4, g)
    assert out.shape == (3, 4, 5, 3)
    given = 1 - absent
    assert torch.allclose(out[:, :, given], (thumb, index)[given][:, None].expand(-1, 4, -1))
    placed = out[:, :, absent].reshape(-1, 3)
    assert torch.cdist(placed, cloud).min(-1).values.max() < 1e-6  # on a cloud point
    first = single.complete(cloud, thumb, index, 4, torch.Generator().manual_seed(1))[:, :, absent].reshape(-1, 3)
    assert torch.equal(placed, cloud[torch.cdist(first, cloud).argmin(-1)])  # the nearest to the first placement
    # the rest is the pair generator's completion from that pair
    g = torch.Generator().manual_seed(1)
    single.complete(cloud, thumb, index, 4, g)  # the same draws as inside the cascade
    t, i = (out[:, :, 0].reshape(-1, 3), out[:, :, 1].reshape(-1, 3))
    assert torch.allclose(pair.complete(cloud, t, i, 1, g)[:, 0].reshape(3, 4, 5, 3), out)
    with pytest.raises(ValueError):
        CascadeGenerator(pair, pair)


def test_opposite_points_lie_across_the_object_from_the_given_finger():
    """On a 10 cm cube's face cloud the second finger lands on the far side from the given one,
    drawn among its points (not one point for all samples); with no point in the cone, the point
    most nearly along the normal. A cascade with ``opposite`` keeps the given finger as given and
    puts the second there; an unknown source is refused naming the field."""
    from pregrasp.errors import ManifestError
    from train.cascade import CascadeGenerator, opposite_points
    from train.completion import CompletionCheck
    from train.lit_cvae import LitCvae

    g = torch.Generator().manual_seed(0)
    cube = torch.rand(900, 3, generator=g) * 0.1 - 0.05
    face = torch.randint(0, 3, (900,), generator=g)
    cube[torch.arange(900), face] = (torch.randint(0, 2, (900,), generator=g) * 0.1 - 0.05).float()
    given = torch.tensor([[0.05, 0.01, 0.0], [0.0, -0.01, -0.05]])
    got = opposite_points(cube, given, 8, generator=g)
    assert (got[0, :, 0] < -0.035).all() and (got[1, :, 2] > 0.035).all()  # the far side (a 25 degree cone)
    assert len({tuple(p.tolist()) for p in got[0]}) > 4  # a draw, not the one best point
    tight = opposite_points(cube, given, 3, cone_deg=0.0, generator=g)  # nothing exactly along the normal
    assert torch.allclose(tight[0, :, 0], torch.full((3,), -0.05)) and (tight[0] == tight[0, :1]).all()

    def gen(m):
        return LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32], "predict_absent": True},
                       mode=m, lr=1e-3, params_hash="x").eval()

    torch.manual_seed(0)
    cas = CascadeGenerator(gen("thumb"), gen("both"), second="opposite")
    out = cas.complete(cube, given, given, 4, torch.Generator().manual_seed(1))
    assert torch.allclose(out[:, :, 0], given[:, None].expand(-1, 4, -1))
    assert (out[0, :, 1, 0] < -0.035).all()  # the index across the cube
    with pytest.raises(ValueError, match="second-finger source"):
        CascadeGenerator(gen("thumb"), gen("both"), second="nearest")
    with pytest.raises(ManifestError, match="cascade_second"):
        CompletionCheck.from_dict({"cascade_second": "nearest"})


@pytest.mark.parametrize("contact_frame", [False, True])
def test_latent_scale_narrows_the_completions_about_the_decoded_mean(contact_frame):
    """A latent scale s decodes s z from the same draw z: 1 is the plain sample, 0 the decoding of
    z = 0 for every sample, and in between the completions lie nearer to that one; the given
    fingers stay as given. ``train.completion_check.latent_scale`` wraps the generators with it,
    and a negative scale is refused naming the field."""
    from pregrasp.errors import ManifestError
    from train.completion import CompletionCheck, generators_for
    from train.latent_scale import ScaledPrior
    from train.lit_cvae import LitCvae

    torch.manual_seed(0)
    cloud = _cloud(feat=0)[:, :3]
    thumb, index = cloud[:3], cloud[3:6]
    gen = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32], "predict_absent": True,
                                                     "contact_frame": contact_frame},
                  mode="thumb", lr=1e-3, params_hash="x").eval()

    def draw(s):
        return gen.complete(cloud, thumb, index, 16, torch.Generator().manual_seed(1), latent_scale=s)

    plain = gen.complete(cloud, thumb, index, 16, torch.Generator().manual_seed(1))
    assert torch.equal(draw(1.0), plain)
    mean = draw(0.0)
    assert torch.allclose(mean, mean[:, :1].expand_as(mean))  # one completion per condition
    spread = {s: (draw(s) - mean).norm(dim=-1).mean().item() for s in (0.25, 0.5, 1.0)}
    assert 0 < spread[0.25] < spread[0.5] < spread[1.0]
    assert torch.allclose(draw(0.5)[:, :, 0], thumb[:, None].expand(-1, 16, -1))
    models = {"thumb": gen}
    assert generators_for(models, CompletionCheck()) is models
    wrapped = generators_for(models, CompletionCheck.from_dict({"latent_scale": 0.5}))["thumb"]
    assert isinstance(wrapped, ScaledPrior) and wrapped.mode == "thumb" and torch.equal(wrapped.contacts, gen.contacts)
    assert torch.equal(wrapped.complete(cloud, thumb, index, 16, torch.Generator().manual_seed(1)), draw(0.5))
    with pytest.raises(ManifestError, match="latent_scale"):
        CompletionCheck.from_dict({"latent_scale": -0.1})


def test_the_generators_hash_leaves_out_how_their_samples_are_drawn():
    """Setting ``train.completion_check.latent_scale`` keeps the saved generators loadable (their
    hash is the same) but changes the labels' hash; any other check key changes both."""
    import copy

    from pregrasp.params import resolve_params
    from train.train_params import stage_hash

    base = resolve_params("params.yaml", "smoke")
    scaled = copy.deepcopy(base)
    scaled["train"]["completion_check"]["latent_scale"] = 0.5
    other = copy.deepcopy(base)
    other["train"]["completion_check"]["candidates"] = 3
    assert stage_hash(scaled, "cvae", upstream="d") == stage_hash(base, "cvae", upstream="d")
    assert stage_hash(scaled, "labels", upstream="c") != stage_hash(base, "labels", upstream="c")
    assert stage_hash(other, "cvae", upstream="d") != stage_hash(base, "cvae", upstream="d")
    only = copy.deepcopy(base)
    only["train"]["completion_check"] = {"latent_scale": 0.5}
    none = copy.deepcopy(base)
    del none["train"]["completion_check"]
    assert stage_hash(only, "cvae", upstream="d") == stage_hash(none, "cvae", upstream="d")


def test_spacing_loss_counts_contacting_pairs_nearer_than_the_margin():
    """A hand-made case: the given thumb and index 5 mm apart cost (15 - 5 mm)^2; the absent
    finger's token is no contact; fingers farther than the margin cost nothing; the gradient
    pushes a near pair apart; and a generator trained with the term logs it."""
    from train.cvae import CvaeConfig, GraspCVAE, condition
    from train.lit_cvae import LitCvae

    net = GraspCVAE(SMALL, CvaeConfig(latent=3, hidden=(32,), spacing_margin_m=0.015))
    thumb, index = torch.zeros(1, 3), torch.tensor([[0.005, 0.0, 0.0]])
    far = torch.tensor([[0.1, 0.0, 0.0, 0.2, 0.0, 0.0, 0.3, 0.0, 0.0]])
    both = net.spacing_loss(far, condition(thumb, index, "both"))
    assert abs(float(both) - 0.010 ** 2) < 1e-9  # float32
    assert float(net.spacing_loss(far, condition(thumb, index, "thumb"))) == 0.0  # the token is no finger
    near = far.clone()
    near[0, 3] = 0.105  # middle and ring 5 mm apart, the given thumb alone
    near.requires_grad_(True)
    cost = net.spacing_loss(near, condition(thumb, index, "thumb"))
    assert abs(float(cost) - 0.010 ** 2) < 1e-9
    cost.backward()
    assert near.grad[0, 0] > 0 and near.grad[0, 3] < 0  # descent moves them apart
    torch.manual_seed(0)
    cloud = _cloud(feat=0)[:, :3]
    m = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32], "spacing_weight": 10.0}, mode="thumb",
                lr=1e-3, params_hash="x")
    m.clouds = cloud[None]
    logged = {}
    m.log = lambda name, value, **_: logged.__setitem__(name, value)
    tips = torch.randn(6, 5, 3) * 0.002  # all five within millimetres: every pair is short
    loss = m._step((torch.zeros(6, dtype=torch.long), tips), "train")
    assert logged["train_spacing"] > 0 and torch.isfinite(loss)
    plain = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32]}, mode="thumb", lr=1e-3,
                    params_hash="x")
    plain.clouds, plain.log = cloud[None], (lambda name, value, **_: logged.__setitem__("plain_" + name, value))
    plain._step((torch.zeros(6, dtype=torch.long), tips), "train")
    assert "plain_train_spacing" not in logged


def test_frame_axis_z_takes_a_one_finger_frame_up_the_object_and_turns_with_it_about_z():
    """With ``frame_axis: z`` a one-finger contact frame on a side of the object has x along the
    object's z whatever the cloud's spread; completions of a cloud and thumb turned about z turn
    with them (the principal axis would not matter there); an unknown axis names the field."""
    import math

    from pregrasp.errors import ManifestError
    from train.contact_frame import contact_frames, principal_axis
    from train.cvae import CvaeConfig
    from train.lit_cvae import LitCvae

    torch.manual_seed(0)
    gen = LitCvae(encoder=SMALL.__dict__ | {}, cvae={"latent": 3, "hidden": [32], "predict_absent": True,
                                                     "contact_frame": True, "frame_axis": "z"},
                  mode="thumb", lr=1e-3, params_hash="x").eval()
    g = torch.Generator().manual_seed(2)
    ball = torch.nn.functional.normalize(torch.randn(256, 3, generator=g), dim=-1) * 0.04
    ball[:, 0] *= 1.5  # an ellipsoid whose principal axis is x
    thumb = ball[(ball[:, 2].abs() + ball[:, 0].abs()).argmin()][None]  # on its equator, on the side
    _, r = contact_frames(ball[None], thumb, None, gen._frame_axis(ball[None]))
    assert abs(float(r[0, 2, 0])) > 0.95  # x along the object's z (on the tangent plane of a 16-point normal)
    _, r = contact_frames(ball[None], thumb, None, principal_axis(ball[None]))
    assert abs(float(r[0, 2, 0])) < 0.5  # (the principal axis: across it)
    a = 0.7
    rz = torch.tensor([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    out = gen.complete(ball, thumb, thumb, 5, torch.Generator().manual_seed(3))
    turned = gen.complete(ball @ rz.T, thumb @ rz.T, thumb @ rz.T, 5, torch.Generator().manual_seed(3))
    assert torch.allclose(turned, out @ rz.T, atol=2e-4)
    with pytest.raises(ManifestError, match="train.cvae.frame_axis"):
        CvaeConfig.from_dict({"frame_axis": "x"})
