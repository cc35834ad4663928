"""What every manifest model shares: unknown keys refused, values frozen, and an ``id`` that must
equal the manifest file's stem (the loaders pass the file as validation context ``path``)."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def id_is_file_stem(v: str, info: ValidationInfo) -> str:
    """``v``, or ValueError when the manifest file being validated has another stem."""
    manifest = (info.context or {}).get("path")
    if manifest is not None and Path(manifest).stem != v:
        raise ValueError(f"id must equal the file name stem '{Path(manifest).stem}'")
    return v


class FileManifest(StrictModel):
    """A manifest read from ``<id>.yaml``: its ``id`` field (declared by the subclass, with its
    own description and checks) must equal the file's stem."""

    @field_validator("id", check_fields=False)
    @classmethod
    def _id_is_file_stem(cls, v, info: ValidationInfo):
        return id_is_file_stem(v, info)
