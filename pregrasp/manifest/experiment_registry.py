"""Experiments by name (``manifests/experiments/<id>.yaml``) or by path, validated; every
cell's scenario must exist."""

from __future__ import annotations

from pathlib import Path

from pregrasp.errors import UnknownNameError
from pregrasp.io.yaml_file import load_model
from pregrasp.manifest.experiment_manifest import ExperimentManifest
from pregrasp.manifest.named_file import named_yaml, yaml_names
from pregrasp.manifest.scenario_registry import scenario_names
from pregrasp.paths import manifests_root


def experiments_dir(root: Path | None = None) -> Path:
    return (root or manifests_root()) / "experiments"


def experiment_names(root: Path | None = None) -> list[str]:
    return yaml_names(experiments_dir(root))


def load_experiment(ref: str | Path, root: Path | None = None) -> tuple[Path, ExperimentManifest]:
    """(path, manifest) for an experiment name or a path to a ``.yaml`` file. Raises
    ManifestError naming the file and field, UnknownNameError listing the valid names."""
    path = named_yaml(ref, experiments_dir(root), "experiment")
    m = load_model(path, ExperimentManifest)
    known = scenario_names(root)
    for i, c in enumerate(m.cells):
        if c.scenario not in known:
            raise UnknownNameError("scenario", c.scenario, known, path=path, field=f"cells.{i}.scenario")
    return path, m
