"""The parametric in-between states of the score labels (datagen/state_contexts.py)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from datagen.contexts import make_context
from datagen.state_contexts import make_any_context
from pregrasp.errors import StageError, UnknownNameError

BOOK = trimesh.creation.box([0.05, 0.3, 0.3]).vertices  # thin along x, like the bookshelf's book


def _world(ctx, v):
    return v @ ctx.object_pose[:3, :3].T + ctx.object_pose[:3, 3]


def _table_edge_x(ctx) -> float:
    table = ctx.boxes[0]
    return float(table.pose[0, 3] + table.half_extents_m[0])


@pytest.mark.parametrize("overhang", [0.0, 0.2, 0.5])
def test_edge_state_overhangs_the_table_by_the_asked_fraction(overhang):
    ctx = make_any_context(f"edge@{overhang}", BOOK, [BOOK])
    w = _world(ctx, BOOK)
    length = w[:, 0].max() - w[:, 0].min()
    beyond = w[:, 0].max() - _table_edge_x(ctx)
    assert beyond == pytest.approx(overhang * length, abs=1e-9)


@pytest.mark.parametrize("overhang", [0.0, 0.25, 0.5])
def test_flat_state_lays_the_object_on_its_largest_face_over_the_edge(overhang):
    """The book (5 x 30 x 30 cm, standing on its 5 x 30 edge in its own frame) lies flat: 5 cm high,
    resting on the table, a proper rotation, overhanging the edge by the asked fraction."""
    ctx = make_any_context(f"flat@{overhang}", BOOK, [BOOK])
    R = ctx.object_pose[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    w = _world(ctx, BOOK)
    assert w[:, 2].min() == pytest.approx(0.0, abs=1e-9) and w[:, 2].max() == pytest.approx(0.05, abs=1e-9)
    length = w[:, 0].max() - w[:, 0].min()
    assert length == pytest.approx(0.3, abs=1e-9)
    assert w[:, 0].max() - _table_edge_x(ctx) == pytest.approx(overhang * length, abs=1e-9)


def test_edge_at_a_third_is_the_dataset_edge_context():
    a, b = make_any_context("edge@0.3333333333333333", BOOK), make_context("edge", BOOK)
    assert _table_edge_x(a) == pytest.approx(_table_edge_x(b), abs=1e-12)


@pytest.mark.parametrize("degrees", [0.0, 15.0, 30.0])
def test_tilt_pivots_on_the_front_bottom_edge_and_comes_out_of_the_row(degrees):
    from pregrasp.hand.hand_geometry import convex_from_points, signed_distance

    ctx = make_any_context(f"tilt@{degrees}", BOOK, [BOOK])
    w = _world(ctx, BOOK)
    upright = _world(make_any_context("tilt@0", BOOK), BOOK)
    for b in ctx.boxes:  # nothing starts inside an obstacle
        assert signed_distance(convex_from_points(BOOK), ctx.object_pose, b.shape(), b.pose) > -1e-6
    table, left, right, wall = ctx.boxes
    # the front bottom edge stays where it was, on the table
    front_bottom = (BOOK[:, 1] == BOOK[:, 1].min()) & (BOOK[:, 2] == BOOK[:, 2].min())
    np.testing.assert_allclose(w[front_bottom], upright[front_bottom], atol=1e-12)
    assert w[:, 2].min() >= -1e-12
    # between the neighbours, in front of the wall
    assert w[:, 0].min() > left.pose[0, 3] + left.half_extents_m[0]
    assert w[:, 0].max() < right.pose[0, 3] - right.half_extents_m[0]
    assert w[:, 1].max() < wall.pose[1, 3] - wall.half_extents_m[1]
    # the top comes forward past the neighbours' front faces by h sin(angle)
    neighbours_front = left.pose[1, 3] - left.half_extents_m[1]
    top_front = w[:, 1].min()
    assert top_front == pytest.approx(upright[:, 1].min() - 0.3 * np.sin(np.radians(degrees)), abs=1e-9)
    assert (top_front < neighbours_front) == (degrees > 10.0)


def test_bad_state_names_and_values_are_one_line_errors_naming_the_field():
    with pytest.raises(UnknownNameError, match="unknown state context 'spin'.*edge, flat, tilt"):
        make_any_context("spin@3", BOOK)
    with pytest.raises(StageError, match=r"train\.labels\.states.*'x' is not a number"):
        make_any_context("tilt@x", BOOK)
    with pytest.raises(StageError, match="outside"):
        make_any_context("tilt@90", BOOK)


def test_label_cells_add_one_cell_per_object_scale_and_state():
    from train.score_labels import plan_label_cells

    cells = [{"cell_key": f"o{i}__table__s1", "object_id": f"o{i}", "context_id": "table", "scale": [1.0, 1.0, 1.0],
              "seed": i} for i in range(2)]
    cells.append({"cell_key": "o0__wall__s1", "object_id": "o0", "context_id": "wall", "scale": [1.0, 1.0, 1.0],
                  "seed": 5})
    ds = {"seed": 0, "cells": cells}
    params = {"train": {"labels": {"free_context": True, "states": ["edge@0.5", "tilt@30"]}}}
    got = plan_label_cells(ds, params)
    assert [c.context_id for c in got] == ["table", "table", "wall", "free", "edge@0.5", "tilt@30"] * 1 + [
        "free", "edge@0.5", "tilt@30"]
    assert len({c.key for c in got}) == len(got)
    assert len({c.seed for c in got[3:]}) == 6
    params["train"]["labels"]["states"] = ["tilt@75"]
    with pytest.raises(StageError, match="outside"):
        plan_label_cells(ds, params)


@pytest.mark.parametrize("context", ["lying", "lying_edge"])
def test_lying_contexts_lay_the_object_on_its_largest_face(context):
    """The dataset's lying contexts: a proper rotation putting the book's 5 cm axis vertical and a
    30 cm one along x, resting on the table; ``lying_edge`` is the ``flat@1/3`` state."""
    ctx = make_context(context, BOOK, [BOOK])
    R = ctx.object_pose[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    w = _world(ctx, BOOK)
    assert w[:, 2].min() == pytest.approx(0.0, abs=1e-9) and w[:, 2].max() == pytest.approx(0.05, abs=1e-9)
    assert w[:, 0].max() - w[:, 0].min() == pytest.approx(0.3, abs=1e-9)
    beyond = w[:, 0].max() - _table_edge_x(ctx)
    if context == "lying":
        assert beyond < 0.0  # all of it on the table
    else:
        assert beyond == pytest.approx(0.1, abs=1e-9)
        np.testing.assert_allclose(ctx.object_pose, make_any_context("flat@0.3333333333333333", BOOK).object_pose,
                                   atol=1e-12)


def test_lying_contexts_come_after_every_upright_one():
    """Adding the lying contexts must leave the upright cells as they were: they take seeds from
    earlier contexts only, so the lying ones run last."""
    from datagen.stage import SEED_ORDER

    upright = [SEED_ORDER.index(c) for c in ("table", "edge", "shelf", "wall", "slot")]
    assert max(upright) < min(SEED_ORDER.index(c) for c in ("lying", "lying_edge"))
