"""train.generator_metrics: records of generators fitted one mode at a time merge into one."""

from __future__ import annotations

import json

from train.generator_metrics import merge_generator_metrics, write_generator_metrics


def _record(modes: dict, phash: str = "h", eval_s: float = 1.0) -> dict:
    def split(rates):
        return {"by_mode": {m: {"rate": r, "grasps": 2} for m, r in rates.items()}, "mean": None,
                "check_recall_on_dataset_grasps": 0.9}
    return {"params_hash": phash, "dataset_params_hash": "d", "grasps": {"train": 5}, "completion_check": {"a": 1},
            "models": {m: {"fit_s": 1.0} for m in modes}, "modes": list(modes), "completion_eval_s": eval_s,
            "completion_feasibility": {"seen": split(modes), "unseen": split({m: r / 2 for m, r in modes.items()})}}


def test_modes_merge_and_means_are_recomputed():
    got = merge_generator_metrics(_record({"thumb": 0.4}), _record({"both": 0.8, "index": 0.6}, eval_s=2.0))
    assert got["modes"] == ["thumb", "index", "both"]
    assert list(got["completion_feasibility"]["seen"]["by_mode"]) == ["thumb", "index", "both"]
    assert got["completion_feasibility"]["seen"]["mean"] == 0.6
    assert got["completion_feasibility"]["unseen"]["mean"] == 0.3
    assert got["completion_eval_s"] == 3.0


def test_a_refit_mode_replaces_its_own_figures_only():
    old = merge_generator_metrics(_record({"thumb": 0.4}), _record({"index": 0.6}))
    got = merge_generator_metrics(old, _record({"thumb": 0.2}))
    assert got["completion_feasibility"]["seen"]["by_mode"]["thumb"]["rate"] == 0.2
    assert got["completion_feasibility"]["seen"]["by_mode"]["index"]["rate"] == 0.6
    assert got["completion_feasibility"]["seen"]["mean"] == 0.4


def test_other_settings_replace_rather_than_merge(tmp_path):
    write_generator_metrics(tmp_path, _record({"thumb": 0.4}), partial=True)
    new = _record({"index": 0.6}, phash="other")
    assert write_generator_metrics(tmp_path, new, partial=True) == new
    assert json.loads((tmp_path / "metrics.json").read_text())["modes"] == ["index"]
    # a full run never merges
    full = _record({"thumb": 0.1, "index": 0.2, "both": 0.3}, phash="other")
    write_generator_metrics(tmp_path, _record({"thumb": 0.4}, phash="other"), partial=True)
    assert write_generator_metrics(tmp_path, full, partial=False) == full
