"""The planner's parts: graph construction on a known mesh, path ordering, the relocation rule,
deterministic state restore, and the certification checks on constructed cases."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from plan.contact_graph import build_graph, node_queries  # noqa: E402
from plan.paths import all_paths, best_paths  # noqa: E402
from plan.rollout import MODE_ACTIVE, Controls, repair_modes, valid_modes  # noqa: E402
from pregrasp.errors import ManifestError  # noqa: E402
from pregrasp.params import resolve_params  # noqa: E402
from train.cvae import INVALID_TOKEN  # noqa: E402

PARAMS = resolve_params("params.yaml", "smoke")


def _tetra():
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return v[f]


def test_graph_on_a_known_mesh():
    tri = _tetra()  # 4 triangles -> 16 ordered pairs
    q = node_queries(tri, np.random.default_rng(0))
    assert q.shape == (4, 4, 15, 6)
    assert (q[:, :, :5, 3:] == INVALID_TOKEN).all() and (q[:, :, 5:10, :3] == INVALID_TOKEN).all()
    assert (np.abs(q[:, :, 10:]) < 1).all()  # both fingers given
    for i in range(4):  # placements lie in their triangles: thumb in T_i for every j
        n = np.cross(tri[i, 1] - tri[i, 0], tri[i, 2] - tri[i, 0])
        assert np.allclose((q[i, :, 10:, :3] - tri[i, 0]) @ n, 0, atol=1e-12)
    s_c = np.arange(16, dtype=float).reshape(4, 4)  # known scores: keep the top 25 %
    s_n = s_c.T.copy()
    g = build_graph(tri, s_c, s_n, 25.0)
    kept_c = {(i, j) for i in range(4) for j in range(4) if s_c[i, j] >= 12}
    kept_n = {(i, j) for i in range(4) for j in range(4) if s_n[i, j] >= 12}
    assert {tuple(n) for n in g.nodes} == kept_c | kept_n
    assert {tuple(n) for n, c in zip(g.nodes, g.in_vc) if c} == kept_c
    for a, nb in zip(g.nodes, g.adjacency):  # the edge rule: share T1 or T2, self-loop included
        for b in g.nodes[nb]:
            assert a[0] == b[0] or a[1] == b[1]
        others = [tuple(b) for b in g.nodes if (a[0] == b[0] or a[1] == b[1])]
        assert sorted(others) == sorted(tuple(b) for b in g.nodes[nb])
        assert tuple(a) in {tuple(b) for b in g.nodes[nb]}


def test_paths_sorted_high_to_low_and_k_best_exact():
    rng = np.random.default_rng(1)
    tri = np.repeat(_tetra(), 2, axis=0)
    F = len(tri)
    g = build_graph(tri, rng.random((F, F)), rng.random((F, F)), 30.0)
    for n in (1, 2, 3):
        every = all_paths(g, n)
        top = best_paths(g, n, 15)
        assert [s for s, _ in top] == pytest.approx([s for s, _ in every[:15]])
        assert all(a[0] >= b[0] for a, b in zip(every, every[1:]))
        for s, p in top:
            assert g.in_vc[p[0]]
            assert s == pytest.approx(g.s_c[p[0]] + sum(g.s_n[v] for v in p[1:]))
            for u, v in zip(p, p[1:]):
                assert v in g.adjacency[u]


def test_distinct_ends_takes_the_best_path_to_each_end_node():
    rng = np.random.default_rng(2)
    tri = np.repeat(_tetra(), 2, axis=0)
    F = len(tri)
    s_n = np.round(rng.random((F, F)), 1)  # coarse scores: many ties, as when a prior zeroes most nodes
    g = build_graph(tri, np.zeros((F, F)), s_n, 30.0)
    for n in (2, 3):
        every = all_paths(g, n)
        by_end = {}
        for s, p in every:  # sorted high to low, ties by node order: the first per end is its best
            by_end.setdefault(p[-1], (s, p))
        want = sorted(by_end.values(), key=lambda t: (-t[0], t[1]))[:6]
        got = best_paths(g, n, 6, distinct_ends=True)
        assert len({p[-1] for _, p in got}) == len(got) == min(6, len(by_end))
        assert [s for s, _ in got] == pytest.approx([s for s, _ in want])
        for sc, p in got:  # each is a best path to its end (which of several tied ones is free)
            assert sc == pytest.approx(by_end[p[-1]][0])
            assert sc == pytest.approx(g.s_c[p[0]] + sum(g.s_n[v] for v in p[1:]))
        plain = best_paths(g, n, 6)
        assert len({p[-1] for _, p in plain}) < len(plain)  # without the option the ties share an end


def test_first_stage_modes_rank_a_path_by_the_finger_its_first_stage_keeps():
    """Node (0, 1) scores in context only by its index finger (the thumb's triangle is blocked):
    a path that then moves the index leaves its first stage the thumb alone and ranks by that
    mode's score; one that keeps the index ranks by the index's, one that keeps both by s_c."""
    from plan.paths import first_term

    tri = np.repeat(_tetra(), 1, axis=0)
    F = len(tri)
    s_c = np.zeros((F, F))
    s_c[0, 1] = 0.5
    s_mode = np.zeros((F, F, 3))
    s_mode[0, 1] = [0.0, 1.0, 0.5]  # thumb only, index only, both
    s_n = np.full((F, F), 0.1)
    s_n[0, 2] = 0.9  # best by s_n: the index moves to triangle 2
    g = build_graph(tri, s_c, s_n, 100.0, s_mode)
    ix = {tuple(n): i for i, n in enumerate(g.nodes)}
    u = ix[(0, 1)]
    assert first_term(g, u, ix[(0, 2)]) == 0.0  # index moves: the thumb alone
    assert first_term(g, u, ix[(3, 1)]) == 1.0  # thumb moves: the index alone
    assert first_term(g, u, u) == 0.5  # both keep theirs: s_c
    top = {p: sc for sc, p in best_paths(g, 2, len(g.nodes) ** 2)}
    assert top[(u, ix[(0, 2)])] == pytest.approx(0.0 + 0.9) and top[(u, ix[(3, 1)])] == pytest.approx(1.0 + 0.1)
    assert [s for s, _ in best_paths(g, 2, 20)] == pytest.approx([s for s, _ in all_paths(g, 2)[:20]])
    g.vc_threshold = 0.3  # as if V_c's cut lay there: a first stage left the blocked thumb may not start
    ranked = best_paths(g, 2, len(g.nodes) ** 2)
    assert (u, ix[(0, 2)]) not in {p for _, p in ranked} and (u, ix[(3, 1)]) in {p for _, p in ranked}
    assert [(round(s, 9), p) for s, p in ranked] == [(round(s, 9), p) for s, p in all_paths(g, 2)]
    plain = build_graph(tri, s_c, s_n, 100.0)  # without per-mode scores: the paper's s_c(v_1)
    assert {p: sc for sc, p in best_paths(plain, 2, len(g.nodes) ** 2)}[(u, ix[(0, 2)])] == pytest.approx(0.5 + 0.9)


def test_first_stage_gate_refuses_a_blocked_first_stage_and_keeps_the_paper_ranking():
    """With the gate alone, node (0, 1)'s paths keep Eq. 2's s_c(v_1) = 0.5; the one whose first
    stage would keep only the thumb (scored 0 in context) may not start under a V_c cut at 0.3."""
    tri = _tetra()
    F = len(tri)
    s_c = np.zeros((F, F))
    s_c[0, 1] = 0.5
    s_mode = np.zeros((F, F, 3))
    s_mode[0, 1] = [0.0, 1.0, 0.5]
    s_n = np.full((F, F), 0.1)
    s_n[0, 2] = 0.9
    g = build_graph(tri, s_c, s_n, 100.0, s_mode, rank_first_stage=False)
    ix = {tuple(n): i for i, n in enumerate(g.nodes)}
    u = ix[(0, 1)]
    top = {p: sc for sc, p in best_paths(g, 2, len(g.nodes) ** 2)}
    assert top[(u, ix[(0, 2)])] == pytest.approx(0.5 + 0.9) and top[(u, ix[(3, 1)])] == pytest.approx(0.5 + 0.1)
    g.vc_threshold = 0.3
    for n in (2, 3):
        ranked = best_paths(g, n, len(g.nodes) ** 3)
        assert all(p[:2] != (u, ix[(0, 2)]) for _, p in ranked)
        assert any(p[:2] == (u, ix[(3, 1)]) for _, p in ranked)
        assert [(round(s, 9), p) for s, p in ranked] == [(round(s, 9), p) for s, p in all_paths(g, n)]
        for sc, p in ranked:
            assert sc == pytest.approx(g.s_c[p[0]] + sum(g.s_n[v] for v in p[1:]))


def test_relocation_rule():
    pairs = np.array([[0, 1], [0, 2], [3, 2]])  # index moves at stage 2, thumb at stage 3
    m, ok = repair_modes(np.array([2, 2, 2]), pairs)
    assert ok and valid_modes(m, pairs)
    assert not MODE_ACTIVE[m[0]][1]  # index detached before it moves
    assert not MODE_ACTIVE[m[1]][0]  # thumb detached before it moves
    assert not valid_modes(np.array([2, 2, 2]), pairs)
    assert valid_modes(np.array([0, 1, 2]), pairs)


@pytest.fixture(scope="module")
def world():
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from plan.scene import load_scene

    scene = load_scene("food_container", PARAMS)
    return scene, FingertipWorld(scene, FingertipConfig())


def _sim(scene, w, pairs):
    from plan.rollout import PathSimulator

    tri = scene.obj.graph_vertices[scene.obj.graph_faces]
    return PathSimulator(w, tri, np.asarray(pairs), 40)


def _top_face_pairs(scene):
    tri = scene.obj.graph_vertices[scene.obj.graph_faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    side = np.flatnonzero(n[:, 0] > 0.9)
    other = np.flatnonzero(n[:, 0] < -0.9)
    return int(side[0]), int(other[0]), tri, n


def test_continuing_finger_keeps_its_contact_and_replay_is_exact(world):
    scene, w = world
    a, b, tri, n = _top_face_pairs(scene)
    sim = _sim(scene, w, [[a, b], [a, b]])
    knots = np.zeros((2, 2, 3, 3))
    knots[:, 0, :, 0] = -0.02  # thumb pushes -x into the +x face, index +x into the -x face
    knots[:, 1, :, 0] = 0.02
    c = Controls(modes=np.array([2, 2]), bary=np.full((2, 2, 3), 1 / 3), knots=knots)
    r1 = sim.run(c, record=True)
    r2 = sim.run(c, record=True)
    assert np.array_equal(r1.record["object_pose"], r2.record["object_pose"])  # restore is exact
    assert np.array_equal(r1.record["tips"], r2.record["tips"])
    # stage 2 starts where stage 1 left the fingers (no jump), not at the barycentre again
    b0 = int(np.argmax(r1.record["stage"] == 1))
    jump = np.linalg.norm(r1.record["tips"][b0] - r1.record["tips"][b0 - 1], axis=1)
    assert jump.max() < 0.005
    assert r1.record["touching"][b0 - 1].all()


def test_settle_holds_the_last_targets_and_the_final_state_comes_after_it(world):
    from plan.rollout import PathSimulator

    scene, w = world
    a, b, tri, _ = _top_face_pairs(scene)
    knots = np.zeros((2, 2, 3, 3))
    knots[:, 0, :, 0] = -0.02
    knots[:, 1, :, 0] = 0.02
    c = Controls(modes=np.array([2, 2]), bary=np.full((2, 2, 3), 1 / 3), knots=knots)
    plain = _sim(scene, w, [[a, b], [a, b]]).run(c, record=True)
    held = PathSimulator(w, tri, np.array([[a, b], [a, b]]), 40, settle_steps=25).run(c, record=True)
    n = len(plain.record["stage"])
    assert len(held.record["stage"]) == n + 25 and (held.record["stage"][n:] == 1).all()
    np.testing.assert_array_equal(held.record["object_pose"][:n], plain.record["object_pose"])  # same until then
    assert np.isfinite(held.record["targets"][n:]).all()
    assert (held.record["targets"][n:] == held.record["targets"][n - 1]).all()  # the last targets kept
    np.testing.assert_array_equal(held.final_pose, held.record["object_pose"][-1])


def test_certification_flags_telekinesis_and_passes_physics(world):
    from plan.certification import CertificationConfig, certify

    scene, w = world
    a, b, _, _ = _top_face_pairs(scene)
    sim = _sim(scene, w, [[a, b], [a, b]])
    c = Controls(modes=np.array([0, 0]), bary=np.full((2, 2, 3), 1 / 3), knots=np.zeros((2, 2, 3, 3)))
    honest = sim.run(c, record=True)
    cert = certify(honest.record, scene.obj, sim.run(c, record=True).record, CertificationConfig())
    assert cert["no_telekinesis"] and cert["replay_ok"] and cert["penetration_ok"]
    # constructed telekinesis: lift the object by a force on the object itself, no finger touching
    from plan.fingertip_world import contact_summary

    w.sim.unpack(w.initial)
    w.park(0), w.park(1)
    keys = ("object_pose", "object_velocity", "object_angular_velocity", "touching", "pen_tip", "pen_env")
    rec = {k: [] for k in keys}
    for _ in range(30):
        w.obj_body.add_force_torque(np.array([0, 0, 3.0 * scene.obj.mass_kg * 9.81], np.float32),
                                    np.zeros(3, np.float32))
        w.step(np.zeros((2, 3)), np.zeros(2, bool))
        cs = contact_summary(w)
        rec["object_pose"].append(w.object_pose())
        rec["object_velocity"].append(np.asarray(w.obj_body.linear_velocity, float))
        rec["object_angular_velocity"].append(np.asarray(w.obj_body.angular_velocity, float))
        for k in ("touching", "pen_tip", "pen_env"):
            rec[k].append(cs[k])
    rec = {k: np.asarray(v) for k, v in rec.items()}
    bad = certify(rec, scene.obj, None, CertificationConfig())
    assert not bad["no_telekinesis"] and not bad["certified"]
    assert rec["object_pose"][-1][2, 3] > rec["object_pose"][0][2, 3] + 0.01
    # the planner's gate names what failed
    from plan.planner import physical_failure

    assert physical_failure(honest.record, scene, CertificationConfig()) is None
    why = physical_failure(rec, scene, CertificationConfig())
    assert "energy gain" in why and "final speed" in why
    deep = dict(honest.record, pen_env=np.r_[honest.record["pen_env"][:-1], 0.01])
    assert physical_failure(deep, scene, CertificationConfig()) == "penetration 10.0 mm"


def test_a_tip_placed_on_a_point_inside_the_object_starts_clear_of_its_collision_parts(world):
    """The contact graph's decimated mesh cuts inside the collision parts; a tip placed there must
    be moved out (else PhysX pushes it out in one step and kicks the object)."""
    import trimesh

    from plan.fingertip_world import PLACE_CLEARANCE_M, contact_summary

    scene, w = world
    w.sim.unpack(w.initial)
    T = w.object_pose()
    rng = np.random.default_rng(0)
    parts = [trimesh.Trimesh(v, f) for v, f in scene.obj.parts]
    r = w.tip.radius_m
    for j in rng.choice(len(scene.obj.points), 8, replace=False):
        p, n = scene.obj.points[j], scene.obj.normals[j]
        inside = p - 0.01 * n  # 10 mm under the surface, as a decimated face can be
        w.sim.unpack(w.initial)
        w.park(1)
        w.place(0, T[:3, :3] @ inside + T[:3, 3], T[:3, :3] @ n)
        c = (w.tip_positions()[0] - T[:3, 3]) @ T[:3, :3]
        # independent of the placement's own half-space bound: exact distances to the part meshes
        d = min(float(-trimesh.proximity.signed_distance(m, c[None])[0]) for m in parts)
        assert d >= r + 0.4 * PLACE_CLEARANCE_M
        assert d <= r + 0.012  # moved out, not thrown away
        w.step(np.array([c @ T[:3, :3].T + T[:3, 3], [0, 0, 0]]), np.array([True, False]))
        assert contact_summary(w)["pen_tip"] < 1e-3


def test_unknown_scenario_lists_valid_ones():
    from plan.scene import load_scene
    from pregrasp.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="bookshelf"):
        load_scene("no_such_scene", PARAMS)


def test_all_scenarios_load_without_overlap():
    from plan.scene import load_scene
    from pregrasp.manifest.scenario_registry import scenario_names

    names = scenario_names()
    paper = {"bookshelf", "ruler", "keyboard", "cardboard", "plate", "food_container", "spice_rack", "pencil_box"}
    assert paper <= set(names) and all(n in paper or n.startswith(("sanity_", "ladder_")) for n in names)
    for n in names:
        s = load_scene(n, PARAMS)
        v = s.obj.vertices @ s.object_pose[:3, :3].T + s.object_pose[:3, 3]
        assert v[:, 2].min() == pytest.approx(0.0, abs=1e-6)  # resting on its support


def test_object_inside_a_box_is_a_manifest_error(tmp_path):
    from plan.scene import load_scene
    from pregrasp.errors import ManifestError

    p = tmp_path / "bad.yaml"
    p.write_text("id: bad\nobject: food_container\nposition_m: [0, 0, 0]\nrest_on_m: 0.0\nboxes:\n"
                 "  - {name: table, center_m: [0, 0, -0.05], size_m: [1, 1, 0.1]}\n"
                 "  - {name: intruder, center_m: [0, 0, 0.05], size_m: [0.1, 0.1, 0.1]}\n")
    with pytest.raises(ManifestError, match="intruder"):
        load_scene(p, PARAMS)


def test_replay_in_fresh_worlds_is_exact_after_other_rollouts(world):
    """A world that ran other rollouts may drift (PhysX caches survive unpack); two freshly built
    worlds replay the same controls bit for bit, which is what the planner stores and checks."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld

    scene, w = world
    a, b, _, _ = _top_face_pairs(scene)
    rng = np.random.default_rng(3)
    ctrl = Controls(modes=np.array([2, 2]), bary=np.full((2, 2, 3), 1 / 3), knots=0.03 * rng.normal(size=(2, 2, 3, 3)))
    for _ in range(5):  # dirty the shared world
        _sim(scene, w, [[a, b], [a, b]]).run(Controls(modes=np.array([2, 0]), bary=ctrl.bary,
                                                      knots=0.05 * rng.normal(size=(2, 2, 3, 3))))
    runs = [_sim(scene, FingertipWorld(scene, FingertipConfig()), [[a, b], [a, b]]).run(ctrl, record=True)
            for _ in range(2)]
    assert np.array_equal(runs[0].record["object_pose"], runs[1].record["object_pose"])
    assert np.array_equal(runs[0].record["tips"], runs[1].record["tips"])


def _constant_score_model(value: float):
    """A stand-in for a LitScore whose network scores every condition ``value``."""
    import torch

    class Net(torch.nn.Module):
        def score(self, f, c):
            return torch.full((len(c),), value)

    class Model(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.net = Net()

    return Model()


def test_reach_gate_zeroes_only_pairs_wider_than_the_dataset_allows():
    import torch

    from plan.closure_prior import finger_reach
    from plan.score_function import ScoreFunction
    from train.cvae import INVALID_TOKEN

    contacts = np.zeros((3, 5, 3))
    contacts[:, 1, 0] = [0.05, 0.08, 0.10]
    reach = float(finger_reach(contacts, 0.1)[0, 1])  # the thumb-index entry: what the planner gates by
    assert abs(reach - 0.11) < 1e-12
    tok = [INVALID_TOKEN] * 3
    conds = np.array([[0, 0, 0, 0.10, 0, 0], [0, 0, 0, 0.12, 0, 0], [0, 0, 0] + tok, tok + [0.5, 0, 0]])
    feat = torch.zeros(4)
    s = ScoreFunction(_constant_score_model(0.7), 16, reach_m=reach).scores(feat, conds)
    np.testing.assert_allclose(s, [0.7, 0.0, 0.7, 0.7])  # only the 12 cm pair is out of reach
    no_gate = ScoreFunction(_constant_score_model(0.7), 16).scores(feat, conds)
    np.testing.assert_allclose(no_gate, 0.7)  # no gate: unchanged


def test_score_function_multiplies_the_prior_in():
    import torch

    from plan.score_function import ScoreFunction

    conds = np.zeros((3, 6))
    sf = ScoreFunction(_constant_score_model(0.8), 16).with_prior(lambda c, poses=None: np.array([1.0, 0.5, 0.0]))
    np.testing.assert_allclose(sf.scores(torch.zeros(4), conds), [0.8, 0.4, 0.0])
    np.testing.assert_allclose(sf.scores(torch.zeros(4), conds, with_prior=False), 0.8)


def test_normalized_mppi_weights_ignore_the_cost_scale_and_penalties():
    from plan.mppi import MppiConfig, rollout_weights

    J = np.array([-0.21, -0.20, -0.19, -0.18, -0.17, 9.8])  # score differences of hundredths, one invalid
    raw, norm = MppiConfig(temperature=5.0), MppiConfig(temperature=5.0, normalize=True)
    w_raw, w = rollout_weights(J, raw), rollout_weights(J, norm)
    assert np.isclose(w.sum(), 1.0) and np.isclose(w_raw.sum(), 1.0)
    assert w_raw[4] / w_raw[0] > 0.8  # unnormalised: the worst valid rollout weighs nearly as the best
    assert w[4] / w[0] < 0.05 and w[5] < 1e-12  # normalised: the update follows the best rollouts
    assert np.allclose(rollout_weights(3.0 * J + 1.0, norm), w)  # invariant to an affine change of the cost
    assert not np.allclose(rollout_weights(3.0 * J + 1.0, raw), w_raw)


def test_exploding_rollouts_get_no_weight_and_do_not_end_the_plan(monkeypatch):
    """A rollout whose simulation blows up is costed out, never chosen; if all do, there is no best."""
    import types

    import plan.mppi as mppi
    from pregrasp.errors import SimulationError

    class Sim:
        pairs = np.array([[0, 1], [0, 1]])
        tri_normals = np.array([[1.0, 0, 0], [-1.0, 0, 0]])

        def __init__(self, explode_all=False):
            self.explode_all = explode_all

        def run(self, c):
            if self.explode_all or c.knots[0, 0, 0, 0] > 0:  # about half the noise samples
                raise SimulationError("simulation exploded: test")
            return types.SimpleNamespace(cost=float(np.abs(c.knots).sum()))

    monkeypatch.setattr(mppi, "rollout_costs", lambda rolls, *a: np.array([r.cost for r in rolls]))
    scene = types.SimpleNamespace(object_pose=np.eye(4))
    cfg = mppi.MppiConfig(samples=16, iterations=3, press_m=0.0)
    best, cost, hist, elite = mppi.optimize(Sim(), None, scene, cfg, 3, np.random.default_rng(0), keep=5)
    assert best is not None and best.knots[0, 0, 0, 0] <= 0 and cost < mppi.EXPLODED_COST
    costs = [c for c, _ in elite]
    assert len(elite) == 5 and costs == sorted(costs) and elite[0] == (cost, best)  # the cheapest first
    assert all(ctrl.knots[0, 0, 0, 0] <= 0 for _, ctrl in elite)  # only rollouts that ran
    exploded = hist >= mppi.EXPLODED_COST
    assert 0 < exploded.mean() < 1
    w = mppi.rollout_weights(hist[0], cfg)
    assert w[exploded[0]].max() < 1e-100  # no weight on the exploded samples
    best, cost, _, elite = mppi.optimize(Sim(explode_all=True), None, scene, cfg, 3, np.random.default_rng(0))
    assert best is None and cost == np.inf and elite == []


def test_mppi_cost_charges_lost_stages_and_final_speed():
    import types

    import torch

    from plan.mppi import MppiConfig, rollout_costs
    from plan.rollout import Rollout

    class Fn:
        def clouds(self, pts, poses, bp, bh):
            return np.zeros((len(poses), 4, 4))

        def features(self, clouds):
            return torch.zeros(len(clouds), 2)

        def scores(self, feat, conds, poses=None):
            return np.full(len(conds), 0.6)

    def roll(lost, speed):
        return Rollout(stage_poses=np.stack([np.eye(4)] * 2), stage_contacts=np.zeros((2, 2, 3)),
                       final_pose=np.eye(4), final_contacts=np.zeros((2, 3)), final_active=np.ones(2, bool),
                       lost=lost, final_speed=speed)

    scene = types.SimpleNamespace(obj=types.SimpleNamespace(points=np.zeros((4, 3))), box_poses=np.zeros((0, 4, 4)),
                                  box_half_extents=np.zeros((0, 3)))
    J = rollout_costs([roll(0, 0.0), roll(1, 0.0), roll(0, 0.2)], Fn(), scene,
                      MppiConfig(lost_penalty=0.5, speed_penalty=2.0))
    np.testing.assert_allclose(J, [-0.6, -0.1, -0.2])


def test_mppi_cost_encodes_each_distinct_pose_once_with_the_same_costs():
    import types

    import torch

    from plan.mppi import MppiConfig, rollout_costs
    from plan.rollout import Rollout

    class Fn:
        encoded = 0

        def clouds(self, pts, poses, bp, bh):
            return np.stack([np.full((4, 4), T[0, 3]) for T in poses])

        def features(self, clouds):
            Fn.encoded += len(clouds)
            return torch.as_tensor(np.asarray(clouds)[:, :1, 0])

        def scores(self, feat, conds, poses=None):
            return feat[:, 0].double().numpy() + conds[:, 0]

    def shifted(x):
        T = np.eye(4)
        T[0, 3] = x
        return T

    def roll(mid, end, c):
        return Rollout(stage_poses=np.stack([np.eye(4), shifted(mid)]), stage_contacts=np.full((2, 2, 3), c),
                       final_pose=shifted(end), final_contacts=np.full((2, 3), c), final_active=np.ones(2, bool),
                       lost=0)

    scene = types.SimpleNamespace(obj=types.SimpleNamespace(points=np.zeros((4, 3))), box_poses=np.zeros((0, 4, 4)),
                                  box_half_extents=np.zeros((0, 3)))
    rolls = [roll(0.1, 0.2, 0.0), roll(0.1, 0.3, 1.0), roll(0.4, 0.4, 2.0)]
    J = rollout_costs(rolls, Fn(), scene, MppiConfig(lost_penalty=0.5, speed_penalty=0.0))
    # score of a state = its pose's x shift + the condition's first number; cost = -mean over 3 states
    np.testing.assert_allclose(J, [-(0.0 + 0.1 + 0.2) / 3, -(0.0 + 0.1 + 0.3) / 3 - 1.0, -(0.0 + 0.4 + 0.4) / 3 - 2.0],
                               rtol=1e-6)
    assert Fn.encoded == 5  # identity, 0.1, 0.2, 0.3, 0.4: not 9


def test_drag_noise_is_one_ramped_offset_per_stage_and_finger():
    from plan.mppi import drag_noise

    d = drag_noise(np.random.default_rng(0), 200, 2, 7, 0.08)
    assert d.shape == (200, 2, 2, 7, 3)
    np.testing.assert_allclose(d[..., 0, :], 0.0)  # none at the stage's first knot
    np.testing.assert_allclose(d[..., 3, :], d[..., 6, :] / 2)  # a straight ramp to the last knot
    last = d[..., -1, :].reshape(-1, 3)
    assert 0.07 < last.std() < 0.09  # the drag's spread at the last knot is drag_m
    # independent between stages and fingers
    assert abs(np.corrcoef(d[:, 0, 0, -1, 0], d[:, 1, 0, -1, 0])[0, 1]) < 0.2
    assert abs(np.corrcoef(d[:, 0, 0, -1, 0], d[:, 0, 1, -1, 0])[0, 1]) < 0.2


def test_fingertip_speed_cap_holds_a_tip_pushed_at_a_far_target(world):
    from plan.fingertip_world import FingertipConfig, FingertipWorld

    scene, _ = world
    speeds = {}
    for cap in (None, 0.3):
        w = FingertipWorld(scene, FingertipConfig(max_speed_m_s=cap))
        w.place(0, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))  # 1 m above the container
        top = 0.0
        for _ in range(60):  # pushed at 20 N (the cap) towards a point 1 m away, nothing in between
            w.step(np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), np.array([True, False]))
            top = max(top, float(np.linalg.norm(w.bodies[0].linear_velocity)))
        speeds[cap] = top
    assert speeds[None] > 1.0  # uncapped, the tip runs away (m/s)
    assert speeds[0.3] <= 0.3 + 1e-3


