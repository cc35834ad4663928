"""Certified grasps really are certified: checked here by independent means (HiGHS LP for wrench
closure, pinocchio for the fingertips, coal distances with the full link hulls)."""

from __future__ import annotations

import numpy as np
import pytest

from pregrasp.errors import StageError, UnknownNameError
from pregrasp.params import resolve_params

PARAMS = resolve_params("params.yaml", "smoke")


@pytest.fixture(scope="module")
def batch(hand):
    from datagen.generation import generate_cell

    return generate_cell("013_apple", "table", (1.0, 1.0, 1.0), 10, 1500, 7, PARAMS)


def test_cell_produced_grasps(batch):
    assert len(batch) == batch.accepted >= 5
    assert batch.attempted >= batch.accepted and batch.seeds_found >= 1


def test_wrench_closure_under_independent_lp(batch):
    from pregrasp.feasibility.wrench_lp import wrench_lp_margin

    mu = PARAMS["datagen"]["mu"]
    for c, n, m in zip(batch.contacts, batch.normals, batch.margin):
        t = wrench_lp_margin(c, n, mu)
        assert t > 1e-6
        assert 5 * t == pytest.approx(m, abs=1e-7)
    assert (batch.wrench_residual < 1e-6).all()


def test_fingertips_reach_contacts_by_pinocchio(batch, hand):
    T = batch.object_pose
    for q, c, n in zip(batch.hand_q, batch.contacts, batch.normals):
        tips = hand.fingertips_pinocchio(q)
        world = c @ T[:3, :3].T + T[:3, 3]
        assert np.linalg.norm(tips - world, axis=1).max() <= 0.005
        assert (q >= hand.meta.lower_np - 1e-9).all() and (q <= hand.meta.upper_np + 1e-9).all()
    # pads face the surface
    _, R = hand.kinematics.forward(batch.hand_q)
    inward = -(batch.normals @ T[:3, :3].T)
    cos = (R[..., :, 2] * inward).sum(-1)
    assert (cos >= np.cos(np.radians(60.0)) - 1e-9).all()


def test_no_collision_with_environment_or_self(batch, hand):
    from pregrasp.hand.hand_geometry import Box

    col = hand.collision
    boxes = [Box(p, h) for p, h in zip(batch.env_box_poses, batch.env_box_half_extents)]
    for q in batch.hand_q:
        d = col.distances_to_boxes(q, boxes)
        assert d.min() >= 0.0
        assert col.self_collisions(q) == []


def test_non_pad_parts_stay_out_of_the_object(batch, hand):
    from pregrasp.geometry.processed_object import process_object
    from pregrasp.hand.hand_geometry import convex_from_points
    from pregrasp.manifest.object_registry import ObjectRegistry

    obj = process_object(ObjectRegistry().get("013_apple"))
    parts = [convex_from_points(v) for v, _ in obj.parts]
    distal = {f["parent_link"] for f in hand.meta.fingertips.values()}
    col = hand.collision
    for q in batch.hand_q:
        d = col.distances_to_shapes(q, parts, [batch.object_pose] * len(parts))
        for i, name in enumerate(col.links):
            if name not in distal:  # whole links other than the fingertips
                assert d[i].min() >= -0.002, name


def test_context_matters(batch, hand):
    """Grasps certified on an open table are re-checked with a wall and neighbours added:
    the kinematic check must reject some of them, for environment reasons."""
    from datagen.contexts import make_context
    from pregrasp.feasibility.ik_config import IKConfig
    from pregrasp.feasibility.kinematic_check import SceneGeometry, check_grasp
    from pregrasp.geometry.processed_object import process_object
    from pregrasp.manifest.object_registry import ObjectRegistry

    obj = process_object(ObjectRegistry().get("013_apple"))
    ctx = make_context("slot", obj.vertices)
    np.testing.assert_allclose(ctx.object_pose, batch.object_pose)
    scene = SceneGeometry.build(ctx.boxes, [v for v, _ in obj.parts], ctx.object_pose)
    tips, R = hand.kinematics.forward(batch.hand_q)
    T = batch.object_pose
    world = batch.contacts @ T[:3, :3].T + T[:3, 3]
    err = np.linalg.norm(tips - world, axis=-1)
    ang = np.degrees(np.arccos(np.clip((R[..., :, 2] * -(batch.normals @ T[:3, :3].T)).sum(-1), -1, 1)))
    reasons = [check_grasp(hand, q, e, a, scene, IKConfig()) for q, e, a in zip(batch.hand_q, err, ang)]
    assert any(r == "environment" for r in reasons)


