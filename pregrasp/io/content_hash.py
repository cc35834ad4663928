"""Stable content hashes for cache keys."""

from __future__ import annotations

import ast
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


def python_source_key(text: str) -> bytes:
    """What of a Python module's source decides its behaviour: the syntax tree without docstrings
    (comments and layout are not in the tree). Written here rather than hashing the bytes: an edit
    of a docstring or a comment in the completion check relabelled every score cell (35 minutes
    on the paper profile) although no label could change."""
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        body = node.body
        # the docstring, and attribute docstrings (a string statement right after an assignment)
        node.body = [b for i, b in enumerate(body)
                     if not (isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                             and isinstance(b.value.value, str)
                             and (i == 0 or isinstance(body[i - 1], (ast.Assign, ast.AnnAssign))))] or [ast.Pass()]
    return ast.dump(tree, annotate_fields=False, include_attributes=False).encode()


def source_hash(root: str | Path, patterns: tuple[str, ...], length: int = 16) -> str:
    """Hash of the names and content of the files under ``root`` matching the glob ``patterns``
    (relative paths, sorted): a code version for records whose content that source decides. A
    ``.py`` file counts by :func:`python_source_key` (docstrings, comments and layout left out),
    any other by its bytes. A pattern that matches nothing raises ``FileNotFoundError`` (a renamed
    file would otherwise drop out of the hash silently)."""
    root = Path(root)
    h = hashlib.sha256()
    for pat in patterns:
        files = sorted(root.glob(pat))
        if not files:
            raise FileNotFoundError(f"no source file matches {pat!r} under {root}")
        for f in files:
            h.update(f.relative_to(root).as_posix().encode())
            data = f.read_bytes()
            h.update(python_source_key(data.decode()) if f.suffix == ".py" else data)
    return h.hexdigest()[:length]