def test_the_speed_limit_leaves_a_tip_in_contact_its_full_force():
    """The bookshelf's 1.5 kg book, the index on its top 1 cm behind the front edge, pulled out and
    pressed down (about 12 N and 16 N): the book tips forward about its front edge. The tip's
    0.5 m/s limit must not cap the force: PhysX's own velocity cap let a 30 g tip pass at most
    3.75 N per step, and the book stayed upright. Pressed at a third of that, it stays."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from plan.scene import load_scene

    scene = load_scene("bookshelf", PARAMS)
    cfg = FingertipConfig.from_dict(PARAMS["plan"]["fingertip"])
    assert cfg.max_speed_m_s == 0.5
    tilt = {}
    for scale in (1.0, 1 / 3):
        w = FingertipWorld(scene, cfg)
        T0 = w.object_pose()
        w.place(1, T0[:3, 3] + np.array([0.0, -0.19, 0.2]), np.array([0.0, 0.0, 1.0]))  # on the top face
        target = w.tip_positions()[1] + scale * np.array([0.0, -0.26, -0.36])
        for _ in range(100):
            w.step(np.array([[0.0, 0.0, 10.0], target]), np.array([False, True]))
        R = T0[:3, :3].T @ w.object_pose()[:3, :3]
        tilt[scale] = float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
    assert tilt[1.0] > 10.0, tilt
    assert tilt[1 / 3] < 0.5, tilt


def test_fingertip_push_is_the_pd_law_of_the_state_before_the_step(world):
    """The scalar force code gives what ``-k (p - target) - c v``, capped, gives on the float32
    arrays PhysX returns, bit for bit; an inactive finger gets no force."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld

    scene, _ = world
    cfg = FingertipConfig()
    w = FingertipWorld(scene, cfg)
    g = np.random.default_rng(3)
    for i in (0, 1):
        w.place(i, np.array([0.3 * i, 0.5, 1.0]), np.array([0.0, 0.0, 1.0]))  # in free space above the scene
    capped = 0
    for _ in range(40):
        targets = np.array(w.tip_positions()) + g.normal(scale=0.2, size=(2, 3))
        active = g.random(2) < 0.8
        p = np.stack([b.entity_pose.p for b in w.bodies])
        v = np.stack([b.linear_velocity for b in w.bodies])
        want = -cfg.k_N_per_m * (p - targets) - cfg.damping_N_s_per_m * v
        norm = np.sqrt((want * want).sum(1, keepdims=True))
        capped += int((norm > cfg.force_cap_N).sum())
        want = np.where(norm > cfg.force_cap_N, want * (cfg.force_cap_N / norm), want).astype(np.float32)
        want[~active] = 0.0
        w.step(targets, active)
        np.testing.assert_array_equal(w.applied_forces(), want.astype(np.float64))
    assert capped > 0  # both branches ran


