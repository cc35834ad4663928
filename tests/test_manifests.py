"""Object manifests: the registry validates, and bad input gives one-line errors naming file and field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pregrasp.errors import ManifestError, PregraspError, UnknownNameError
from pregrasp.manifest.object_registry import ObjectRegistry, load_object_manifest, resolve_object

REGISTRY = ObjectRegistry()


def test_registry_has_enough_graspable_ycb_objects():
    ycb = [m for m in REGISTRY if m.mesh.source == "ycb"]
    assert len(ycb) >= 16
    procedural = {m.mesh.shape for m in REGISTRY if m.is_procedural}
    assert {"box", "cylinder", "dish"} <= procedural


@pytest.mark.parametrize("object_id", REGISTRY.ids())
def test_every_manifest_is_valid(object_id):
    m = REGISTRY.get(object_id)
    assert REGISTRY.path(object_id).stem == m.id
    assert 0 < m.mass_kg < 5 and 0 < m.friction_mu <= 1.5
    assert m.note, "every object carries a short note"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = "id: {id}\nmesh: {{source: ycb, ycb_id: 013_apple}}\nmass_kg: 0.068\nfriction_mu: 0.5\nnote: x\n"


@pytest.mark.parametrize(
    "body, field, words",
    [
        ("id: bad\nmesh: {source: ycb, ycb_id: 013_apple}\nmass_kg: -1\nfriction_mu: 0.5\n", "mass_kg",
         "greater than 0"),
        ("id: bad\nmesh: {source: ycb, ycb_id: 013_apple}\nmass_kg: 1\nfriction_mu: 0.5\ncolour: red\n", "colour",
         "unknown field"),
        ("id: bad\nmesh: {source: procedural, shape: cone}\nmass_kg: 1\nfriction_mu: 0.5\n", "mesh", "source must be"),
        ("id: bad\nmesh: {source: ycb}\nmass_kg: 1\nfriction_mu: 0.5\n", "mesh.ycb_id", "required"),
        ("id: other\nmesh: {source: ycb, ycb_id: 013_apple}\nmass_kg: 1\nfriction_mu: 0.5\n", "id", "file name"),
        ("id: bad\nmesh: {source: procedural, shape: box, extents_m: [0.1, 0, 0.1]}\nmass_kg: 1\nfriction_mu: 0.5\n",
         "mesh.extents_m", "> 0"),
    ],
)
def test_bad_fields_name_file_and_field(tmp_path, body, field, words):
    p = _write(tmp_path, "bad.yaml", body)
    with pytest.raises(ManifestError) as e:
        load_object_manifest(p)
    msg = str(e.value)
    assert str(p) in msg and f"field '{field}'" in msg and words in msg
    assert "\n" not in msg


def test_bad_yaml_and_missing_file(tmp_path):
    p = _write(tmp_path, "broken.yaml", "id: [unclosed\n")
    with pytest.raises(ManifestError, match="not valid YAML"):
        load_object_manifest(p)
    with pytest.raises(ManifestError, match="file not found"):
        load_object_manifest(tmp_path / "nope.yaml")


def test_unknown_object_lists_valid_ids():
    with pytest.raises(UnknownNameError) as e:
        REGISTRY.get("999_teapot")
    assert "999_teapot" in str(e.value) and "013_apple" in str(e.value)


def test_unknown_ycb_mesh_lists_valid(tmp_path):
    from pregrasp.geometry.processed_object import process_object

    p = _write(tmp_path, "teapot.yaml", GOOD.format(id="teapot").replace("013_apple", "999_teapot"))
    with pytest.raises(UnknownNameError, match="unknown YCB mesh '999_teapot'.*002_master_chef_can"):
        process_object(load_object_manifest(p), cache_dir=tmp_path)


def test_file_mesh_paths_resolve_relative_to_manifest(tmp_path):
    p = _write(tmp_path, "mine.yaml", "id: mine\nmesh: {source: file, path: meshes/mine.stl}\nmass_kg: 0.1\n"
                                      "friction_mu: 0.5\n")
    m = resolve_object(str(p))
    assert m.mesh.path == (tmp_path / "meshes" / "mine.stl").resolve()


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "pregrasp.cli.main", *args], capture_output=True, text=True, env=env)


def test_cli_missing_mesh_is_one_line_nonzero(tmp_path):
    p = _write(tmp_path, "ghost.yaml", "id: ghost\nmesh: {source: file, path: ghost.stl}\nmass_kg: 0.1\n"
                                       "friction_mu: 0.5\n")
    r = _cli("assets", "process", str(p))
    assert r.returncode == PregraspError.exit_code
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert "ghost.stl" in lines[0] or "ghost.yaml" in lines[0]
    assert "mesh file not found" in lines[0] and "mesh.path" in lines[0]


def test_cli_bad_field_is_one_line_nonzero(tmp_path):
    p = _write(tmp_path, "heavy.yaml", GOOD.format(id="heavy").replace("0.068", "abc"))
    r = _cli("assets", "process", str(p))
    assert r.returncode == PregraspError.exit_code
    assert "Traceback" not in r.stderr and "field 'mass_kg'" in r.stderr and str(p) in r.stderr


def test_cli_unknown_object_is_one_line_nonzero():
    r = _cli("assets", "process", "999_teapot")
    assert r.returncode == PregraspError.exit_code
    assert "unknown object '999_teapot'" in r.stderr and "Traceback" not in r.stderr


def test_label_pose_manifests_load_and_bad_ones_name_the_file_and_field(tmp_path):
    from pregrasp.errors import ManifestError, UnknownNameError
    from pregrasp.manifest.label_poses_manifest import label_poses_dir, load_label_poses
    from pregrasp.manifest.named_file import yaml_names

    for name in yaml_names(label_poses_dir()):  # every shipped one is valid
        path, m = load_label_poses(name)
        assert m.id == path.stem and len({p.label for p in m.poses}) == len(m.poses)
    (tmp_path / "twice.yaml").write_text("id: twice\nscenarios: [sanity_foam_brick]\n"
                                         "poses: [{label: a}, {label: a, move_m: [0.01, 0, 0]}]\n")
    with pytest.raises(ManifestError, match=r"twice\.yaml.*poses"):
        load_label_poses(tmp_path / "twice.yaml")
    (tmp_path / "unit.yaml").write_text("id: unit\nscenarios: [sanity_foam_brick]\n"
                                        "poses: [{label: a, move_m: [0.01, 0]}]\n")
    with pytest.raises(ManifestError, match=r"unit\.yaml.*poses\.0\.move_m"):
        load_label_poses(tmp_path / "unit.yaml")
    (tmp_path / "nowhere.yaml").write_text("id: nowhere\nscenarios: [no_such_scene]\nposes: [{label: a}]\n")
    with pytest.raises(UnknownNameError, match=r"scenarios\.0.*no_such_scene"):
        load_label_poses(tmp_path / "nowhere.yaml")
    with pytest.raises(UnknownNameError, match="ladder_slides"):  # an unknown name lists the valid ones
        load_label_poses("no_such_poses")
