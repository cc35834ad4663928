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