def test_the_step_loop_guards_every_tenth_step_from_the_packed_state(world):
    """Tip positions read from the packed state are the poses' own; a fingertip gone non-finite
    raises within the guard's interval, naming it, with the step count of the state checked."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from pregrasp.errors import SimulationError

    scene, _ = world
    w = FingertipWorld(scene, FingertipConfig())
    assert w._guard is not None  # the fingertip world holds rigid bodies only
    for i in (0, 1):
        w.place(i, np.array([0.3 * i, 0.5, 1.0]), np.array([0.0, 0.0, 1.0]))
    targets = (w.tip_positions() + 0.01).tolist()
    w.steps([targets] * 7, [True, True])
    assert w.tip_positions().tolist() == [b.entity_pose.p.tolist() for b in w.bodies]
    every = w.sim.cfg.guard_interval_steps
    w.bodies[1].set_linear_velocity(np.array([np.nan, 0.0, 0.0], np.float32))
    start = w.sim.steps_taken
    with pytest.raises(SimulationError, match="object 'index' has a non-finite") as err:
        w.steps([targets] * (2 * every), [True, False])
    assert f"after {start + every - start % every} steps" in str(err.value)


@pytest.mark.parametrize("frame", ["world", "object"])
def test_a_later_stage_s_offsets_turn_with_the_object_in_the_object_knot_frame(world, frame):
    """The first stage's targets are the same in both frames; in the second, ``object`` turns the
    offsets by the object's rotation since the start, ``world`` leaves them as they are."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from plan.rollout import PathSimulator, knot_offsets

    scene, _ = world
    a, b, tri, _ = _top_face_pairs(scene)
    w = FingertipWorld(scene, FingertipConfig())
    knots = np.random.default_rng(2).normal(scale=0.03, size=(2, 2, 3, 3))
    c = Controls(modes=np.array([2, 2]), bary=np.full((2, 2, 3), 1 / 3), knots=knots)
    # the heavy container hardly turns under a fingertip: the pose read after the start is turned
    # by 30 degrees about z instead (the targets' arithmetic is what is tested, not the physics)
    turned = np.eye(4)
    turned[:2, :2] = [[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]]
    true_pose, reads = w.object_pose, []

    def object_pose():
        reads.append(1)
        return true_pose() if len(reads) == 1 else turned @ true_pose()

    w.object_pose = object_pose
    sim = PathSimulator(w, tri, np.array([[a, b], [a, b]]), 50, knot_frame=frame)
    r = sim.run(c, record=True)
    tg = r.record["targets"]
    R = r.stage_poses[1][:3, :3] @ r.stage_poses[0][:3, :3].T
    assert np.abs(R - np.eye(3)).max() > 0.4
    for stage, turn in ((0, np.eye(3)), (1, R if frame == "object" else np.eye(3))):
        steps = np.flatnonzero(r.record["stage"] == stage)[:50]
        off = knot_offsets(knots[stage], 50)
        np.testing.assert_allclose(tg[steps] - tg[steps[:1]], (off - off[:1]) @ turn.T, rtol=0, atol=1e-12)
    with pytest.raises(ManifestError, match="plan.knot_frame"):
        PathSimulator(w, tri, np.array([[a, b]]), 50, knot_frame="body")


