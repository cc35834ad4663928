"""Grasp-and-lift in SAPIEN: certified grasps of a box (the foam brick) on a table lift it; the
same hand with its fingers driven open does not."""

from __future__ import annotations


def test_lift_holds_for_a_certified_box_grasp_and_fails_open(foam_brick_grasps):
    from plan.grasp_lift import lift_test

    cell, b = foam_brick_grasps
    runs = [lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu) for q in b.hand_q]
    assert sum(r["held"] for r in runs) >= 0.6 * len(runs), [(r["rise_m"], r["slip_m"]) for r in runs]
    held = next(r for r in runs if r["held"])
    assert held["rise_m"] >= 0.08 and held["wrist_rise_m"] >= 0.095
    for q in b.hand_q[:3]:
        r = lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu, open_fingers=True)
        assert not r["held"] and abs(r["rise_m"]) < 0.02
