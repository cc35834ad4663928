"""Grasp-and-lift in SAPIEN: certified grasps of a box (the foam brick) on a table lift it; the
same hand with its fingers driven open does not."""

from __future__ import annotations


def test_lift_holds_for_a_certified_box_grasp_and_fails_open(foam_brick_grasps):
    from plan.grasp_lift import lift_test

    cell, b = foam_brick_grasps
    runs = [lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu) for q in b.hand_q]
    assert sum(r["held"] for r in runs) >= 0.6 * len(runs), [(r["rise_m"], r["slip_m"]) for r in runs]
    held = next(r for r in runs if r["held"])
    assert held["rise_m"] >= 0.08 and held["wrist_rise_m"] >= 0.095
    for q in b.hand_q[:3]:
        r = lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu, open_fingers=True)
        assert not r["held"] and abs(r["rise_m"]) < 0.02


def test_every_lift_reports_the_force_its_certified_contacts_need(foam_brick_grasps):
    """The figure beside ``held``: the brick (28 g) needs a few newtons at the grasp's touching
    fingers; the same grasps on a brick 40 times heavier need more than twice that (the 1 N grip
    floor dominates the light one); with the fingers driven open nothing is held, the figure
    still reported."""
    from dataclasses import replace

    from plan.grasp_lift import lift_test

    cell, b = foam_brick_grasps
    runs = [lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, q, cell.obj.friction_mu) for q in b.hand_q[:3]]
    assert all(len(r["touching"]) >= 3 and r["holding_balanced"] for r in runs), runs
    assert all(1.0 <= r["holding_force_N"] < 10.0 for r in runs)  # at least the grip, far under a hand's strength
    assert all(0.0 <= r["settle_drift_m"] < 0.05 for r in runs)
    heavy = replace(cell.obj, mass_kg=40 * cell.obj.mass_kg)
    r = lift_test(cell.hand, heavy, cell.T, cell.ctx.boxes, b.hand_q[0], cell.obj.friction_mu)
    assert r["holding_balanced"] and r["holding_force_N"] > 2 * runs[0]["holding_force_N"]
    r = lift_test(cell.hand, cell.obj, cell.T, cell.ctx.boxes, b.hand_q[0], cell.obj.friction_mu, open_fingers=True)
    assert not r["held"] and r["holding_force_N"] == runs[0]["holding_force_N"]
    assert r["settle_drift_m"] > runs[0]["settle_drift_m"] + 0.01  # opened fingers leave their contacts


def test_plan_lift_lifts_a_dataset_cell_and_refuses_an_unknown_one_in_one_line(foam_brick_grasps, tmp_path, capsys):
    import json

    from datagen.dataset import dataset_manifest, write_dataset_manifest
    from datagen.shard_io import write_shard
    from pregrasp.cli.main import main
    from pregrasp.params import resolve_params

    cell, b = foam_brick_grasps
    meta = write_shard(tmp_path / "ds" / "shards", b, seed=0, params_hash="test")
    key = "061_foam_brick__table__s1.000-1.000-1.000"
    write_dataset_manifest(tmp_path / "ds", dataset_manifest([meta], planned=[key], failed={},
                                                             params=resolve_params("params.yaml", "smoke"),
                                                             params_hash="test", hand_urdf="hand.urdf"))
    out = tmp_path / "lift.json"
    rc = main(["plan-lift", "--dataset", str(tmp_path / "ds"), "--cell", key, "--grasps", "3", "--out", str(out),
               "--profile", "smoke"])
    assert rc == 0
    c = json.loads(out.read_text())["cells"][0]
    assert (tmp_path / "lift.png").stat().st_size > 5000  # the picture beside it
    assert c["cell"] == key and c["lifted"] == 3 and c["balanced"] == 3
    assert c["held"] == sum(g["held"] for g in c["grasps"]) and [g["grasp"] for g in c["grasps"]] == [0, 2, 5]
    assert list(c["held_by_squeeze"]) == ["0.1", "0.25", "0.4"] and max(c["held_by_squeeze"].values()) <= c["held"]
    assert all(g["held"] == any(r["held"] for r in g["by_squeeze"]) for g in c["grasps"])
    assert c["holding_force_N"][0] <= c["holding_force_N"][1] <= c["holding_force_N"][2] < 10.0
    capsys.readouterr()
    rc = main(["plan-lift", "--dataset", str(tmp_path / "ds"), "--cell", "no_such__table__s1.000-1.000-1.000",
               "--out", str(tmp_path / "other.json"), "--profile", "smoke"])
    err = capsys.readouterr().err
    assert rc == 2 and "no_such__table" in err and key in err and "Traceback" not in err
    assert not (tmp_path / "other.json").exists() and not (tmp_path / "other.png").exists()
    rc = main(["plan-lift", "--dataset", str(tmp_path / "ds"), "--object", "061_apple", "--profile", "smoke"])
    err = capsys.readouterr().err
    assert rc == 2 and "unknown dataset object '061_apple'" in err and "061_foam_brick" in err
    assert main(["plan-lift", "--dataset", str(tmp_path / "ds"), "--profile", "smoke"]) == 2
    assert "--cell KEY or --object ID" in capsys.readouterr().err
    assert main(["plan-lift", "--dataset", str(tmp_path / "ds"), "--cell", key, "--grasps", "0"]) == 2
    assert "--grasps" in capsys.readouterr().err
    from plan.dataset_lift import dataset_cells

    assert dataset_cells(tmp_path / "ds", [key], ["061_foam_brick"]) == [key]  # each cell once
