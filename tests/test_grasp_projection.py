"""Where the check puts a proposed fingertip on the object: the mesh's closest point, not a random
surface sample (datagen/grasp_check.py, ``train.completion_check.projection``)."""

import numpy as np
import pytest

from datagen.cell import PreparedCell
from datagen.surface_projection import project, project_to_mesh, projected_contacts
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
    moves onto the clear part of the surface, about as near as the nearest clear sample (within
    the clear part's triangle size) and not much nearer: the side's band just above the table,
    not the top face."""
    from datagen.surface_projection import CLEAR_EDGE_M

    cell = box_cells[0]
    hidden = np.flatnonzero(~cell.clear_of_obstacles)[:20]
    q = cell.pts[hidden] - 0.002 * cell.nrm[hidden]  # just inside the bottom face
    assert not project_to_mesh(cell, q)[2].any()
    c, _, clear = project_to_mesh(cell, q, exposed=True)
    d = np.linalg.norm(c - q, axis=1)
    _, d_sample = project(cell, q, exposed=True)
    assert clear.all() and (d <= d_sample + CLEAR_EDGE_M).all() and (d >= d_sample - CLEAR_EDGE_M).all()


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


def test_exposed_keeps_clear_points_exact_and_moves_hidden_ones_onto_clear_triangles(box_cells):
    """A batch mixing points over clear faces and points under the box: the first keep their
    exact feet, the others land on a clear part of the mesh, the same under both cell seeds
    (the clear triangles, not the random samples, decide where)."""
    cell = box_cells[0]
    feet, _, q = lifted(cell, 30)
    hidden = np.flatnonzero(~cell.clear_of_obstacles)[:30]
    under = cell.pts[hidden] - 0.002 * cell.nrm[hidden]
    mixed = np.concatenate([q, under])
    out = [project_to_mesh(c, mixed, exposed=True) for c in box_cells]
    for c, n, clear in out:
        assert np.abs(c[:30] - feet).max() < 1e-9 and clear.all()
    assert np.abs(out[0][0] - out[1][0]).max() < 1e-9  # no sampling seed in the answer


def test_the_kept_object_mesh_gives_what_a_fresh_one_gives(box_cells):
    """Cells of one object share one ObjectMesh; with it, and with each corner of the cut mesh
    judged once, a cell's clear part and its projections are those of a surface built from a
    fresh mesh and judged corner by corner (as before the object mesh was kept)."""
    import trimesh

    from datagen import surface_projection as sp

    a, b = box_cells
    assert sp.object_mesh(a.obj) is sp.object_mesh(b.obj)
    surf = sp.CellSurface(a)
    mesh = a.obj.mesh
    normals = np.asarray(mesh.face_normals, float)
    v, f, parent = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, sp.CLEAR_EDGE_M, max_iter=20,
                                                    return_index=True)
    ok = sp.clear_at(a, np.asarray(v, float)[f].reshape(-1, 3), np.repeat(normals[parent], 3, axis=0))
    ok = ok.reshape(-1, 3).all(1)
    assert 0 < ok.sum() < len(ok)  # the box stands on the table: part of it is not clear
    assert np.array_equal(surf.clear_mesh.faces, f[ok]) and np.array_equal(surf.clear_normals, normals[parent][ok])
    _, _, q = lifted(a, 30)
    hidden = np.flatnonzero(~a.clear_of_obstacles)[:30]
    pts = np.concatenate([q, a.pts[hidden] - 0.002 * a.nrm[hidden]])
    fresh = trimesh.Trimesh(v, f[ok], process=False)
    for got, want in zip(trimesh.proximity.closest_point(surf.clear_mesh, pts),
                         trimesh.proximity.closest_point(fresh, pts)):
        assert np.array_equal(got, want)
    for got, want in zip(trimesh.proximity.closest_point(surf.mesh, pts), trimesh.proximity.closest_point(mesh, pts)):
        assert np.array_equal(got, want)


def test_the_check_and_the_completion_check_pass_the_projection_on(box_cells):
    """``check_grasps`` and ``certify_completions`` report the contacts where the chosen
    projection put them: the exact feet with ``mesh``, the nearest samples with ``samples``."""
    from datagen.grasp_check import check_grasps
    from train.completion import certify_completions

    cell = box_cells[1]
    feet, _, q = lifted(box_cells[0], 10)  # feet drawn from the other cell's samples
    tips = q.reshape(2, 5, 3)
    act = np.ones((2, 5), bool)
    fixed = np.zeros((2, 5), bool)
    near = cell.pts[project(cell, q)[0]].reshape(2, 5, 3)
    for how, want in (("mesh", feet.reshape(2, 5, 3)), ("samples", near)):
        r = check_grasps(cell, tips, act, restarts=2, projection=how)
        assert np.abs(r.contacts - want).max() < 1e-9
        r = certify_completions(cell, tips, act, fixed, 2, 0, check=CompletionCheck(projection=how))
        assert np.abs(r.contacts - want).max() < 1e-9
    assert np.abs(near - feet.reshape(2, 5, 3)).max() > 1e-4  # the two differ here


def test_a_cell_judged_by_the_pad_rule_must_say_so():
    """A ruler lying on the table, its samples judged by the pad rule: projecting onto its mesh
    follows the rule the cell records (every cell records its own), and a cell whose record
    names another rule than its samples were judged by is a clear error rather than a silent
    second rule."""
    params = resolve_params(profile="smoke")
    wrong = PreparedCell("ruler", "table", (1.0, 1.0, 1.0), 0, params, None, contact_rule="pad")
    q = wrong.pts[:5] + 0.001 * wrong.nrm[:5]
    wrong.contact_rule = "distance"
    with pytest.raises(ValueError, match="contact rule"):
        project_to_mesh(wrong, q)
    cell = PreparedCell("ruler", "table", (1.0, 1.0, 1.0), 0, params, None, contact_rule="pad")
    assert cell.contact_rule == "pad"
    c, n, clear = project_to_mesh(cell, q)
    assert np.abs(c - cell.pts[:5]).max() < 1e-9 and np.array_equal(clear, cell.clear_of_obstacles[:5])
    assert cell.clear_of_obstacles.any()  # the pad rule lets a pad press its top face
