"""Stable content hashes for cache keys."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any


def file_sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def params_hash(obj: Any, length: int = 16) -> str:
    """Hash of a JSON-serializable value, independent of dict key order."""
    blob = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:length]


def source_hash(root: str | Path, patterns: tuple[str, ...], length: int = 16) -> str:
    """Hash of the names and bytes of the files under ``root`` matching the glob ``patterns``
    (relative paths, sorted): a code version for records whose content that source decides.
    A pattern that matches nothing raises ``FileNotFoundError`` (a renamed file would otherwise
    drop out of the hash silently)."""
    root = Path(root)
    h = hashlib.sha256()
    for pat in patterns:
        files = sorted(root.glob(pat))
        if not files:
            raise FileNotFoundError(f"no source file matches {pat!r} under {root}")
        for f in files:
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:length]
