"""``pregrasp bench motion``: hand motion synthesis time per frame and per trajectory, against the
planning time of the same run, and the reverse vs forward keyframe order (paper 5.5) side by side.

Input: plan run folders (``metrics.json`` + ``trajectory.npz``, e.g. the ``plan`` stage's
``<scenario>/seed<S>/``); with none, a constructed pregrasp of the foam brick (the test case: a
certified grasp whose thumb, then thumb and index, push the brick 3 cm along the table).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ORDER_MEASURES = ("max_tip_error_m", "max_palm_angle_change_deg", "joint_velocity_rms", "joint_jerk_rms",
                  "max_penetration_object_m", "max_penetration_env_m", "loosened_frames", "failed_frames")


def motion_inputs(traj: dict) -> dict | None:
    """The keyword arguments of :func:`plan.motion.synthesize_motion` that a stored trajectory
    (trajectory.npz, see :mod:`plan.run_output`) holds, or None when it has no completion."""
    from plan.motion import motion_grasp

    comp = traj.get("completions")
    if comp is None or len(comp) == 0:
        return None
    return {"record": traj, "stage_starts": np.asarray(traj["stage_boundaries"]),
            **motion_grasp(comp, traj["feasible"], np.asarray(traj["hand_q"], float))}


def constructed_case():
    """(obj, boxes, inputs, tip radius) of the foam-brick push (see module docstring)."""
    from datagen.cell import PreparedCell
    from datagen.generation import generate_cell
    from datagen.stage import cell_seed
    from pregrasp.params import resolve_params

    params = resolve_params("params.yaml", "smoke")
    key = "061_foam_brick__table__s1.000-1.000-1.000"
    b = generate_cell("061_foam_brick", "table", (1.0, 1.0, 1.0), 1, 1500, cell_seed(0, key), params)
    cell = PreparedCell("061_foam_brick", "table", (1.0, 1.0, 1.0), cell_seed(0, key), params, None)
    c, n, r, steps = b.contacts[0], b.normals[0], 0.01, 100
    poses = np.repeat(cell.T[None], steps, 0)
    poses[:, 0, 3] += np.linspace(0.0, 0.03, steps)
    tips = np.einsum("tij,fj->tfi", poses[:, :3, :3], c[:2] + r * n[:2]) + poses[:, None, :3, 3]
    active = np.zeros((steps, 2), bool)
    active[:, 0] = True
    active[50:, 1] = True
    inputs = {"record": {"object_pose": poses, "tips": tips, "active": active}, "stage_starts": np.array([0, 50]),
              "grasp_obj": c, "grasp_contacting": np.ones(5, bool), "grasp_q": b.hand_q[0]}
    return cell.obj, cell.ctx.boxes, inputs, r


def _runs(args) -> list[Path]:
    dirs = [Path(d) for d in args.run_dirs]
    if args.runs:
        dirs += sorted(p.parent for p in Path(args.runs).glob("*/seed*/trajectory.npz"))
    return dirs


def _bench(args) -> int:
    from plan.motion import synthesize_motion
    from plan.motion_config import MotionConfig
    from plan.scene import load_scene
    from pregrasp.cli.bench import report
    from pregrasp.hand.hand_model import load_hand
    from pregrasp.params import resolve_params

    hand = load_hand()
    orders = [o.strip() for o in args.orders.split(",")]
    cases = []
    for d in _runs(args):
        m = json.loads((d / "metrics.json").read_text())
        params = resolve_params(args.params, args.profile or m.get("profile"))
        inputs = motion_inputs(dict(np.load(d / "trajectory.npz")))
        if inputs is None:
            print(f"{d}: no completion stored, skipped")
            continue
        scale = (m.get("overrides") or {}).get("object_scale")  # an experiment cell's scale, if any
        scene = load_scene(m["scenario"], params, scale=scale)
        radius = float(params["plan"]["fingertip"]["radius_m"])
        cases.append((f"{m['scenario']}/seed{m['seed']}", scene.obj, scene.boxes, inputs, radius, params,
                      m.get("wall_time_s")))
    if not cases:
        obj, boxes, inputs, radius = constructed_case()
        cases.append(("constructed foam-brick push", obj, boxes, inputs, radius,
                      resolve_params(args.params, "smoke"), None))
    rows = []
    for name, obj, boxes, inputs, radius, params, plan_s in cases:
        row = {"run": name, "plan_wall_s": plan_s}
        for order in orders:
            cfg = MotionConfig.from_dict({**(params["plan"].get("motion") or {}), "order": order})
            res = synthesize_motion(hand, obj, boxes, tip_radius_m=radius, cfg=cfg, **inputs)
            row[order] = {**res.measures, "timings_s": res.timings_s}
        rows.append(row)
        first = row[orders[0]]
        ratio = f", {first['wall_s'] / plan_s:.3f} of planning" if plan_s else ""
        print(f"{name:28s} " + "; ".join(
            f"{o}: {row[o]['frames']} frames {row[o]['wall_s']:.2f} s ({row[o]['ik_s_per_frame'] * 1e3:.0f} ms/frame), "
            f"palm max {row[o]['max_palm_angle_change_deg']:.1f} deg, failed {row[o]['failed_frames']}"
            for o in orders) + ratio)
    summary = {o: {k: float(np.mean([r[o][k] for r in rows])) for k in ORDER_MEASURES + ("wall_s", "ik_s_per_frame")}
               for o in orders}
    ratios = [r[orders[0]]["wall_s"] / r["plan_wall_s"] for r in rows if r["plan_wall_s"]]
    res = {"runs": rows, "mean_by_order": summary,
           "median_motion_s": float(np.median([r[orders[0]]["wall_s"] for r in rows])),
           "median_ik_s_per_frame": float(np.median([r[orders[0]]["ik_s_per_frame"] for r in rows])),
           "median_motion_over_plan": float(np.median(ratios)) if ratios else None}
    print("\n| measure (mean over runs) | " + " | ".join(orders) + " |\n|---|" + "---|" * len(orders))
    for k in ORDER_MEASURES + ("wall_s",):
        print(f"| {k} | " + " | ".join(f"{summary[o][k]:.4g}" for o in orders) + " |")
    return report("motion", res, args.out)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("motion", help="hand motion synthesis time per frame / trajectory; reverse vs forward order")
    p.add_argument("run_dirs", nargs="*", help="plan run folders (metrics.json + trajectory.npz)")
    p.add_argument("--runs", default=None, help="a plan stage output: every <scenario>/seed<S>/ under it")
    p.add_argument("--orders", default="reverse,forward")
    p.add_argument("--params", default="params.yaml")
    p.add_argument("--profile", default=None, help="default: each run's own profile")
    p.add_argument("--out")
    p.set_defaults(func=_bench)


__all__ = ["motion_inputs", "register"]
