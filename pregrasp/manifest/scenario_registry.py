"""Scenarios by name (``manifests/scenarios/<id>.yaml``) or by path, validated."""

from __future__ import annotations

from pathlib import Path

from pregrasp.errors import ManifestError
from pregrasp.io.yaml_file import load_model
from pregrasp.manifest.named_file import named_yaml, yaml_names
from pregrasp.manifest.scenario_manifest import ScenarioManifest
from pregrasp.paths import manifests_root


def scenarios_dir(root: Path | None = None) -> Path:
    return (root or manifests_root()) / "scenarios"


def scenario_names(root: Path | None = None) -> list[str]:
    return yaml_names(scenarios_dir(root))


def load_scenario(ref: str | Path, root: Path | None = None) -> tuple[Path, ScenarioManifest]:
    """(path, manifest) for a scenario name or a path to a ``.yaml`` file."""
    path = named_yaml(ref, scenarios_dir(root), "scenario")
    m = load_model(path, ScenarioManifest)
    if path.stem != m.id:
        raise ManifestError(f"id '{m.id}' differs from the file name '{path.stem}'", path=path, field="id")
    return path, m
