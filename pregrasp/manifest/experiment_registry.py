"""Experiments by name (``manifests/experiments/<id>.yaml``) or by path, validated; every
cell's scenario must exist."""

from __future__ import annotations

from pathlib import Path

from pregrasp.errors import UnknownNameError
from pregrasp.io.yaml_file import load_model
from pregrasp.manifest.experiment_manifest import ExperimentManifest
from pregrasp.manifest.scenario_registry import scenario_names
from pregrasp.paths import manifests_root


def experiments_dir(root: Path | None = None) -> Path:
    return (root or manifests_root()) / "experiments"


def experiment_names(root: Path | None = None) -> list[str]:
    return sorted(p.stem for p in experiments_dir(root).glob("*.yaml"))


def load_experiment(ref: str | Path, root: Path | None = None) -> tuple[Path, ExperimentManifest]:
    """(path, manifest) for an experiment name or a path to a ``.yaml`` file. Raises
    ManifestError naming the file and field, UnknownNameError listing the valid names."""
    p = Path(ref)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        path = p
    else:
        path = experiments_dir(root) / f"{ref}.yaml"
        if not path.is_file():
            raise UnknownNameError("experiment", str(ref), experiment_names(root), field="--experiment")
    m = load_model(path, ExperimentManifest)
    known = scenario_names(root)
    for i, c in enumerate(m.cells):
        if c.scenario not in known:
            raise UnknownNameError("scenario", c.scenario, known, path=path, field=f"cells.{i}.scenario")
    return path, m
