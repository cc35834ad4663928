"""Where the check puts a proposed fingertip on the object: the mesh's closest point, not a random
surface sample (datagen/grasp_check.py, ``train.completion_check.projection``)."""

import numpy as np
import pytest

from datagen.cell import PreparedCell
from datagen.grasp_check import project, project_to_mesh, projected_contacts
from pregrasp.errors import ManifestError
from pregrasp.params import resolve_params
from train.completion import CompletionCheck


@pytest.fixture(scope="module")
def box_cells():
    params = resolve_params(profile="smoke")
    return [PreparedCell("box_tall", "table", (1.0, 1.0, 1.0), seed, params, None) for seed in (3, 4)]


def lifted(cell, n, seed=0):
    """``n`` of the cell's surface samples (their feet and normals) and points lifted 0.5-5 mm off
    the surface along the normal."""
    rng = np.random.default_rng(seed)
    i = rng.choice(np.flatnonzero(cell.clear_of_obstacles), n, replace=False)
    return cell.pts[i], cell.nrm[i], cell.pts[i] + rng.uniform(5e-4, 5e-3, (n, 1)) * cell.nrm[i]


def test_a_lifted_point_lands_on_its_foot_whatever_the_sampling_seed(box_cells):
    """On a convex box a point lifted off the surface along the outward normal has that point as
    its closest surface point: the mesh projection returns it and the face's normal under either
    cell seed, while the sample projection lands elsewhere, differently per seed, never closer."""
    feet, normals, q = lifted(box_cells[0], 200)
    for cell in box_cells:
        c, n, clear = project_to_mesh(cell, q)
        assert np.abs(c - feet).max() < 1e-9 and np.abs(n - normals).max() < 1e-9 and clear.all()
    near = [cell.pts[project(cell, q)[0]] for cell in box_cells]
    assert np.linalg.norm(near[0] - near[1], axis=1).max() > 1e-3  # the samples' answer moves with the seed
    exact = np.linalg.norm(q - feet, axis=1)
    assert (np.linalg.norm(q - near[1], axis=1) >= exact - 1e-12).all()


def test_exposed_mesh_projection_leaves_the_face_on_the_table(box_cells):
    """A point under the box (the face it stands on) is not clear on the mesh; with ``exposed`` it
    moves to the nearest clear sample, as the sample projection moves it."""
    cell = box_cells[0]
    hidden = np.flatnonzero(~cell.clear_of_obstacles)[:20]
    q = cell.pts[hidden] - 0.002 * cell.nrm[hidden]  # just inside the bottom face
    assert not project_to_mesh(cell, q)[2].any()
    c, _, clear = project_to_mesh(cell, q, exposed=True)
    assert clear.all() and np.allclose(c, cell.pts[project(cell, q, exposed=True)[0]])


def test_inactive_fingers_are_not_projected(box_cells):
    cell = box_cells[0]
    feet, _, q = lifted(cell, 10)
    tips = np.zeros((2, 5, 3))
    tips[:, :] = q[:5]
    active = np.array([[1, 0, 1, 1, 1], [1, 1, 1, 1, 1]], bool)
    for how in ("mesh", "samples"):
        c, n, clear = projected_contacts(cell, tips, active, projection=how)
        assert (c[0, 1] == 0).all() and (n[0, 1] == 0).all() and clear[0, 1]
    c, _, _ = projected_contacts(cell, tips, active)
    assert np.allclose(c[1], feet[:5])
    with pytest.raises(ValueError, match="projection"):
        projected_contacts(cell, tips, active, projection="nearest")


def test_an_unknown_projection_is_a_config_error():
    assert CompletionCheck.from_dict(None).projection == "mesh"
    with pytest.raises(ManifestError, match="train.completion_check.projection"):
        CompletionCheck.from_dict({"projection": "nearest"})