def test_a_given_path_is_checked_against_the_mesh():
    from plan.cli import parse_path
    from plan.planner import given_path

    assert given_path(None, 40) is None
    assert given_path(parse_path("10:31,10:31,10:10"), 40).tolist() == [[10, 31], [10, 31], [10, 10]]
    for bad in ([[1, 2, 3]], [], [[0, 40]], [[-1, 2]], "10:31", [["a", 1]]):
        with pytest.raises(ManifestError, match="plan.path"):
            given_path(bad, 40)
    with pytest.raises(ManifestError, match="--path"):
        parse_path("10-31")


def test_the_planner_tries_a_given_path_alone_without_a_graph(monkeypatch, world):
    import types

    import plan.planner as planner

    scene, _ = world
    F = len(scene.obj.graph_faces)
    monkeypatch.setattr(planner, "scene_score", lambda *a, **k: None)
    monkeypatch.setattr(planner, "scene_graph", lambda *a, **k: pytest.fail("the graph was built"))
    seen = {}

    def fake_optimize(sim, *a, **k):
        seen["pairs"] = sim.pairs.tolist()
        seen["frame"] = sim.knot_frame
        return None, np.inf, np.zeros((1, 1)), []

    monkeypatch.setattr(planner, "optimize", fake_optimize)
    monkeypatch.setattr(planner, "hand_motion", lambda *a: None)
    params = {**PARAMS, "plan": {**PARAMS["plan"], "path": [[0, F - 1], [0, 1]], "knot_frame": "object",
                                 "rollout_processes": 1, "budget_paths": 5}}
    models = types.SimpleNamespace(score=types.SimpleNamespace(model=types.SimpleNamespace(net=None)))
    r = planner.plan_scene(scene, models, params, 0)
    assert seen == {"pairs": [[0, F - 1], [0, 1]], "frame": "object"}
    assert len(r.outcomes) == 1 and r.outcomes[0].path_score is None and r.outcomes[0].path == ()
    assert r.graph_stats["given_path"] == [[0, F - 1], [0, 1]] and r.n_path == 1 and not r.success


