"""Experiment manifests: ``manifests/experiments/<id>.yaml``, one paper table each.

An experiment is a list of cells; each cell is one plan-run configuration, given as overrides of
the profile's plan settings, and is run once per seed. Cell ``name`` is the run folder
(``OUT/<experiment>/<cell>/seed<S>/``); ``row`` groups cells for ``--row`` (default: the
scenario). Overrides:

- ``object_scale``: per-axis factors in the object frame, MULTIPLIED with the scenario manifest's
  own ``scale`` (so ``[1, 1, 1]`` is the scenario as written; every manifest in this repository has
  scale 1, so the factor is also the absolute scale);
- ``score_variant``: which score network ranks the contact graph (``full``, ``no_sdf``,
  ``no_shape``, ``no_pretrain``);
- ``motion_order``: keyframe order of the hand-motion solve (``reverse`` or ``forward``); also
  enables the motion module for that run;
- ``baseline``: run the direct-grasp baseline (no pregrasp, :mod:`plan.baseline`) instead of the
  planner;
- ``path``: a hand-picked contact path (``plan.path``: one [thumb, index] triangle pair per
  stage), tried alone instead of the graph's;
- ``plan``: any other keys of the profile's ``plan`` settings, merged key by key (a key the
  profile does not have is an error, so a misspelt one cannot be silently ignored).

Example::

    id: ablation
    table: ablation
    seeds: [0, 1, 2]
    budget_paths: 10
    cells:
      - {name: plate-full, scenario: plate, row: full, score_variant: full}
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from pregrasp.manifest.strict_model import FileManifest, StrictModel

CELL_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")

Vec3 = Annotated[tuple[float, float, float], Field(description="x, y, z")]
ScoreVariant = Literal["full", "no_sdf", "no_shape", "no_pretrain"]
MotionOrder = Literal["reverse", "forward"]
TableKind = Literal["main", "scale", "ablation", "ik_order", "baseline"]


class Cell(StrictModel):
    """One plan-run configuration of an experiment (run once per seed)."""

    name: str = Field(description="Unique within the experiment; the run folder's name.")
    scenario: str = Field(description="Scenario manifest id.")
    row: str | None = Field(None, description="Selection group for --row; default: the scenario.")
    object_scale: Vec3 = Field((1.0, 1.0, 1.0), description="Per-axis factors (object frame), multiplied "
                                                            "with the scenario's scale; dimensionless.")
    score_variant: ScoreVariant | None = Field(None, description="Score network; default: plan.score_variant.")
    motion_order: MotionOrder | None = Field(None, description="Hand-motion keyframe order; enables the motion "
                                                               "module. Default: the module's own setting.")
    baseline: bool = Field(False, description="Direct five-finger grasp at the initial pose, no pregrasp.")
    path: list[tuple[int, int]] | None = Field(None, description="A hand-picked contact path (plan.path): "
                                                                 "[thumb, index] triangles per stage.")
    plan: dict[str, Any] = Field(default_factory=dict, description="Further plan settings, merged key by key "
                                                                   "into the profile's.")

    @field_validator("name")
    @classmethod
    def _name_ok(cls, v):
        if not CELL_PATTERN.match(v):
            raise ValueError("name may hold only letters, digits, '_', '.' and '-'")
        return v

    @field_validator("object_scale")
    @classmethod
    def _scale_ok(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("every scale factor must be positive")
        return v

    @property
    def row_label(self) -> str:
        return self.row or self.scenario

    def plan_overrides(self) -> dict:
        """The keys this cell sets in ``params['plan']`` (the run's hash covers them)."""
        out: dict = {}
        if self.object_scale != (1.0, 1.0, 1.0):
            out["object_scale"] = [float(x) for x in self.object_scale]
        if self.score_variant is not None:
            out["score_variant"] = self.score_variant
        if self.motion_order is not None:
            out["motion"] = {"order": self.motion_order, "enabled": True}
        if self.baseline:
            out["baseline"] = True
        if self.path is not None:
            out["path"] = [[int(t), int(i)] for t, i in self.path]
        return {**self.plan, **out}


class ExperimentManifest(FileManifest):
    """One experiment (paper table): cells x seeds of plan runs."""

    id: str = Field(description="Experiment name; must equal the file name stem.")
    table: TableKind = Field(description="Which table lays out its runs.")
    title: str = Field("", description="Heading in the report.")
    seeds: list[int] = Field([0, 1, 2], min_length=1, description="Default seeds (params eval.seeds overrides).")
    budget_paths: int | None = Field(None, ge=1, description="Paths tried per run; default: plan.budget_paths.")
    cells: list[Cell] = Field(min_length=1)
    note: str = ""

    @field_validator("seeds")
    @classmethod
    def _seeds_ok(cls, v):
        if len(set(v)) != len(v) or min(v) < 0:
            raise ValueError("seeds must be distinct and non-negative")
        return v

    @model_validator(mode="after")
    def _unique_cells(self):
        seen = set()
        for c in self.cells:
            if c.name in seen:
                raise ValueError(f"duplicate cell name '{c.name}'")
            seen.add(c.name)
        return self
