"""The Ray backend against the local one: the same results in item order, the same per-item
Failures, byte-identical datagen shards and (slow) score-label shards; plus the CLI switch and
the missing-extra error.

One local Ray instance (2 CPUs, no dashboard) serves the module and is shut down after it. The
functions below are sent to the workers by value (Ray workers, unlike the local pool's, do not
get this test folder on their import path).
"""

from __future__ import annotations

import copy
import sys
import time
from pathlib import Path

import pytest

from pregrasp.errors import MissingExtraError
from pregrasp.executor import Failure, LocalProcessExecutor, make_executor
from pregrasp.params import resolve_params

ROOT = Path(__file__).resolve().parent.parent


def _square_slow_first(x: int) -> int:
    """x * x; the first items finish last (so item order is not completion order); 3 fails."""
    time.sleep(0.4 if x < 2 else 0.0)
    if x == 3:
        raise ValueError("three is bad")
    return x * x


@pytest.fixture(scope="module")
def ray_instance():
    ray = pytest.importorskip("ray")
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    t = time.perf_counter()
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="warning")
    print(f"\nray start: {time.perf_counter() - t:.1f} s")
    yield ray
    ray.shutdown()
    ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def test_results_and_failures_match_the_local_backend(ray_instance):
    items = list(range(7))
    local = LocalProcessExecutor(2).map(_square_slow_first, items)
    got = make_executor({"backend": "ray", "workers": 2}).map(_square_slow_first, items, desc="ray")
    assert got == local  # values in item order, and the Failure field by field (item, error, traceback)
    assert got[:3] == [0, 1, 4] and got[4:] == [16, 25, 36]
    f = got[3]
    assert isinstance(f, Failure) and f.item == 3 and f.error == "ValueError: three is bad"
    assert "_square_slow_first" in f.traceback and f.traceback.strip().endswith("ValueError: three is bad")
    assert ray_instance.is_initialized()  # an instance it did not start is left running
    assert make_executor({"backend": "ray"}).map(_square_slow_first, []) == []


def test_datagen_shards_are_byte_identical_to_local(ray_instance, tmp_path, hand):
    """The real generator, two cells of one object: ray and local write the same shard bytes."""
    from datagen.stage import run_datagen

    p = copy.deepcopy(resolve_params(ROOT / "params.yaml", "smoke"))
    p["datagen"].update({"objects": ["036_wood_block"], "contexts": ["table", "edge"],
                         "scales": [[1.0, 1.0, 1.0]], "grasps_per_cell": 4, "max_attempts_per_cell": 400})
    walls = {}
    for backend in ("local", "ray"):
        p["executor"] = {"backend": backend, "workers": 2}
        s = run_datagen(p, tmp_path / backend)
        assert len(s["done"]) == 2 and not s["failed"] and s["grasps"] > 0
        walls[backend] = s["wall_s"]
    print(f"\ndatagen wall: local {walls['local']} s, ray {walls['ray']} s (instance already running)")

    def deterministic(out: Path) -> dict[str, bytes]:
        files = sorted((out / "shards").iterdir())
        return {f.name: f.read_bytes() for f in files if not f.name.endswith(".timing.json")}

    a, b = deterministic(tmp_path / "local"), deterministic(tmp_path / "ray")
    assert len(a) == 4 and a == b  # two cells x (.npz, .json)
    assert (tmp_path / "local" / "dataset.json").read_bytes() == (tmp_path / "ray" / "dataset.json").read_bytes()


def test_ray_address_option_selects_the_ray_backend():
    from pregrasp.cli.executor_option import apply_executor_options
    from pregrasp.cli.main import build_parser

    params = {"executor": {"backend": "local", "workers": 2}, "datagen": {}}
    parser = build_parser()
    for argv in (["datagen", "--out", "o"], ["train", "labels", "--out", "o"], ["plan-stage", "--out", "o"]):
        args = parser.parse_args([*argv, "--ray-address", "ray://head:10001"])
        got = apply_executor_options(params, args)
        assert got["executor"] == {"backend": "ray", "workers": 2, "ray_address": "ray://head:10001"}, argv
        assert params["executor"]["backend"] == "local"  # the resolved params are not changed in place
        assert apply_executor_options(params, parser.parse_args(argv)) is params  # no option: as it was


def test_missing_ray_is_a_one_line_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(MissingExtraError) as err:
        make_executor({"backend": "ray"})
    msg = err.value.one_line()
    assert msg == "'ray' is not installed; install it with: pip install -e '.[ray]'"


@pytest.mark.slow
def test_score_labels_are_byte_identical_to_local(ray_instance, tmp_path, hand):
    """A tiny dataset and generators, then the labels stage under both backends: the same bytes."""
    pytest.importorskip("torch")
    from test_train_stages import _tiny

    from datagen.stage import run_datagen
    from train.cvae_stage import run_train_cvae
    from train.score_labels import run_score_labels

    p = _tiny(["036_wood_block"])
    run_datagen(p, tmp_path / "datagen")
    run_train_cvae(p, tmp_path / "datagen", tmp_path / "cvae", progress=False)
    walls = {}
    for backend in ("local", "ray"):
        t = time.perf_counter()
        run_score_labels({**p, "executor": {"backend": backend, "workers": 2}}, tmp_path / "datagen",
                         tmp_path / "cvae", tmp_path / backend)
        walls[backend] = round(time.perf_counter() - t, 1)
    print(f"\nscore labels wall: local {walls['local']} s, ray {walls['ray']} s")

    def deterministic(out: Path) -> dict[str, bytes]:
        files = sorted((out / "shards").iterdir())
        return {f.name: f.read_bytes() for f in files if not f.name.endswith(".timing.json")}

    a, b = deterministic(tmp_path / "local"), deterministic(tmp_path / "ray")
    assert len(a) == 4 and a == b  # (table, free) x (.npz, .json)
    assert (tmp_path / "local" / "labels.json").read_bytes() == (tmp_path / "ray" / "labels.json").read_bytes()
