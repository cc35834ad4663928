"""Label-pose manifests: ``manifests/label_poses/<id>.yaml``, scenes and the poses their object
is labelled at (``pregrasp plan-labels --poses-from``).

A pose is the scene's start pose turned by ``turn_deg`` (roll, pitch, yaw about the world axes)
about ``pivot_m`` (world; default the object's origin), then moved by ``move_m`` (world): where a
push the planner should find takes the object, no finger on it. Every scene is labelled at
every pose. Example::

    id: ladder_slides
    scenarios: [ladder_cracker_box_edge]
    poses:
      - {label: x4, move_m: [0.04, 0.0, 0.0]}
      - {label: x4l, move_m: [0.04, 0.0, 0.0], turn_deg: [0.0, 0.0, 8.0]}
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator

from pregrasp.errors import UnknownNameError
from pregrasp.io.yaml_file import load_model
from pregrasp.manifest.experiment_manifest import CELL_PATTERN, Vec3
from pregrasp.manifest.named_file import named_yaml
from pregrasp.manifest.scenario_registry import scenario_names
from pregrasp.manifest.strict_model import FileManifest, StrictModel
from pregrasp.paths import manifests_root


class LabelPose(StrictModel):
    """One pose of a scene's object, relative to its start."""

    label: str = Field(description="Unique within the manifest; names the state's label shard.")
    move_m: Vec3 = Field((0.0, 0.0, 0.0), description="Translation after the turn, world frame, metres.")
    turn_deg: Vec3 = Field((0.0, 0.0, 0.0), description="Roll, pitch, yaw about the world axes, degrees.")
    pivot_m: Vec3 | None = Field(None, description="Centre of the turn, world frame, metres; default the "
                                                   "object's origin at the start.")

    @field_validator("label")
    @classmethod
    def _label_ok(cls, v):
        if not CELL_PATTERN.match(v):
            raise ValueError("label may hold only letters, digits, '_', '.' and '-'")
        return v


class LabelPosesManifest(FileManifest):
    """Scenes x poses to label."""

    id: str = Field(description="Must equal the file name stem.")
    scenarios: list[str] = Field(min_length=1, description="Scenario manifest ids.")
    poses: list[LabelPose] = Field(min_length=1)
    note: str = ""

    @field_validator("poses")
    @classmethod
    def _labels_unique(cls, v):
        labels = [p.label for p in v]
        if len(set(labels)) != len(labels):
            raise ValueError(f"pose labels must differ, got {sorted(set(x for x in labels if labels.count(x) > 1))} "
                             "twice")
        return v


def label_poses_dir(root: Path | None = None) -> Path:
    return (root or manifests_root()) / "label_poses"


def load_label_poses(ref: str | Path, root: Path | None = None) -> tuple[Path, LabelPosesManifest]:
    """(path, manifest) for a name in ``manifests/label_poses`` or a path to a ``.yaml``. Raises
    ManifestError naming the file and field, UnknownNameError listing the valid names (also for
    a scenario the manifest names that does not exist)."""
    path = named_yaml(ref, label_poses_dir(root), "poses-from")
    m = load_model(path, LabelPosesManifest)
    known = scenario_names(root)
    for i, s in enumerate(m.scenarios):
        if s not in known:
            raise UnknownNameError("scenario", s, known, path=path, field=f"scenarios.{i}")
    return path, m
