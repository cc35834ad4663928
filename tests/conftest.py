"""Shared fixtures. Costly ones are session-scoped; nothing downloads here except through the
project's own set-up step (``pregrasp assets fetch``, which ``make test`` runs first)."""

from __future__ import annotations

import warnings

warnings.filterwarnings("ignore", message="Failed to find system libvulkan")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(scope="session")
def hand():
    """The fetched 28-DoF floating hand (fetched now if the set-up step has not run)."""
    from pregrasp.assets.hand_assets import fetch_hand
    from pregrasp.hand.hand_model import load_hand

    fetch_hand()
    return load_hand()


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def foam_brick_grasps(hand):
    """(cell, batch): six certified grasps of the foam brick lying on the table (smoke params)."""
    from datagen.cell import PreparedCell
    from datagen.generation import generate_cell
    from datagen.stage import cell_seed
    from pregrasp.params import resolve_params

    params = resolve_params("params.yaml", "smoke")
    seed = cell_seed(0, "061_foam_brick__table__s1.000-1.000-1.000")
    b = generate_cell("061_foam_brick", "table", (1.0, 1.0, 1.0), 6, 1500, seed, params)
    assert len(b) >= 3
    return PreparedCell("061_foam_brick", "table", (1.0, 1.0, 1.0), seed, params, None), b
