"""pregrasp.io.content_hash.source_hash: a code version that edits of docs and layout leave alone."""

from __future__ import annotations

import pytest

from pregrasp.io.content_hash import source_hash

BASE = '''"""Module doc."""

LIMIT = 3
"""Attribute doc."""


def f(x):
    """Function doc."""
    return x + LIMIT  # a comment
'''


def _hash(tmp_path, text: str, name: str = "m.py") -> str:
    (tmp_path / name).write_text(text)
    return source_hash(tmp_path, (name,))


@pytest.mark.parametrize("edit", [
    lambda s: s.replace("Module doc.", "Another module doc."),
    lambda s: s.replace("Attribute doc.", "Longer attribute doc, reworded."),
    lambda s: s.replace("Function doc.", "Function doc,\n    on two lines."),
    lambda s: s.replace("# a comment", "# another comment"),
    lambda s: s.replace("x + LIMIT", "x  +  LIMIT") + "\n\n",
])
def test_docs_comments_and_layout_leave_the_hash(tmp_path, edit):
    base = _hash(tmp_path, BASE)
    assert _hash(tmp_path, edit(BASE)) == base


@pytest.mark.parametrize("edit", [
    lambda s: s.replace("LIMIT = 3", "LIMIT = 4"),
    lambda s: s.replace("x + LIMIT", "x - LIMIT"),
    lambda s: s.replace("def f(x):", "def g(x):"),
    lambda s: s.replace('    """Function doc."""\n', '    """Function doc."""\n    x = str(x)\n'),
])
def test_code_edits_change_the_hash(tmp_path, edit):
    base = _hash(tmp_path, BASE)
    assert _hash(tmp_path, edit(BASE)) != base


def test_other_files_count_by_their_bytes_and_a_missing_pattern_is_an_error(tmp_path):
    assert _hash(tmp_path, "a: 1\n", "c.yaml") != _hash(tmp_path, "a: 1 \n", "c.yaml")
    with pytest.raises(FileNotFoundError):
        source_hash(tmp_path, ("nothing*.py",))


def test_a_planner_code_edit_changes_the_plan_hash_and_a_docstring_edit_does_not(tmp_path, monkeypatch):
    """``eval run`` resumes a run whose hash matches; the hash must follow the planner's code."""
    import shutil
    from pathlib import Path

    import plan.stage as stage
    from pregrasp.params import resolve_params

    repo = Path(stage.__file__).resolve().parents[1]
    for pkg in ("pregrasp", "datagen", "train", "plan"):
        shutil.copytree(repo / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    mppi = tmp_path / "plan" / "mppi.py"
    text = mppi.read_text()
    p = resolve_params(str(repo / "params.yaml"), "smoke")

    def hashes():
        stage.plan_code_version.cache_clear()
        v = stage.plan_code_version(str(tmp_path))
        monkeypatch.setattr(stage, "plan_code_version", lambda: v)
        h = stage.plan_hash(p, tmp_path)
        monkeypatch.undo()
        return v, h

    base = hashes()
    assert base[0] == stage.plan_code_version(str(repo))  # the copy is the code
    mppi.write_text(text.replace('"""', '"""Reworded. ', 1))
    assert hashes() == base
    mppi.write_text(text.replace("noise_m: float = 0.03", "noise_m: float = 0.04", 1))
    changed = hashes()
    assert changed[0] != base[0] and changed[1] != base[1]
    stage.plan_code_version.cache_clear()
