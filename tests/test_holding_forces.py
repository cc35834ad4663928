"""Holding forces against a load (pregrasp.feasibility.holding_forces), checked independently:
the forces lie in their friction pyramids, press at least the grip, and sum with the load to a
zero force and a zero torque about the centre of mass; a grasp that cannot hold says so."""

from __future__ import annotations

import numpy as np
import pytest

from pregrasp.feasibility.grasp_matrix import tangent_basis
from pregrasp.feasibility.holding_forces import holding_forces

G = np.array([0.0, 0.0, -9.81])


def _pinch(half_width_m=0.03, z=0.0):
    """A thumb on +x and two fingers on -x of a box whose centre of mass is the origin."""
    p = np.array([[half_width_m, 0.0, z], [-half_width_m, 0.02, z], [-half_width_m, -0.02, z]])
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]])
    return p, n


def _check(p, n, com, load, f, mu, grip):
    t1, t2 = tangent_basis(n)
    normal = -(f * n).sum(1)
    assert (normal >= grip - 1e-6).all()
    for t in (t1, t2):
        assert (np.abs((f * t).sum(1)) <= mu * normal + 1e-6).all()
    assert np.allclose(f.sum(0) + load, 0.0, atol=1e-4 * np.linalg.norm(load))
    assert np.allclose(np.cross(p - com, f).sum(0), 0.0, atol=1e-5 * np.linalg.norm(load))


def test_a_pinch_holds_its_weight_and_the_forces_pass_an_independent_check():
    p, n = _pinch()
    load = 0.5 * G
    h = holding_forces(p, n, np.zeros(3), load, mu=0.5, f_min_N=1.0)
    assert h.balanced and h.residual < 1e-3
    _check(p, n, np.zeros(3), load, h.forces, 0.5, 1.0)
    # friction carries the weight: the squeeze is at least weight / mu over the pinch
    assert -(h.forces * n).sum(1).sum() >= 0.5 * 9.81 / 0.5 - 1e-6


def test_the_force_needed_grows_with_the_load_and_with_the_lever():
    p, n = _pinch()
    light = holding_forces(p, n, np.zeros(3), 0.5 * G, 0.5, 0.1)
    heavy = holding_forces(p, n, np.zeros(3), 2.0 * G, 0.5, 0.1)
    assert light.balanced and heavy.balanced
    need = [np.linalg.norm(h.forces, axis=1).max() for h in (light, heavy)]
    assert need[1] == pytest.approx(4 * need[0], rel=0.05)  # the grip floor is far below: linear in the load
    # the same pinch 20 cm from the centre of mass (a board held by its end) needs far more
    far = holding_forces(p + [0.0, 0.20, 0.0], n, np.zeros(3), 0.5 * G, 0.5, 0.1)
    assert far.balanced
    _check(p + [0.0, 0.20, 0.0], n, np.zeros(3), 0.5 * G, far.forces, 0.5, 0.1)
    assert np.linalg.norm(far.forces, axis=1).max() > 5 * need[0]


def test_fingers_pressing_from_above_cannot_hold_the_weight():
    p = np.array([[0.02, 0.0, 0.03], [-0.02, 0.01, 0.03], [-0.02, -0.01, 0.03]])
    n = np.tile([0.0, 0.0, 1.0], (3, 1))  # all on the top face: they can only push down
    h = holding_forces(p, n, np.zeros(3), 0.5 * G, 0.5, 0.5)
    assert not h.balanced and h.residual > 0.5
    # pulling the object up (a load upwards) they can hold
    assert holding_forces(p, n, np.zeros(3), -0.5 * G, 0.5, 0.5).balanced


def test_the_completion_check_s_holding_gate_fails_grasps_that_need_more_than_the_limit(foam_brick_grasps):
    """``train.completion_check.max_holding_force_N``: the brick's certified grasps pass at 10 N
    (it weighs 28 g), fail below the minimum normal force, and fail at 10 N once the brick is a
    hundred times heavier; what fails says ``holding`` and loses its configuration."""
    import copy
    from dataclasses import replace

    from datagen.grasp_check import CheckResult
    from train.completion import holding_gate

    cell, b = foam_brick_grasps
    k = len(b.contacts)

    def result():
        return CheckResult(np.ones(k, bool), np.full(k, "").astype(str), b.contacts.copy(), b.normals.copy(),
                           b.hand_q.copy())  # the reasons as check_grasps returns them: fixed-width str

    active = np.ones((k, 5), bool)
    r = result()
    holding_gate(cell, r, active, 10.0)
    assert r.feasible.all() and (r.reason == "").all()
    r = result()
    holding_gate(cell, r, active, 0.5 * cell.wcfg.f_min_N)
    assert not r.feasible.any() and (r.reason == "holding").all() and not r.hand_q.any()
    heavy = copy.copy(cell)
    heavy.obj = replace(cell.obj, mass_kg=100 * cell.obj.mass_kg)
    r = result()
    holding_gate(heavy, r, active, 10.0)
    assert not r.feasible.any() and (r.reason == "holding").all()  # 2.8 kg: 31-70 N
