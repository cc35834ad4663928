"""A manifest given by name (``<folder>/<name>.yaml``) or by path."""

from __future__ import annotations

from pathlib import Path

from pregrasp.errors import UnknownNameError


def yaml_names(folder: Path) -> list[str]:
    """The names (file stems) of the ``.yaml`` manifests in ``folder``, sorted."""
    return sorted(p.stem for p in Path(folder).glob("*.yaml"))


def named_yaml(ref: str | Path, folder: Path, kind: str) -> Path:
    """The file for ``ref``: a path to a ``.yaml`` (or any existing file) as given, else
    ``folder/<ref>.yaml``; an unknown name raises UnknownNameError listing the valid ones
    (the ``--<kind>`` option being the field at fault)."""
    p = Path(ref)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        return p
    path = Path(folder) / f"{ref}.yaml"
    if not path.is_file():
        raise UnknownNameError(kind, str(ref), yaml_names(folder), field=f"--{kind}")
    return path
