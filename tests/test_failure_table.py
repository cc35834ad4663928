"""eval.failure_table: where an experiment's paths end, counted from the runs' path records."""

from __future__ import annotations

from eval.failure_table import cell_failures, failure_table


def _path(mode, r_suc=0.0, fails=None, **extra):
    return {"final_mode": mode, "r_suc": r_suc, **({"completion_failures": fails} if fails else {}), **extra}


RUNS = [
    {"cell": "book", "scenario": "bookshelf", "seed": 0, "paths": [
        _path(None, lost_stages=2, blocked=2, object_moved_m=0.0),
        _path("index", fails={"wrench": 15, "spacing": 5}, lost_stages=0, blocked=0, object_moved_m=0.02),
        _path(None, rejected="final speed 0.09 m/s", lost_stages=0, blocked=0, object_moved_m=0.10)]},
    {"cell": "book", "scenario": "bookshelf", "seed": 1, "paths": [
        _path("both", r_suc=0.25, fails={"spacing": 15}, lost_stages=1, blocked=0, object_moved_m=0.04)]},
    {"cell": "old", "scenario": "ruler", "seed": 0, "paths": [_path("thumb", fails={"tip_error": 20})]},
]


def test_a_cell_counts_every_path_of_its_runs():
    f = cell_failures(RUNS[:2])
    assert (f["runs"], f["paths"], f["rejected"]) == (2, 4, 1)
    assert f["no_finger"] == 1  # the rejected path's missing finger is not counted twice
    assert f["modes"] == {"thumb": 0, "index": 1, "both": 1}
    assert (f["lost_stages"], f["blocked"]) == (3, 2)
    assert f["moved_m"] == (0.03, 0.10)
    assert f["completing"] == 1 and f["failed_completions"] == 35
    assert f["first_failures"] == [("spacing", 20), ("wrench", 15)]


def test_fields_older_runs_lack_are_left_out_not_counted_as_zero():
    f = cell_failures(RUNS[2:])
    assert f["lost_stages"] is None and f["moved_m"] is None
    md = failure_table(RUNS)
    rows = [ln for ln in md.splitlines() if ln.startswith("| book") or ln.startswith("| old")]
    assert rows[0] == ("| book | 2 | 4 | 1 | 1 | 0 / 1 / 1 | 3 (2) | 3.0 / 10.0 | 1 | "
                       "35: spacing 0.57, wrench 0.43 |")
    assert rows[1] == "| old | 1 | 1 | 0 | 0 | 1 / 0 / 0 | - | - | 0 | 20: tip_error 1.00 |"


def test_path_end_shares_sum_to_one_per_cell_with_paths():
    from eval.path_ends_plot import PARTS, path_end_shares

    shares = path_end_shares(RUNS)
    assert list(shares) == ["book", "old"]
    assert shares["book"] == {"rejected": 0.25, "no finger": 0.25, "thumb": 0.0, "index": 0.25, "both": 0.25}
    assert all(abs(sum(s[k] for k in PARTS) - 1.0) < 1e-12 for s in shares.values())
    assert path_end_shares([{"cell": "none", "scenario": "x", "seed": 0}])["none"] == dict.fromkeys(PARTS, 0.0)
