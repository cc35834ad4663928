"""The last placement at a path's final state (plan.final_placement): when the object rests on
its own, and which placements the relocation rule allows."""

from __future__ import annotations

import numpy as np
import pytest

from train.cvae import INVALID_TOKEN


@pytest.fixture(scope="module")
def brick(hand):
    """The foam-brick sanity scene (5 x 7.5 x 5 cm standing on a 1 m table centred at the origin)."""
    from test_train_stages import _tiny

    from plan.scene import load_scene

    p = _tiny(["061_foam_brick"])
    return p, load_scene("sanity_foam_brick", p)


def _moved(scene, dx=0.0, dz=0.0):
    T = scene.object_pose.copy()
    T[0, 3] += dx
    T[2, 3] += dz
    return T


def test_an_object_rests_unheld_only_with_its_centre_of_mass_over_its_support(brick):
    from plan.final_placement import rests_unheld

    _, scene = brick
    com_x = scene.obj.center_of_mass[0] + scene.object_pose[0, 3]
    assert rests_unheld(scene, scene.object_pose)  # standing in the middle of the table
    # the table's edge at x = 0.5 m: its centre of mass 1 cm short of it (hanging over), then 1 cm past it
    assert rests_unheld(scene, _moved(scene, dx=0.5 - 0.01 - com_x))
    assert not rests_unheld(scene, _moved(scene, dx=0.5 + 0.01 - com_x))
    assert not rests_unheld(scene, _moved(scene, dz=0.02))  # 2 cm above the table: nothing holds it


class _Score:
    """Stands in for the planner's score: a fixed preference for fewer fingers, then for contacts
    high on the object (so a lifted thumb outranks every pair wherever lifting is allowed)."""

    def cloud(self, *a):
        return np.zeros((4, 4))

    def features(self, clouds):
        return np.zeros((len(clouds), 1))

    def scores(self, feat, conds, poses=None):
        c = np.asarray(conds).reshape(-1, 2, 3)
        on = np.abs(c).max(axis=2) < INVALID_TOKEN / 2
        return np.where(on, c[..., 2], 0.0).sum(axis=1) - on.sum(axis=1)


def test_placements_keep_or_lift_attached_fingers_and_place_only_detached_ones(brick):
    from plan.final_placement import placement_candidates
    from plan.planner import scene_cell

    p, scene = brick
    thumb = scene.obj.points[np.argmin(scene.obj.points[:, 0])]  # on the brick's -x side
    contacts = np.stack([thumb, np.full(3, INVALID_TOKEN)])
    active = np.array([True, False])
    com_x = scene.obj.center_of_mass[0] + scene.object_pose[0, 3]
    for T, may_lift in ((scene.object_pose, True), (_moved(scene, dx=0.51 - com_x), False)):
        cell = scene_cell(scene, T, 0, p)
        conds, on = placement_candidates(scene, _Score(), cell, T, contacts, active, 6, 0.12,
                                         np.random.default_rng(0))
        assert len(conds) > 0 and on.any(axis=1).all()
        for c, a in zip(conds, on):
            if a[0]:  # a thumb on afterwards is the attached one, where it was: it may not move
                np.testing.assert_array_equal(c[0], thumb)
            else:
                assert may_lift and (c[0] == INVALID_TOKEN).all()  # lifted off: only when it rests unheld
            assert not (a[0] and not a[1])  # the path's own contacts are not a candidate
        assert may_lift == bool((~on[:, 0]).any())
        tops = np.abs(conds[:, 1]).max(axis=1) < INVALID_TOKEN / 2
        assert tops.any()  # the detached index is placed somewhere
