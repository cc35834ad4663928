"""Hand motion synthesis (paper 4.4) on a constructed pregrasp: a certified grasp of the foam brick,
whose thumb, then thumb and index, push the brick 3 cm along the table before the grasp closes.

Checked: the keyframe order and what each keyframe starts from, solved frames meeting their
accepted tolerance under an independent forward kinematics (pinocchio) and the grasp check, the
loosening record, and the run output round trip."""

from __future__ import annotations

import numpy as np
import pytest

from plan.motion import carry, synthesize_motion
from plan.motion_config import DEFAULT_LADDER, MotionConfig, ToleranceLevel

RADIUS_M = 0.01
STEPS = 100
STAGE_STARTS = np.array([0, 50])


def pushing_record(cell, contacts: np.ndarray, normals: np.ndarray, push_m: float = 0.03) -> dict:
    """Per-step arrays like the planner's: the object slides ``push_m`` along x; the fingertip
    spheres sit on the thumb and index contacts; thumb only in stage 0, both in stage 1."""
    poses = np.repeat(cell.T[None], STEPS, 0)
    poses[:, 0, 3] += np.linspace(0.0, push_m, STEPS)
    centres = contacts[:2] + RADIUS_M * normals[:2]
    tips = np.einsum("tij,fj->tfi", poses[:, :3, :3], centres) + poses[:, None, :3, 3]
    active = np.zeros((STEPS, 2), bool)
    active[:, 0] = True
    active[STAGE_STARTS[1]:, 1] = True
    return {"object_pose": poses, "tips": tips, "active": active}


@pytest.fixture(scope="module")
def case(foam_brick_grasps):
    cell, b = foam_brick_grasps
    rec = pushing_record(cell, b.contacts[0], b.normals[0])
    return cell, b, rec


def _run(case, cfg: MotionConfig, rec: dict | None = None):
    cell, b, r0 = case
    return synthesize_motion(cell.hand, cell.obj, cell.ctx.boxes, r0 if rec is None else rec, STAGE_STARTS,
                             b.contacts[0], np.ones(5, bool), b.hand_q[0], RADIUS_M, cfg)


@pytest.fixture(scope="module")
def reverse(case):
    return _run(case, MotionConfig(order="reverse"))


def test_carry_moves_the_hand_rigidly_with_the_object(hand, rng):
    q = hand.clip(hand.random_q(rng, 1)[0])
    T0 = np.eye(4)
    T1 = np.eye(4)
    a, b, c = 0.3, -0.2, 0.5
    from pregrasp.feasibility.hand_ik import rxyz_matrix

    T1[:3, :3] = rxyz_matrix(np.array([a, b, c]))
    T1[:3, 3] = [0.1, -0.05, 0.2]
    p0, _ = hand.kinematics.forward(q[None])
    p1, _ = hand.kinematics.forward(carry(q, T0, T1)[None])
    np.testing.assert_allclose(p1[0], p0[0] @ T1[:3, :3].T + T1[:3, 3], atol=1e-9)


def test_reverse_order_solves_the_grasp_first_and_starts_each_keyframe_from_the_next(case, reverse):
    ft = reverse.frames
    keys = np.flatnonzero(ft.keyframe)
    assert ft.steps[keys].tolist() == [0, 50, STEPS - 1]
    assert reverse.keyframe_order == keys[::-1].tolist()
    assert reverse.init_source == ["certified_grasp", "next_keyframe", "next_keyframe"]
    _, b, _ = case
    np.testing.assert_array_equal(reverse.keyframe_init[0], b.hand_q[0])
    q, order = reverse.solution.q, reverse.keyframe_order
    for j in range(1, len(order)):
        nxt, f = order[j - 1], order[j]
        np.testing.assert_allclose(reverse.keyframe_init[j], carry(q[nxt], ft.object_pose[nxt], ft.object_pose[f]),
                                   atol=1e-12)


def test_forward_order_starts_from_the_first_keyframe(case):
    fwd = _run(case, MotionConfig(order="forward"))
    keys = np.flatnonzero(fwd.frames.keyframe)
    assert fwd.keyframe_order == keys.tolist()
    assert fwd.init_source == ["guesses", "previous_keyframe", "previous_keyframe"]
    q, ft = fwd.solution.q, fwd.frames
    np.testing.assert_allclose(fwd.keyframe_init[1], carry(q[keys[0]], ft.object_pose[keys[0]],
                                                           ft.object_pose[keys[1]]), atol=1e-12)


