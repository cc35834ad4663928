"""The SAPIEN scene: hand kinematics agree with ours, objects settle, state round-trips, the
guard catches bad states, static boxes block objects, and the physics config takes effect."""

from __future__ import annotations

import struct

import numpy as np
import pytest

pytest.importorskip("sapien")

from pregrasp.errors import SimulationError
from pregrasp.geometry.processed_object import process_object
from pregrasp.hand.hand_geometry import Box
from pregrasp.manifest.object_registry import ObjectRegistry
from pregrasp.sim.physics_config import PhysicsConfig
from pregrasp.sim.scene_builder import build_scene

SETTLE_TOL_M = 3e-3


@pytest.fixture(scope="module")
def objects():
    reg = ObjectRegistry()
    return {oid: process_object(reg.get(oid)) for oid in ("013_apple", "011_banana")}


def collision_vertices(obj) -> np.ndarray:
    return np.concatenate([v for v, _ in obj.parts])


def pose_at(xyz, R=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    if R is not None:
        T[:3, :3] = R
    return T


def resting_pose(obj, xy=(0.0, 0.0), lift_m=0.0) -> np.ndarray:
    """Identity orientation, lowest collision vertex at z = lift_m."""
    return pose_at([*xy, lift_m - collision_vertices(obj)[:, 2].min()])


def lowest_z(sim, name, obj) -> float:
    T = sim.object_pose(name)
    return float((collision_vertices(obj) @ T[:3, :3].T + T[:3, 3])[:, 2].min())


def hand_down_q(hand, xyz) -> np.ndarray:
    """Fingers pointing down (wrist rx = pi), straight, wrist origin at xyz."""
    q = np.zeros(hand.nq)
    q[:3] = xyz
    q[3] = np.pi
    return q


def test_fingertips_match_our_kinematics(hand):
    sim = build_scene(PhysicsConfig(), ground=False)
    sim.add_hand(hand, hand_down_q(hand, [0.0, 0.0, 0.5]))
    rng = np.random.default_rng(1234)
    qs = hand.random_q(rng, 24, wrist_span_m=0.3)
    assert (np.abs(qs[:, :3]) > 1e-3).any(axis=1).all() and (np.abs(qs[:, 3:6]) > 1e-3).any(axis=1).all()
    ours, ours_rot = hand.kinematics.forward(qs)
    for q, p, R in zip(qs, ours, ours_rot):
        sim.set_hand_q(q)
        np.testing.assert_allclose(sim.hand_q(), q, atol=1e-6)  # float32 round trip, by joint name
        np.testing.assert_allclose(sim.fingertip_positions(), p, atol=1e-6)
        tip_R = np.stack([sim.hand.link_pose(f)[:3, :3] for f in hand.meta.fingertip_frames])
        np.testing.assert_allclose(tip_R, R, atol=1e-5)
    np.testing.assert_allclose(sim.hand.targets(), qs[-1], atol=1e-6)  # set_hand_q holds by default


def test_hand_holds_pose_and_filters_excluded_pairs(hand):
    sim = build_scene(PhysicsConfig(), ground=False)
    q0 = hand_down_q(hand, [0.0, 0.0, 0.5])
    h = sim.add_hand(hand, q0)
    assert h.excluded_bit_pairs > 0  # non-adjacent exclusions (e.g. palm-thumb_proximal) need a bit
    g2 = {link.name: link.collision_shapes[0].collision_groups[2] for link in h.links if link.collision_shapes}
    assert g2["palm"] & g2["thumb_proximal"] and g2["thumb_middle"] & g2["thumb_proximal"]  # via massless links
    assert not g2["palm"] & g2["thumb_distal"]  # a pair that is not excluded still collides
    tips0 = sim.fingertip_positions()
    sim.step(125)
    assert np.abs(sim.fingertip_positions() - tips0).max() < 1e-4
    # links that overlap at rest are excluded, so no self-contact pushes the hand apart
    self_pairs = [c for c in sim.scene.get_contacts() if all(b.entity.name in hand.meta.collision_links
                                                              for b in c.bodies)]
    assert not [c for c in self_pairs if any(p.separation < -1e-4 for p in c.points)]
    # PD drives track a target
    qt = q0.copy()
    qt[0] += 0.05
    qt[7:10] = [0.8, 0.6, 0.4]  # index finger joints 2-4 curl
    sim.set_hand_targets(qt)
    sim.step(250)
    np.testing.assert_allclose(sim.hand_q(), qt, atol=2e-3)


@pytest.mark.parametrize("oid", ["013_apple", "011_banana"])
def test_dropped_object_settles(objects, oid):
    obj = objects[oid]
    assert obj.collision_kind == {"013_apple": "hull", "011_banana": "coacd"}[oid]
    sim = build_scene(PhysicsConfig())
    sim.add_object(obj, resting_pose(obj, lift_m=0.05), oid)
    assert lowest_z(sim, oid, obj) == pytest.approx(0.05, abs=1e-6)
    sim.step(500)  # 2 s
    T = sim.object_pose(oid)
    v, w = sim.object_velocity(oid)
    assert np.isfinite(T).all()
    assert np.linalg.norm(v) < 1e-2 and np.linalg.norm(w) < 1e-1
    assert abs(lowest_z(sim, oid, obj)) < SETTLE_TOL_M  # resting on the ground, not through it
    com_z = (T[:3, :3] @ obj.center_of_mass + T[:3, 3])[2]
    assert 0.0 < com_z < np.ptp(obj.vertices[:, 2])
    assert abs(T[0, 3]) < 0.05 and abs(T[1, 3]) < 0.05  # it did not roll or bounce away


def test_pack_unpack_replays_are_bit_identical(hand, objects):
    apple = objects["013_apple"]
    wall = Box(pose=pose_at([0.12, 0.0, 0.1]), half_extents_m=np.array([0.01, 0.3, 0.1]))
    sim = build_scene(PhysicsConfig(), boxes=[wall])
    sim.add_object(apple, resting_pose(apple), "apple")
    top = lowest_z(sim, "apple", apple) + np.ptp(apple.vertices[:, 2])
    q0 = hand_down_q(hand, [0.0, 0.0, top + 0.19])  # fingertips about 5 mm above the apple
    sim.add_hand(hand, q0)
    press = q0.copy()
    press[2] -= 0.04
    press[7:10] = 0.5
    sim.set_hand_targets(press)
    sim.step(30)
    state = sim.pack()
    assert sim.pack() == state

    def replay():
        sim.unpack(state)
        assert sim.pack() == state
        touched = False
        for _ in range(15):
            sim.step(10)
            touched |= any("apple" in {b.entity.name for b in c.bodies} and
                           any(bd.entity.name in hand.meta.collision_links for bd in c.bodies)
                           for c in sim.scene.get_contacts())
        return sim.pack(), sim.object_pose("apple"), sim.hand_q(), touched

    s1, T1, q1, touched = replay()
    s2, T2, q2, _ = replay()
    assert touched  # the replay includes hand-object contact
    assert s1 != state and not np.allclose(q1, q0)
    assert s1 == s2 and np.array_equal(T1, T2) and np.array_equal(q1, q2)
    # drive targets are part of the state
    sim.unpack(state)
    sim.set_hand_targets(q0)
    sim.unpack(state)
    np.testing.assert_allclose(sim.hand.targets(), press, atol=1e-6)
    # a canonical snapshot makes the live continuation match later replays too
    live_state = sim.pack(canonical=True)
    sim.step(50)
    live = sim.pack()
    sim.unpack(live_state)
    sim.step(50)
    assert sim.pack() == live


@pytest.mark.parametrize("bad", ["nan_velocity", "nan_pose", "too_fast"])
def test_guard_raises_on_bad_state(objects, bad):
    import sapien

    apple = objects["013_apple"]
    sim = build_scene(PhysicsConfig())
    sim.add_object(apple, resting_pose(apple, lift_m=0.02), "apple")
    sim.step(5)
    sim.check_state()
    body = sim.objects["apple"]
    if bad == "nan_velocity":
        body.set_linear_velocity(np.array([np.nan, 0.0, 0.0], np.float32))
    elif bad == "nan_pose":
        body.entity.pose = sapien.Pose([np.inf, 0.0, 0.1])
    else:
        sim.set_object_velocity("apple", linear=[0.0, 0.0, 10 * sim.cfg.max_linear_speed_m_s])
    with pytest.raises(SimulationError, match="object 'apple'") as err:
        sim.step(3)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("bad", ["good", "nan_velocity", "nan_angular", "nan_pose", "too_fast", "spins"])
def test_packed_guard_reads_the_packed_state_and_agrees_with_check_state(objects, bad):
    import sapien

    apple = objects["013_apple"]
    sim = build_scene(PhysicsConfig())
    sim.add_object(apple, resting_pose(apple, lift_m=0.02), "apple")
    sim.add_object(objects["011_banana"], resting_pose(objects["011_banana"], xy=(0.3, 0.0), lift_m=0.2), "banana")
    sim.step(5)
    guard = sim.packed_guard()
    body = sim.objects["banana"]
    # the packed values are the properties' own, body by body
    state = sim.pack()
    for j, d in enumerate(sim.system.rigid_dynamic_components):
        v = list(struct.unpack_from("13f", state, 52 * j))
        ep = d.entity_pose
        assert v == ep.q.tolist() + ep.p.tolist() + d.linear_velocity.tolist() + d.angular_velocity.tolist()
    if bad == "nan_velocity":
        body.set_linear_velocity(np.array([np.nan, 0.0, 0.0], np.float32))
    elif bad == "nan_angular":
        body.set_angular_velocity(np.array([0.0, np.inf, 0.0], np.float32))
    elif bad == "nan_pose":
        body.entity.pose = sapien.Pose([np.inf, 0.0, 0.1])
    elif bad == "too_fast":
        sim.set_object_velocity("banana", linear=[0.0, 0.0, 10 * sim.cfg.max_linear_speed_m_s])
    elif bad == "spins":
        sim.set_object_velocity("banana", angular=[0.0, 0.0, 2 * sim.cfg.max_angular_speed_rad_s])
    errors = []
    for check in (sim.check_state, lambda: guard(sim.pack())):
        try:
            check()
            errors.append(None)
        except SimulationError as exc:
            errors.append(str(exc))
    assert errors[0] == errors[1]
    assert (errors[0] is None) == (bad == "good")
    if errors[0]:
        assert "object 'banana'" in errors[0]


def test_packed_guard_is_none_with_a_hand(hand, objects):
    sim = build_scene(PhysicsConfig())
    sim.add_object(objects["013_apple"], resting_pose(objects["013_apple"]), "apple")
    assert sim.packed_guard() is not None
    sim.add_hand(hand, hand_down_q(hand, [0.0, 0.0, 0.5]))
    assert sim.packed_guard() is None


def test_wall_blocks_pushed_object(objects):
    apple = objects["013_apple"]
    wall_face_x = 0.11
    wall = Box(pose=pose_at([wall_face_x + 0.01, 0.0, 0.1]), half_extents_m=np.array([0.01, 0.3, 0.1]))
    final = {}
    for boxes in ([], [wall]):
        sim = build_scene(PhysicsConfig(), boxes=boxes)
        sim.add_object(apple, resting_pose(apple), "apple")
        body = sim.objects["apple"]
        push = np.array([0.8 * apple.mass_kg * 9.81, 0.0, 0.0], np.float32)  # > mu m g: it slides
        for _ in range(250):  # 1 s; a force acts for the next step only, so re-apply it each step
            body.add_force_torque(push, np.zeros(3, np.float32))
            sim.step(1)
        T = sim.object_pose("apple")
        final[len(boxes)] = float((collision_vertices(apple) @ T[:3, :3].T + T[:3, 3])[:, 0].max())
    assert final[0] > wall_face_x + 0.1  # unobstructed, the push carries it well past the wall
    assert final[1] < wall_face_x + SETTLE_TOL_M  # the wall stops it


def test_physics_config_takes_effect(hand, objects):
    cfg = PhysicsConfig(timestep_s=1 / 200, gravity_m_s2=(0.0, 0.0, -5.0), static_friction=0.8,
                        dynamic_friction=0.7, restitution=0.1, solver_position_iterations=12,
                        solver_velocity_iterations=2, contact_offset_m=0.004, rest_offset_m=0.0005)
    sim = build_scene(cfg, boxes=[Box(pose=pose_at([1, 0, 0.1]), half_extents_m=np.full(3, 0.1))])
    build_scene(PhysicsConfig())  # a later scene with other settings must not change this one
    apple = objects["013_apple"]
    body = sim.add_object(apple, resting_pose(apple, lift_m=0.5), "apple")
    h = sim.add_hand(hand, hand_down_q(hand, [0.0, 0.5, 0.5]))
    assert sim.scene.timestep == pytest.approx(cfg.timestep_s)
    np.testing.assert_allclose(sim.system.config.gravity, cfg.gravity_m_s2)
    for static in (sim.ground, sim.boxes["box_0"]):
        m = static.collision_shapes[0].physical_material
        assert (m.static_friction, m.dynamic_friction, m.restitution) == pytest.approx((0.8, 0.7, 0.1))
    m = body.collision_shapes[0].physical_material
    assert (m.static_friction, m.restitution) == pytest.approx((apple.friction_mu, 0.1))
    shapes = [s for b in (body, sim.ground, *h.links) for s in b.collision_shapes]
    assert all(s.contact_offset == pytest.approx(0.004) and s.rest_offset == pytest.approx(0.0005) for s in shapes)
    for b in (body, h.articulation):
        assert (b.solver_position_iterations, b.solver_velocity_iterations) == (12, 2)
    # real mass properties, principal axes in cmass_local_pose
    assert body.mass == pytest.approx(apple.mass_kg)
    R = body.cmass_local_pose.to_transformation_matrix()[:3, :3]
    np.testing.assert_allclose(R @ np.diag(body.inertia) @ R.T, apple.inertia, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(body.cmass_local_pose.p, apple.center_of_mass, atol=1e-7)
    # free fall under this gravity: v = g t after 20 steps
    sim.step(20)
    assert sim.object_velocity("apple")[0][2] == pytest.approx(-5.0 * 20 / 200, rel=1e-3)