def test_same_seed_same_grasps(batch, hand):
    from datagen.generation import generate_cell

    again = generate_cell("013_apple", "table", (1.0, 1.0, 1.0), 10, 1500, 7, PARAMS)
    for name in ("contacts", "normals", "hand_q", "margin"):
        assert getattr(again, name).tobytes() == getattr(batch, name).tobytes()


def test_an_object_with_no_exposed_surface_gives_an_empty_cell_not_a_crash():
    from datagen.generation import generate_cell

    # a 2 mm board lying on the table: every surface sample is within the contact clearance of it
    b = generate_cell("cardboard", "table", (1.0, 1.0, 1.0), 5, 200, 0, PARAMS)
    assert len(b) == 0 and b.seeds_found == 0


def test_unknown_context_and_object_inside_obstacle():
    from datagen import contexts

    v = np.random.default_rng(0).uniform(-0.05, 0.05, size=(100, 3))
    with pytest.raises(UnknownNameError, match="unknown context 'cave'.*shelf"):
        contexts.make_context("cave", v)
    # a context whose shelf sits inside the object
    orig = contexts.CONTEXTS["shelf"]

    def low_shelf(vv):
        T, boxes = orig(vv)
        T[2, 3] += 0.08  # lift the object into the shelf board
        return T, boxes

    contexts.CONTEXTS["bad"] = low_shelf
    try:
        with pytest.raises(StageError, match="inside an obstacle"):
            contexts.make_context("bad", v, parts=[v])
    finally:
        del contexts.CONTEXTS["bad"]


def test_objects_rest_on_the_table_by_their_collision_parts():
    """CoACD parts can reach below the surface mesh; the placement must use them, or the
    object would start inside the table."""
    from datagen.contexts import make_context
    from pregrasp.geometry.processed_object import process_object
    from pregrasp.manifest.object_registry import ObjectRegistry

    reg = ObjectRegistry()
    for oid in ("021_bleach_cleanser", "011_banana"):
        obj = process_object(reg.get(oid), manifest_path=reg.path(oid))
        parts = [v for v, _ in obj.parts]
        ctx = make_context("table", obj.vertices, parts)  # raises if inside the table
        T = ctx.object_pose
        lowest_part = min((v @ T[:3, :3].T + T[:3, 3])[:, 2].min() for v in parts)
        lowest_mesh = (obj.vertices @ T[:3, :3].T + T[:3, 3])[:, 2].min()
        assert lowest_part >= -1e-9 and lowest_mesh >= -1e-9
        assert min(lowest_part, lowest_mesh) == pytest.approx(0.0, abs=1e-9)


def test_rows_beyond_hope_are_named_by_their_first_hopeless_state(foam_brick_grasps):
    """The IK's early retirement (kinematic_check.beyond_hope): a certified grasp is never
    beyond hope; a far tip, a hand in an obstacle (first late stage only, and not
    once the tips are on their contacts) and a hand deep in the object (at its own stage) are."""
    from pregrasp.feasibility.kinematic_check import SceneGeometry, beyond_hope
    from pregrasp.hand.hand_geometry import Box

    cell, b = foam_brick_grasps
    hand, cfg, scene = cell.hand, cell.ikcfg, cell.scene
    q = b.hand_q[:1]
    zero = np.zeros((1, 5))
    first, pen = cfg.hopeless_after, cfg.hopeless_penetration_after
    assert pen - first >= cfg.stage_iterations > 0  # the two tests fall on different stages

    def why(qq, err=zero, geo=scene, its=first):
        return str(beyond_hope(hand, qq, err, geo, cfg, its)[0])

    assert why(q) == "" and why(q, its=pen) == ""
    far = zero.copy()
    far[0, 2] = 1.2 * cfg.hopeless_tip_factor * cfg.tip_tolerance_m
    assert why(q, err=far) == "tip_error" and why(q, err=far, its=first - 1) == ""
    palm = hand.collision.link_poses(q)[0, hand.collision.links.index("palm")]
    blocked = SceneGeometry.build(list(scene.boxes) + [Box(pose=palm, half_extents_m=np.full(3, 0.02))],
                                  [v for v, _ in cell.obj.parts], scene.object_pose)
    off = np.full((1, 5), 2.0 * cfg.settled_tip_m)
    assert why(q, err=off, geo=blocked) == "environment"
    assert why(q, err=off, geo=blocked, its=first + cfg.stage_iterations) == ""  # tested once
    assert why(q, geo=blocked) == ""  # the tips are on their contacts: the hand may still swing out
    sunk = q.copy()  # the whole hand moved 3 cm towards the object's centre
    centre = cell.to_world(cell.center[None])[0]
    sunk[0, :3] += 0.03 * (centre - palm[:3, 3]) / np.linalg.norm(centre - palm[:3, 3])
    assert why(sunk, its=pen) == "object_penetration"
    assert why(sunk) in ("", "environment")  # the object test waits for its own stage
