"""Every module of the project imports: a module no other test reaches (plan.baseline once had a
syntax error that the suite and the demo pipeline both missed) still fails here."""

from __future__ import annotations

import importlib
import pkgutil

import pytest

PACKAGES = ("pregrasp", "datagen", "train", "plan", "eval")


def _modules():
    for name in PACKAGES:
        pkg = importlib.import_module(name)
        yield name
        for m in pkgutil.walk_packages(pkg.__path__, prefix=f"{name}."):
            yield m.name


@pytest.mark.parametrize("module", sorted(_modules()))
def test_module_imports(module):
    pytest.importorskip("torch")
    importlib.import_module(module)
