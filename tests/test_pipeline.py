"""Executor, params profiles, the CLI surface, and the DVC `assets` stage."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pregrasp.errors import ManifestError, UnknownNameError
from pregrasp.executor import Failure, LocalProcessExecutor, SerialExecutor, make_executor
from pregrasp.params import resolve_params

ROOT = Path(__file__).resolve().parent.parent


def _square_or_fail(x: int) -> int:
    if x == 3:
        raise ValueError("three is bad")
    return x * x


def test_local_executor_matches_serial_in_order():
    items = list(range(8))
    a = SerialExecutor().map(_square_or_fail, items)
    b = LocalProcessExecutor(2).map(_square_or_fail, items)
    assert [x for x in a if not isinstance(x, Failure)] == [x for x in b if not isinstance(x, Failure)]
    assert isinstance(b[3], Failure) and "three is bad" in b[3].error and b[3].item == 3
    assert b[:3] == [0, 1, 4] and b[4:] == [16, 25, 36, 49]


def _one_thread(x: int) -> int:
    import torch

    torch.set_num_threads(1)  # what the label and plan workers do
    return x


def test_serial_executor_leaves_torch_threads_as_it_found_them():
    import torch

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        assert SerialExecutor().map(_one_thread, [1, 2]) == [1, 2]
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_unknown_executor_backend():
    with pytest.raises(ManifestError, match="unknown executor backend 'slurm'"):
        make_executor({"backend": "slurm"})


def test_profiles_switch(tmp_path, monkeypatch):
    monkeypatch.delenv("PREGRASP_PROFILE", raising=False)
    smoke = resolve_params(ROOT / "params.yaml", "smoke")
    paper = resolve_params(ROOT / "params.yaml", "paper")
    assert smoke["profile"] == "smoke" and paper["profile"] == "paper"
    assert smoke["processing"] == paper["processing"]
    assert smoke["assets"]["objects"] != paper["assets"]["objects"]
    monkeypatch.setenv("PREGRASP_PROFILE", "paper")
    assert resolve_params(ROOT / "params.yaml")["profile"] == "paper"
    with pytest.raises(UnknownNameError, match="unknown profile 'huge'.*paper, smoke"):
        resolve_params(ROOT / "params.yaml", "huge")


def test_profile_overrides_merge_key_by_key(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump({"profile": "a", "processing": {"n_points": 10, "seed": 1},
                                 "profiles": {"a": {"processing": {"n_points": 99}}}}))
    got = resolve_params(p)
    assert got["processing"] == {"n_points": 99, "seed": 1}


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pregrasp.cli.main", *args], capture_output=True, text=True, cwd=cwd)


def test_help_lists_stage_subcommands():
    r = _cli("--help")
    assert r.returncode == 0
    for name in ("assets", "bench"):
        assert name in r.stdout
    r = _cli("assets", "--help")
    for action in ("fetch", "info", "process", "prepare"):
        assert action in r.stdout


def test_unknown_profile_on_cli_is_one_line(tmp_path):
    r = _cli("assets", "prepare", "--params", str(ROOT / "params.yaml"), "--profile", "huge", "--out", str(tmp_path))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "unknown profile 'huge'" in r.stderr
    assert not any(tmp_path.iterdir())


def test_core_does_not_import_stage_packages():
    import ast

    for path in (ROOT / "pregrasp").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for n in names:
                    assert n.split(".")[0] not in {"datagen", "train", "plan", "eval"}, f"{path} imports {n}"


def test_assets_stage_is_deterministic(tmp_path, hand):
    params = tmp_path / "params.yaml"
    base = yaml.safe_load((ROOT / "params.yaml").read_text())
    base["profiles"]["tiny"] = {"assets": {"objects": ["book", "marker", "013_apple"]}}
    params.write_text(yaml.safe_dump(base))
    outs = []
    for run in ("a", "b"):
        r = _cli("assets", "prepare", "--params", str(params), "--profile", "tiny", "--out", str(tmp_path / run))
        assert r.returncode == 0, r.stderr
        outs.append((tmp_path / run / "summary.json").read_bytes())
    assert outs[0] == outs[1]
    summary = yaml.safe_load(outs[0])
    assert sorted(summary["objects"]) == ["013_apple", "book", "marker"]
    assert (tmp_path / "a" / "timings.json").is_file()


def test_dvc_pipeline_declares_assets_stage():
    dvc = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    st = dvc["stages"]["assets"]
    assert st["cmd"].startswith("pregrasp assets prepare")
    assert "profile" in st["params"]
    assert (ROOT / ".dvc").is_dir()


@pytest.mark.parametrize("stage", ["score_labels", "score_labels_mined"])
def test_dvc_reruns_the_labels_on_every_source_their_hash_covers(stage):
    """The label stages keep their output (resumable): DVC must rerun each on an edit of any file
    whose source is in the shards' hash, and each such file must exist."""
    from train.score_labels import LABEL_SOURCES, code_version

    deps = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][stage]["deps"]
    for pat in LABEL_SOURCES:
        files = sorted(ROOT.glob(pat))
        assert files, pat
        for f in files:
            rel = f.relative_to(ROOT).as_posix()
            assert any(rel == d or rel.startswith(d.rstrip("/") + "/") for d in deps), rel
    assert len(code_version()) == 16
