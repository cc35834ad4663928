"""In-between states: parametric contexts ``NAME@VALUE`` that a pregrasp passes through.

``edge@0.5`` is a board half over a table edge, ``tilt@30`` a book pivoted 30 degrees out of a
packed row, ``flat@0.25`` an object lying on its largest face a quarter over a table edge. The
dataset's contexts (:mod:`datagen.contexts`) hold only the start and the end of such motions;
the score labels (``train.labels.states``) add these, so that the learned score
can rise along the motion and MPPI has something to climb.

They live apart from :mod:`datagen.contexts` because the dataset never uses them: its
generator's code hash covers that module, and a new state must not invalidate a finished
dataset.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from datagen.contexts import (
    CONTEXTS,
    GAP_M,
    TABLE_HALF,
    ContextGeometry,
    _box,
    _place,
    _table,
    lying_placed,
    make_context,
)
from pregrasp.errors import StageError, UnknownNameError

FIELD = "train.labels.states"
STATE_SEP = "@"


def edge_at(v, overhang: float):
    """The object overhangs a table edge at x = 0 by ``overhang`` (a fraction of its length along x).

    0 is a board flush with the edge (the ruler and cardboard scenes' start); 1/3 is ``edge``."""
    T, lo, hi = _place(v)
    edge_x = hi[0] - (hi[0] - lo[0]) * overhang
    return T, [_table(center_xy=(edge_x - TABLE_HALF[0], 0.0))]


def tilt(v, degrees: float):
    """A book pivoted out of a packed row: ``slot``'s neighbours plus a wall behind (+y), the object
    turned by ``degrees`` about the x axis through its bottom front edge (y = min, z = 0), so its
    top comes forward (-y) past the neighbours and its back lifts off the table. 0 is the
    bookshelf scene's start. The turn keeps every point inside the row's x span, on or above the
    table and in front of the wall, so no state starts inside an obstacle (tested)."""
    T, boxes = CONTEXTS["slot"](v)
    _, lo, hi = _place(v)
    h = hi[2] + 0.15
    boxes = [*boxes, _box([0.0, hi[1] + GAP_M + 0.01, h / 2], [0.4, 0.01, h / 2])]
    a = np.radians(degrees)
    R = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
    pivot = np.array([0.0, lo[1], 0.0])
    P = np.eye(4)
    P[:3, :3] = R
    P[:3, 3] = pivot - R @ pivot
    return P @ T, boxes


def flat_edge_at(v, overhang: float):
    """The object lying on its largest face (:func:`datagen.contexts.lay_flat`), overhanging a
    table edge at x = 0 by ``overhang`` (a fraction of its longest length): 0 is flush with the
    edge (the ruler, cardboard and keyboard scenes' start); 1/3 is the dataset's ``lying_edge``."""
    return lying_placed(v, lambda w: edge_at(w, overhang))


STATES: dict[str, tuple[Callable, float, float]] = {"edge": (edge_at, 0.0, 0.9), "tilt": (tilt, 0.0, 60.0),
                                                    "flat": (flat_edge_at, 0.0, 0.9)}
"""State name -> (placement function, lowest value, highest value)."""


def parse_state(context_id: str) -> tuple[Callable, float]:
    """(placement function, value) of ``NAME@VALUE``; an unknown name or a bad value is an error
    naming ``train.labels.states``."""
    name, _, raw = context_id.partition(STATE_SEP)
    if name not in STATES:
        raise UnknownNameError("state context", name, STATES, field=FIELD)
    fn, lo, hi = STATES[name]
    try:
        value = float(raw)
    except ValueError:
        raise StageError(f"state context '{context_id}': '{raw}' is not a number", field=FIELD) from None
    if not lo <= value <= hi:
        raise StageError(f"state context '{context_id}': {value} is outside [{lo}, {hi}]", field=FIELD)
    return fn, value


def is_state(context_id: str) -> bool:
    return STATE_SEP in context_id


def make_any_context(context_id: str, vertices: np.ndarray, parts=None) -> ContextGeometry:
    """:func:`datagen.contexts.make_context` for a dataset context, else the state's geometry,
    placed by the same solid (surface vertices plus collision parts)."""
    if not is_state(context_id):
        return make_context(context_id, vertices, parts)
    fn, value = parse_state(context_id)
    solid = np.vstack([np.asarray(vertices), *[np.asarray(p) for p in (parts or [])]])
    T, boxes = fn(solid, value)
    return ContextGeometry(context_id=context_id, object_pose=T, boxes=boxes)
