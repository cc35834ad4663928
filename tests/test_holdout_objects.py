"""The paper profile's procedural training boxes stay unlike the held-out objects: the rate on
unseen objects is only a test of generalisation if no training box is the held-out box again.
Rule: at no pair of the profile's scales are a training box's sorted extents all within 20 % of
a held-out object's sorted bounding-box extents."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pregrasp.geometry.processed_object import process_object
from pregrasp.manifest.object_registry import ObjectRegistry
from pregrasp.params import resolve_params

TOLERANCE = 0.2
PARAMS = resolve_params("params.yaml", "paper")
REGISTRY = ObjectRegistry()


def _too_close(extents: np.ndarray, other: np.ndarray, scales: list) -> bool:
    return any(np.all(np.abs(np.sort(extents * np.asarray(s)) / np.sort(other * np.asarray(t)) - 1.0) < TOLERANCE)
               for s, t in itertools.product(scales, scales))


def test_the_rule_catches_a_copy_and_passes_a_different_box():
    scales = PARAMS["datagen"]["scales"]
    wood = np.array([0.103, 0.103, 0.206])
    assert _too_close(wood[[2, 0, 1]] * 1.1, wood, scales)  # turned and 10 % larger: the same box
    assert _too_close(wood * [0.75, 0.75, 0.75], wood, scales)  # one of its own scales
    assert not _too_close(np.array([0.054, 0.119, 0.089]), wood, scales)


@pytest.mark.parametrize("held_out", PARAMS["train"]["cvae"]["holdout_objects"])
def test_no_training_box_is_a_held_out_object_again(held_out):
    scales = PARAMS["datagen"]["scales"]
    v = process_object(REGISTRY.get(held_out)).vertices
    other = np.ptp(v, axis=0)
    boxes = [o for o in PARAMS["datagen"]["objects"]
             if REGISTRY.get(o).is_procedural and REGISTRY.get(o).mesh.shape == "box"]
    assert boxes, "the paper profile trains on procedural boxes"
    close = [o for o in boxes if _too_close(np.asarray(REGISTRY.get(o).mesh.extents_m, float), other, scales)]
    assert not close, f"{close} are {held_out} again at some scale"
