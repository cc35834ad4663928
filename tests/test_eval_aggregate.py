"""Aggregation of planning runs on hand-made runs: mean, std, NA, and the main table."""

from __future__ import annotations

import pytest

from eval.aggregate import aggregate, fmt
from eval.main_table import main_table


def _run(success, r_suc, n_path, wall=10.0, certified=True):
    return {"scenario": "plate", "success": success, "r_suc": r_suc, "n_path": n_path, "wall_time_s": wall,
            "certification": {"certified": certified, "max_penetration_fingertip_object_m": 0.001,
                              "max_penetration_object_environment_m": 0.002}}


def test_mean_std_over_successful_runs():
    a = aggregate([_run(True, 0.8, 1), _run(True, 0.6, 3), _run(False, 0.0, 10, certified=False)])
    assert a["runs"] == 3 and a["successes"] == 2 and a["certified"] == 2
    assert a["r_suc"][0] == pytest.approx(0.7) and a["r_suc"][1] == pytest.approx(0.141421, abs=1e-5)
    assert a["n_path"] == pytest.approx((2.0, 1.414214), abs=1e-5)
    assert a["max_penetration_m"] == pytest.approx(0.002)
    assert fmt(a["r_suc"]) == "0.700 (0.141)"


def test_all_failed_is_na():
    a = aggregate([_run(False, 0.0, 10), _run(False, 0.0, 10)])
    assert a["r_suc"] is None and fmt(a["r_suc"]) == "NA" and fmt(a["n_path"]) == "NA"


def test_main_table_has_paper_numbers():
    md = main_table({"plate": [_run(True, 0.8, 1)]})
    assert "| plate | 1 | 1 | 0.800 (0.000) | 0.800 (0.050) | +0.000 |" in md


def test_main_table_difference_column():
    md = main_table({"bookshelf": [_run(True, 0.5, 1)], "ruler": [_run(False, 0.0, 10)],
                     "attic": [_run(True, 0.4, 2)]})
    head = md.splitlines()[0].split(" | ")
    assert head[4:9] == ["r_suc (paper)", "r_suc diff", "N_path (ours)", "N_path (paper)", "N_path diff"]
    assert ("| bookshelf | 1 | 1 | 0.500 (0.000) | 0.917 (0.058) | -0.417 | 1.000 (0.000) | 1.667 (1.155) | "
            "-0.667 |") in md
    assert "| ruler | 1 | 0 | NA | 0.817 (0.144) | NA | NA | 3.333 (1.528) | NA |" in md  # every run failed
    assert "| attic | 1 | 1 | 0.400 (0.000) | - | - | 2.000 (0.000) | - | - |" in md  # no paper number


def test_mcap_round_trip(tmp_path):
    pytest.importorskip("mcap")
    import numpy as np

    from eval.mcap_log import read_metrics, read_tables, write_experiment

    runs = [_run(True, 0.8, 1) | {"seed": 0}, _run(False, 0.0, 10) | {"seed": 1}]
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, 2, 3] = np.linspace(0, 0.1, 5)
    traj = {"object_pose": T, "tips": np.zeros((5, 2, 3))}
    p = write_experiment(tmp_path / "main.mcap", runs, {"main": main_table({"plate": runs})}, [traj, None])
    assert read_metrics(p) == json_round(runs)
    assert "plate" in read_tables(p)["main"]
    from mcap.reader import make_reader

    with open(p, "rb") as f:
        topics = {c.topic: s.name for s, c, _ in make_reader(f).iter_messages()}
    assert topics["/plate/seed0/object"] == "foxglove.FrameTransforms"
    assert topics["/plate/seed0/fingertips"] == "foxglove.SceneUpdate"


def json_round(x):
    import json

    return json.loads(json.dumps(x))

def test_holding_force_is_the_median_over_successful_runs_that_balance():
    def lifted(success, force, balanced=True, held=False):
        r = _run(success, 0.5 if success else 0.0, 1 if success else 10)
        r["lift"] = {"held": held, "holding_force_N": force, "holding_balanced": balanced}
        return r

    a = aggregate([lifted(True, 4.0, held=True), lifted(True, 30.0), lifted(True, 900.0, balanced=False),
                   lifted(True, 10.0), lifted(False, 1.0)])
    assert a["lift_held"] == 1 and a["holding_force_N"] == pytest.approx(10.0)  # of 4, 30, 10
    assert aggregate([lifted(True, 5.0, balanced=False)])["holding_force_N"] is None
    md = main_table({"plate": [lifted(True, 4.0), lifted(True, 6.0)]})
    assert md.splitlines()[0].endswith("| lift held | holding N |") and "| 0 | 5.0 |" in md