def test_the_spice_rack_s_triangles_list_the_top_clear_and_the_back_blocked(capsys):
    from plan.cli import _triangles
    from plan.scene import load_scene
    from plan.scene_triangles import scene_triangles

    rows = scene_triangles(load_scene("spice_rack", PARAMS), 0.01)
    assert [r["id"] for r in rows] == list(range(len(rows))) and len(rows) >= 30
    n = np.array([r["normal"] for r in rows])
    clear = np.array([r["clear"] for r in rows])
    assert clear[n[:, 2] > 0.9].all()  # the top: 3 cm below the shelf above, room for a tip
    assert not clear[n[:, 1] > 0.9].any()  # the back: 5 mm from the wall
    assert clear[n[:, 1] < -0.9].all() and not clear[n[:, 2] < -0.9].any()  # the front, the bottom
    import types

    _triangles(types.SimpleNamespace(params="params.yaml", profile="smoke", scenario="spice_rack", json=False))
    out = capsys.readouterr().out
    assert out.count("blocked") == int((~clear).sum()) and "spice_rack:" in out


def test_point_box_distance_is_box_distance_of_one_point():
    from pregrasp.geometry.environment_distance import box_distance, point_box_distance
    from pregrasp.manifest.scenario_manifest import rpy_matrix

    g = np.random.default_rng(5)
    P = np.tile(np.eye(4), (4, 1, 1))
    P[:, :3, 3] = g.normal(scale=0.1, size=(4, 3))
    H = g.uniform(0.01, 0.1, size=(4, 3))
    H[2] = 0.0  # padding: ignored by both
    x = g.normal(scale=0.15, size=(500, 3))
    want = box_distance(x, P, H)
    assert (want < 0).any() and (want > 0).any()
    assert [point_box_distance(p, P, H) for p in x] == want.tolist()  # axis-aligned: bit for bit
    P[:, :3, :3] = [rpy_matrix(a) for a in g.uniform(-90, 90, size=(4, 3))]
    np.testing.assert_allclose([point_box_distance(p, P, H) for p in x], box_distance(x, P, H), rtol=0, atol=1e-15)
    assert point_box_distance(x[0], P[:0], H[:0]) == np.inf


