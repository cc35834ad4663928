"""Grasp-and-lift in SAPIEN: certified grasps of a box (the foam brick) on a table lift it; the
same hand with its fingers driven open does not."""

from __future__ import annotations

import pytest

from pregrasp.params import resolve_params

PARAMS = resolve_params("params.yaml", "smoke")


@pytest.fixture(scope="module")
def box_grasps(hand):
    from datagen.cell import PreparedCell
    from datagen.generation import generate_cell
    from datagen.stage import cell_seed

    seed = cell_seed(0, "061_foam_brick__table__s1.000-1.000-1.000")
    b = generate_cell("061_foam_brick", "table", (1.0, 1.0, 1.0), 6, 1500, seed, PARAMS)
    assert len(b) >= 3
    return PreparedCell("061_foam_brick", "table", (1.0, 1.0, 1.0), seed, PARAMS, None), b


def test_lift_holds_for_a_certified_box_grasp_and_fails_open(box_grasps):
    from plan.grasp_lift import lift_test

    cell, b = box_grasps
    runs = [lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu) for q in b.hand_q]
    assert sum(r["held"] for r in runs) >= 0.6 * len(runs), [(r["rise_m"], r["slip_m"]) for r in runs]
    held = next(r for r in runs if r["held"])
    assert held["rise_m"] >= 0.08 and held["wrist_rise_m"] >= 0.095
    for q in b.hand_q[:3]:
        r = lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu, open_fingers=True)
        assert not r["held"] and abs(r["rise_m"]) < 0.02