def test_solved_frames_meet_their_tolerance_under_independent_checks(case, reverse, hand):
    from pregrasp.feasibility.ik_config import IKConfig
    from pregrasp.feasibility.kinematic_check import SceneGeometry, check_grasp

    s, ft = reverse.solution, reverse.frames
    assert (s.level == 0).all(), s.level  # this pregrasp is easy: every frame at the tightest rung
    tips = np.stack([hand.fingertips_pinocchio(q) for q in s.q])  # (F, 5, 3): pinocchio's own FK
    err = np.where(ft.contacting, np.linalg.norm(tips - ft.targets, axis=-1), 0.0)
    for f in range(len(ft)):
        rung = DEFAULT_LADDER[s.level[f]]
        assert err[f].max() <= rung.tip_m + 1e-9, (f, err[f])
        assert s.environment_penetration_m[f] <= rung.environment_penetration_m
        assert not s.self_collision[f]
    # the last frame is the five-finger grasp: the datagen grasp check at the rung's tolerances
    cell, _, _ = case
    last = len(ft) - 1
    rung = DEFAULT_LADDER[s.level[last]]
    scene = SceneGeometry.build(cell.ctx.boxes, [v for v, _ in cell.obj.parts], ft.object_pose[last])
    cfg = IKConfig(tip_tolerance_m=rung.tip_m, penetration_tolerance_m=rung.object_penetration_m, pad_angle_deg=90.0)
    assert check_grasp(hand, s.q[last], err[last], np.zeros(5), scene, cfg) is None
    # contacting fingers at most 2 mm off and the motion free of palm flips
    m = reverse.measures
    assert m["max_tip_error_m"] <= 0.002 and m["failed_frames"] == 0
    assert m["max_palm_angle_change_deg"] < 5.0


def _first_rung(ladder, tip_err, pen_obj, pen_env, self_col) -> int:
    for k, r in enumerate(ladder):
        if (tip_err <= r.tip_m and pen_obj <= r.object_penetration_m and pen_env <= r.environment_penetration_m
                and (r.self_collision or not self_col)):
            return k
    return len(ladder)


def _check_record(res, ladder):
    s = res.solution
    for f in range(len(res.frames)):
        assert s.level[f] == _first_rung(ladder, s.tip_error[f].max(), s.object_penetration_m[f],
                                         s.environment_penetration_m[f], s.self_collision[f]), f
    assert res.measures["levels"] == [int((s.level == k).sum()) for k in range(len(ladder) + 1)]
    assert res.measures["failed_frames"] == int((s.level == len(ladder)).sum())


def test_loosening_is_recorded_rung_by_rung(case, hand):
    # a first rung no IK meets (zero tip error): every frame is accepted one rung lower, at least
    ladder = (ToleranceLevel(0.0, 0.0, 0.0),) + DEFAULT_LADDER
    res = _run(case, MotionConfig(ladder=ladder))
    assert (res.solution.level >= 1).all() and res.measures["levels"][0] == 0
    assert res.measures["loosened_frames"] == len(res.frames) - res.measures["failed_frames"] > 0
    _check_record(res, ladder)
    # an obstacle where the grasp puts the palm: the last frame meets no rung, and says so
    from pregrasp.hand.hand_geometry import Box

    cell, b, rec = case
    palm = hand.collision.link_poses(b.hand_q[0][None])[0, hand.collision.links.index("palm")]
    boxes = list(cell.ctx.boxes) + [Box(pose=palm, half_extents_m=np.array([0.03, 0.03, 0.03]))]
    res = synthesize_motion(cell.hand, cell.obj, boxes, rec, STAGE_STARTS, b.contacts[0], np.ones(5, bool),
                            b.hand_q[0], RADIUS_M, MotionConfig())
    last = len(res.frames) - 1
    assert res.solution.level[last] == len(DEFAULT_LADDER)
    assert res.solution.environment_penetration_m[last] > DEFAULT_LADDER[-1].environment_penetration_m
    _check_record(res, DEFAULT_LADDER)


def test_motion_is_written_with_the_run(case, reverse, tmp_path):
    from plan.planner import PlanResult
    from plan.run_output import write_run

    r = PlanResult(scenario="constructed", seed=0, success=False, r_suc=0.0, n_path=0, motion=reverse)
    m = write_run(tmp_path, r, {"plan": {"score_variant": "full"}})
    assert m["motion"]["frames"] == len(reverse.frames) and m["motion"]["order"] == "reverse"
    z = np.load(tmp_path / "motion.npz")
    np.testing.assert_array_equal(z["hand_q"], reverse.solution.q)
    np.testing.assert_array_equal(z["hand_frames"], reverse.frames.steps)
    assert z["hand_q"].shape == (len(reverse.frames), 28)


def test_the_final_keyframe_lifts_the_brick(case, reverse):
    from plan.grasp_lift import lift_test

    cell, _, _ = case
    ft = reverse.frames
    r = lift_test(cell.hand, cell.obj, ft.object_pose[-1], cell.ctx.boxes, reverse.solution.q[-1],
                  cell.obj.friction_mu)
    assert r["held"], r


def test_grasps_transferred_to_their_own_cell_all_recertify(foam_brick_grasps):
    """The seed transfer between contexts (datagen.generation.transferred_seeds): snapped to the
    surface samples and carried by the identity, every certified grasp passes again."""
    from datagen.generation import transferred_seeds

    cell, b = foam_brick_grasps
    acc, tried = transferred_seeds(cell, b)
    assert tried == len(b.contacts) and len(acc) == len(b.contacts)
    np.testing.assert_allclose(cell.pts[np.stack([a[0] for a in acc])], b.contacts, atol=1e-12)