def test_a_finger_whose_placement_lies_inside_an_obstacle_stays_detached(world):
    """The container stands on the table: a fingertip on its bottom face would be inside the
    table, so the stage runs without it and counts as lost; a side face is fine."""
    scene, w = world
    a, _, tri, n = _top_face_pairs(scene)
    R = scene.object_pose[:3, :3]
    bottom = int(np.flatnonzero((n @ R.T)[:, 2] < -0.9)[0])
    c = Controls(modes=np.array([2]), bary=np.full((1, 2, 3), 1 / 3), knots=np.zeros((1, 2, 3, 3)))
    r = _sim(scene, w, [[bottom, a]]).run(c, record=True)
    assert r.blocked == 1 and r.lost >= 1
    assert not r.record["active"][:, 0].any() and r.record["active"][:, 1].all()
    assert np.all(r.stage_contacts[0, 0] == INVALID_TOKEN)
    free = _sim(scene, w, [[a, a]]).run(c, record=True)
    assert free.blocked == 0 and free.record["active"].all()
    from plan.run_output import rollout_losses  # what a run's metrics say of each path's rollout
    assert rollout_losses(r) == {"lost_stages": r.lost, "blocked": 1}
    assert rollout_losses(free) == {"lost_stages": free.lost, "blocked": 0} and rollout_losses(None) == {}


def test_a_run_reports_how_far_each_path_moved_the_object(world):
    """``object_motion`` against a constructed move (5 cm, a quarter turn) and a simulated push:
    the recorded first and last poses give the same displacement."""
    from types import SimpleNamespace

    from plan.run_output import object_motion
    from pregrasp.manifest.scenario_manifest import rpy_matrix

    T0, T1 = np.eye(4), np.eye(4)
    T1[:3, :3], T1[:3, 3] = rpy_matrix([0.0, 0.0, 90.0]), [0.03, 0.04, 0.0]
    got = object_motion(SimpleNamespace(stage_poses=np.stack([T0, T0]), final_pose=T1))
    assert got == {"object_moved_m": 0.05, "object_turned_deg": 90.0}
    assert object_motion(None) == {}
    scene, w = world
    a, _, tri, n = _top_face_pairs(scene)
    knots = np.zeros((1, 2, 3, 3))
    knots[0, 0, :, 0] = -0.3  # the thumb pushes -x into the +x face, hard
    r = _sim(scene, w, [[a, a]]).run(Controls(modes=np.array([0]), bary=np.full((1, 2, 3), 1 / 3), knots=knots),
                                     record=True)
    pose = r.record["object_pose"]
    m = object_motion(r)
    assert m["object_moved_m"] > 0.05 and m["object_turned_deg"] > 5.0  # the push moved it
    assert m["object_moved_m"] == pytest.approx(np.linalg.norm(pose[-1][:3, 3] - pose[0][:3, 3]), abs=1e-3)


def test_graph_queries_with_a_fingertip_inside_an_obstacle_are_blocked(world):
    """Placements on the container's bottom face (on the table) are blocked, the top's are clear;
    a query is clear only when each finger it gives is."""
    from plan.contact_graph import PLACEMENTS, placements_clear, query_clear, sample_in_triangles
    from plan.rollout import BLOCKED_OVERLAP_M

    scene, _ = world
    tri = scene.obj.graph_vertices[scene.obj.graph_faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n_w = (n / np.linalg.norm(n, axis=1, keepdims=True)) @ scene.object_pose[:3, :3].T
    pts, _ = sample_in_triangles(tri, PLACEMENTS, np.random.default_rng(0))
    clear = placements_clear(tri, pts, scene.object_pose, scene.boxes, 0.01, BLOCKED_OVERLAP_M)
    assert not clear[n_w[:, 2] < -0.9].any() and clear[n_w[:, 2] > 0.9].all()
    assert placements_clear(tri, pts, scene.object_pose, [], 0.01, BLOCKED_OVERLAP_M).all()
    q = query_clear(clear)
    bottom, top = int(np.flatnonzero(n_w[:, 2] < -0.9)[0]), int(np.flatnonzero(n_w[:, 2] > 0.9)[0])
    assert q.shape == (len(tri), len(tri), 3 * PLACEMENTS)
    assert not q[bottom, top, :PLACEMENTS].any() and q[bottom, top, PLACEMENTS:2 * PLACEMENTS].all()
    assert not q[bottom, top, 2 * PLACEMENTS:].any() and q[top, top].all()


@pytest.mark.parametrize("tip_mu, slides", [(None, False), (1.0, True)])
def test_a_pad_pressing_on_a_flat_sheet_drags_it_only_when_it_grips_more_than_the_table(tip_mu, slides):
    """Cardboard on a table: a pad pressed down and pulled towards the edge. With the pads at the
    object's own mu the table always holds harder than the pad pulls (mu N < mu (N + m g))."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from plan.scene import load_scene

    scene = load_scene("cardboard", PARAMS)
    T0 = scene.object_pose
    w = FingertipWorld(scene, FingertipConfig(max_speed_m_s=0.5, friction_mu=tip_mu))
    top = scene.obj.vertices[:, 2].max()
    p = T0[:3, :3] @ np.array([scene.obj.vertices[:, 0].min() + 0.04, 0.0, top]) + T0[:3, 3]
    w.place(1, p, np.array([0.0, 0.0, 1.0]))
    for t in range(100):  # 0.4 s: pressed 4 cm down, the target drawn 8 cm towards the edge (+x)
        w.step(np.stack([p, p + [0.08 * min(1.0, t / 50), 0.0, -0.04]]), np.array([False, True]))
    moved = float(w.object_pose()[0, 3] - T0[0, 3])
    assert (moved > 0.02) if slides else (abs(moved) < 1e-3)


def test_untouched_energy_is_the_centre_of_mass_s_not_the_frame_origin_s():
    """An object turning about its centre of mass at rest gains no potential energy, however far
    its frame's origin sits from it (a YCB mesh's origin is at the bottom of the upright object);
    lifting the centre of mass does gain it."""
    from plan.certification import energy_gain_untouched

    com = np.array([0.1, 0.0, 0.0])  # 10 cm from the origin, as on a cracker box lying down
    centre = np.array([0.0, 0.0, 0.05])
    poses = np.repeat(np.eye(4)[None], 20, 0)
    for k, a in enumerate(np.radians(np.linspace(0.0, 2.0, 20))):
        c, s = np.cos(a), np.sin(a)
        poses[k, :3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]  # about y: the origin rises 3.5 mm at 2 degrees
        poses[k, :3, 3] = centre - poses[k, :3, :3] @ com
    still, free = np.zeros((20, 3)), np.zeros((20, 2), bool)
    I = np.eye(3) * 1e-3
    assert energy_gain_untouched(0.4, I, poses, still, still, free) > 1e-4  # the origin would fail the bound
    assert energy_gain_untouched(0.4, I, poses, still, still, free, com_local=com) < 1e-9
    lifted = poses.copy()
    lifted[:, 2, 3] += np.linspace(0.0, 0.002, 20)
    assert energy_gain_untouched(0.4, I, lifted, still, still, free, com_local=com) > 0.4 * 9.81 * 0.002 / 20 * 0.9


def test_a_fingertip_slides_the_ladder_box_over_the_edge_and_the_trajectory_certifies():
    """The ladder scene's pregrasp is within the fingertip physics: the index pushing the lying
    cracker box's end face towards the edge (its target ramped to 10 cm ahead over one stage, a
    push of at most 5 N) slides it 2.5-5 cm, after which it rests with more than 2 cm overhanging, and the trajectory
    passes the physical checks. (Measured with the paper models: from the index then put on
    its top by the edge, 20 of 20 completions pass; the planner's search does not find it.)"""
    from plan.certification import CertificationConfig
    from plan.contact_graph import triangle_normals
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from plan.planner import physical_failure
    from plan.rollout import Controls, PathSimulator
    from plan.scene import load_scene

    scene = load_scene("ladder_cracker_box_edge", PARAMS)
    T0 = scene.object_pose
    tri = scene.obj.graph_vertices[scene.obj.graph_faces]
    n = triangle_normals(tri) @ T0[:3, :3].T
    c = tri.mean(1) @ T0[:3, :3].T + T0[:3, 3]
    end = min(np.flatnonzero(n[:, 0] < -0.9), key=lambda i: abs(c[i, 1]))  # the face away from the edge
    top = max(np.flatnonzero(n[:, 2] > 0.9), key=lambda i: c[i, 0])
    pc = PARAMS["plan"]
    sim = PathSimulator(FingertipWorld(scene, FingertipConfig.from_dict(pc.get("fingertip"))), tri,
                        np.array([[top, end], [top, end]]), int(pc["steps_per_stage"]), int(pc.get("settle_steps", 0)))
    K = int(pc["knots"])
    knots = np.zeros((2, 2, K, 3))
    knots[0, 1, :, 0] = np.linspace(0.0, 0.10, K)  # the index pushes along +x
    r = sim.run(Controls(modes=np.array([1, 0]), bary=np.full((2, 2, 3), 1 / 3), knots=knots), record=True)
    slid = r.final_pose[0, 3] - T0[0, 3]
    assert 0.025 < slid < 0.05, slid
    assert abs(r.final_pose[2, 3] - T0[2, 3]) < 2e-3  # still lying on the table, not tipped off
    assert physical_failure(r.record, scene, CertificationConfig.from_dict(pc.get("certification"))) is None


def test_verified_choice_takes_the_rollout_that_completes_and_reports_a_fresh_draw(monkeypatch):
    """With several candidate rollouts the one whose selection draw completes best is chosen (the
    cheapest among equals), and the path reports the completion draw of the report's own seed,
    made on the chosen rollout's own simulation (each candidate is simulated once)."""
    import plan.planner as planner

    sims, calls = [], []

    def simulate(scene, params, controls, new_sim, ccfg):
        sims.append(controls)
        return {"r_suc": 0.0, "final_mode": None, "controls": controls, "rollout": object(),
                **({"exploded": "NaN"} if controls == exploding else {})}

    def complete(scene, models, params, sim, seed, sf=None):
        calls.append((sim["controls"], seed))
        rate = rates[sim["controls"]]
        return {**sim, "r_suc": rate if seed != 3 else rate / 5, "final_mode": "both"}

    monkeypatch.setattr(planner, "simulated_rollout", simulate)
    monkeypatch.setattr(planner, "completed_rollout", complete)
    rates, exploding = {"a": 0.0, "b": 0.5, "c": 0.5}, None
    elite = [(-0.3, "a"), (-0.2, "b"), (-0.1, "c")]
    out = planner.best_verified(None, None, {}, elite, 3, None, None)
    assert out["controls"] == "b" and out["cost"] == -0.2  # b and c tie: the cheaper
    assert out["r_suc"] == 0.1  # the report's draw (seed 3), not the selection's 0.5
    assert calls[-1] == ("b", 3) and all(s != 3 for _, s in calls[:-1])
    assert sims == ["a", "b", "c"]  # the report's draw reuses b's simulation
    assert [v["r_select"] for v in out["verified"]] == [0.0, 0.5, 0.5]
    calls.clear(), sims.clear()
    out = planner.best_verified(None, None, {}, elite[:1], 3, None, None)  # one candidate: the paper's
    assert calls == [("a", 3)] and sims == ["a"] and out["r_suc"] == 0.0 and "verified" not in out
    calls.clear()
    rates, exploding = {"a": 0.0, "b": 0.0, "c": 0.0}, "b"
    out = planner.best_verified(None, None, {}, elite, 3, None, None)  # nothing completes: the cheapest
    assert out["controls"] == "a" and out["r_suc"] == 0.0 and out["cost"] == -0.3
    assert [v.get("exploded") for v in out["verified"]] == [None, "NaN", None]  # the log says why
    assert calls[-1] == ("a", 3)  # with the report's seed: the draw one candidate would get


def test_a_last_placement_is_tried_only_where_the_own_contacts_complete_nothing_and_reports_a_fresh_draw(
        monkeypatch):
    """plan.final_placement: off (0) or with an own completion that works, the path's own draw
    stands; else the candidates are completed with selection seeds apart from the path's, the
    best is chosen (the best-scored among equals) and completed again with the path's seed."""
    import types

    import plan.final_placement as fp
    import plan.planner as planner

    calls = []
    own = {"feas": np.zeros(4, bool)}

    def complete_own(scene, models, roll, n, seed, params, restarts, cell=None):
        return "thumb", np.zeros((n, 5, 3)), own["feas"], None, {"spacing": n}

    def complete_at(scene, models, c, a, T, n, seed, params, restarts, cell=None):
        calls.append((int(c[0, 0]), seed))
        rate = {0: 0.0, 1: 0.5, 2: 0.5}[int(c[0, 0])] * (0.5 if seed == 9 else 1.0)
        return "both", np.zeros((n, 5, 3)), np.arange(n) < rate * n, None, {}

    conds = np.zeros((3, 2, 3))
    conds[:, 0, 0] = [0, 1, 2]
    monkeypatch.setattr(planner, "complete_in_scene", complete_own)
    monkeypatch.setattr(planner, "complete_at", complete_at)
    monkeypatch.setattr(planner, "scene_cell", lambda *a: None)
    monkeypatch.setattr(fp, "placement_candidates", lambda *a: (conds, np.ones((3, 2), bool)))
    models = types.SimpleNamespace(reach=None, cvae={"both": None, "thumb": None})
    monkeypatch.setattr(planner, "contact_mask", lambda g: np.ones(5, bool))
    roll = types.SimpleNamespace(final_pose=np.eye(4), final_contacts=np.zeros((2, 3)), final_active=np.ones(2, bool))
    sim = {"r_suc": 0.0, "final_mode": None, "controls": "a", "rollout": roll}
    params = {"plan": {"completions": 4, "check_restarts": 1, "final_placement": 3}}
    out = planner.completed_rollout(None, models, params, sim, 9, sf=object())
    assert out["r_suc"] == 0.25 and out["final_mode"] == "both"  # the report's draw, not the selection's 0.5
    assert out["placement"]["chosen"] == 1 and [c["r_select"] for c in out["placement"]["candidates"]] == [0, .5, .5]
    assert calls[-1] == (1, 9) and all(s != 9 for _, s in calls[:-1])
    for p, feas in ((dict(params["plan"], final_placement=0), np.zeros(4, bool)), (params["plan"], np.ones(4, bool))):
        calls.clear()
        own["feas"] = feas
        out = planner.completed_rollout(None, models, {"plan": p}, sim, 9, sf=object())
        assert calls == [] and "placement" not in out and out["r_suc"] == feas.mean()


def test_a_rollout_that_fails_the_physical_checks_is_never_completed(monkeypatch):
    import plan.planner as planner

    monkeypatch.setattr(planner, "complete_in_scene", lambda *a, **k: pytest.fail("completed a rejected rollout"))
    for sim in ({"r_suc": 0.0, "final_mode": None, "exploded": "NaN"},
                {"r_suc": 0.0, "final_mode": None, "controls": "a", "rollout": object(), "rejected": "telekinesis"}):
        assert planner.completed_rollout(None, None, {"plan": {}}, sim, 0) == sim


def test_the_planner_s_completion_check_overrides_only_its_own_keys():
    import pytest

    from plan.planner import plan_completion_check
    from pregrasp.errors import ManifestError

    params = {"train": {"completion_check": {"candidates": 16, "exposed": True}}, "plan": {}}
    assert plan_completion_check(params) == plan_completion_check({**params, "plan": {"completion_check": None}})
    c = plan_completion_check({**params, "plan": {"completion_check": {"refine": True}}})
    assert c.refine and c.candidates == 16 and c.exposed  # the rest is train's
    assert not plan_completion_check(params).refine
    for bad in ({"refin": True}, True):  # named as the planner's field, not train's
        with pytest.raises(ManifestError, match="plan.completion_check"):
            plan_completion_check({**params, "plan": {"completion_check": bad}})


def test_the_worker_model_cache_reloads_for_another_completion_check_and_keeps_one_thread(monkeypatch):
    import torch

    import plan.cli
    from plan import stage

    loads = []
    monkeypatch.setattr(plan.cli, "load_models", lambda params, m, d: loads.append(params) or len(loads))
    monkeypatch.setattr(stage, "_MODELS", {})
    params = {"train": {"completion_check": {"candidates": 16}}, "plan": {"score_variant": "full"}}
    cascade = {**params, "plan": {**params["plan"], "completion_check": {"cascade": True}}}
    before = torch.get_num_threads()
    try:
        assert stage._models(params, "M", "D") == stage._models(params, "M", "D") == 1  # cached
        torch.set_num_threads(2)  # as a serial executor leaves it after a map
        assert stage._models(cascade, "M", "D") == 2 and torch.get_num_threads() == 1  # other generators
        torch.set_num_threads(2)
        stage._models(cascade, "M", "D")
        assert len(loads) == 2 and torch.get_num_threads() == 1  # cached, and one thread all the same
    finally:
        torch.set_num_threads(before)


def test_plan_time_figure_stacks_the_phases_and_skips_rollouts_only_runs(tmp_path):
    from plan.bench_figure import plan_time_figure

    rows = [{"scenario": "ruler", "plan_wall_s": 50.0, "timings_s": {"graph": 9.0, "mppi": 35.0, "completion": 1.0}},
            {"scenario": "plate", "plan_wall_s": 80.0, "timings_s": {"graph": 8.0, "mppi": 60.0, "motion": 2.0}}]
    png = plan_time_figure(rows, tmp_path / "b" / "plan.png")
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plan_time_figure([{"scenario": "ruler", "ratio": 0.4}], tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def test_each_mppi_restart_samples_from_the_initial_distribution_and_the_best_is_over_all(monkeypatch):
    """Iterations pull the knots' mean towards the cheap side; a restart draws around the start again."""
    import types

    import plan.mppi as mppi

    drawn = []

    class Sim:
        pairs = np.array([[0, 1]])
        tri_normals = np.array([[1.0, 0, 0], [-1.0, 0, 0]])

        def run(self, c):
            drawn.append(c.knots.copy())
            return types.SimpleNamespace(cost=-float(c.knots[..., 0].sum()))  # cheaper the further +x

    monkeypatch.setattr(mppi, "rollout_costs", lambda rolls, *a: np.array([r.cost for r in rolls]))
    scene = types.SimpleNamespace(object_pose=np.eye(4))
    cfg = mppi.MppiConfig(samples=32, iterations=4, temperature=50.0, press_m=0.0, noise_m=0.05, restarts=2)
    best, cost, hist, _ = mppi.optimize(Sim(), None, scene, cfg, 3, np.random.default_rng(1))
    assert hist.shape == (8, 32)
    mean_x = np.array([np.mean([k[..., 0].mean() for k in drawn[i * 32:(i + 1) * 32]]) for i in range(8)])
    assert mean_x[3] > 0.05 and mean_x[7] > 0.05  # each run moved its mean well past the noise
    assert abs(mean_x[0]) < 0.02 and abs(mean_x[4]) < 0.02  # the second run starts where the first did
    assert cost == hist.min() and -float(best.knots[..., 0].sum()) == cost
