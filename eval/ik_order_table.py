"""Reverse vs forward keyframe order of the hand-motion solve (paper Section 5.5, Figure 7; the
paper gives no numbers, only that the reverse order avoids abrupt palm flips).

Reads each run's ``metrics["motion"]`` (written by the motion module): per scene and order, and
over all scenes per order, mean (std) over the runs that carry the figure; ``NA`` where none does
(no motion metrics, or every run without them). Lengths in mm, angles in degrees."""

from __future__ import annotations

import numpy as np

from eval.aggregate import fmt, group

# (metrics key, column heading, factor to the shown unit, digits)
COLUMNS = [
    ("frames", "frames", 1.0, 1),
    ("max_tip_error_m", "max tip error mm", 1e3, 2),
    ("max_penetration_object_m", "max pen. object mm", 1e3, 2),
    ("max_penetration_env_m", "max pen. env mm", 1e3, 2),
    ("max_palm_angle_change_deg", "max palm angle change deg", 1.0, 1),
    ("joint_velocity_rms", "joint velocity RMS", 1.0, 3),
    ("joint_jerk_rms", "joint jerk RMS", 1.0, 3),
    ("loosened_frames", "loosened frames", 1.0, 1),
    ("failed_frames", "failed frames", 1.0, 1),
    ("wall_s", "motion wall s", 1.0, 1),
]


def order_of(m: dict) -> str:
    """The run's keyframe order: the motion module's record, else the cell override, else ``?``."""
    mo = m.get("motion") or {}
    return mo.get("order") or ((m.get("overrides") or {}).get("motion") or {}).get("order") or "?"


def motion_stat(runs: list[dict], key: str, factor: float = 1.0) -> tuple[float, float] | None:
    """Mean (std) of ``metrics["motion"][key] * factor`` over the runs that carry a finite value; None if none does."""
    v = [float(r["motion"][key]) * factor for r in runs
         if isinstance(r.get("motion"), dict) and isinstance(r["motion"].get(key), (int, float))
         and np.isfinite(r["motion"][key])]
    if not v:
        return None
    a = np.asarray(v)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


def _row(label: str, order: str, runs: list[dict]) -> str:
    with_motion = sum(isinstance(r.get("motion"), dict) for r in runs)
    vals = [fmt(motion_stat(runs, k, f), d) for k, _, f, d in COLUMNS]
    return f"| {label} | {order} | {len(runs)} | {with_motion} | " + " | ".join(vals) + " |"


def ik_order_table(runs: list[dict]) -> str:
    """Markdown: one row per (scene, order), then one per order over all scenes."""
    head = ["scene", "order", "runs", "with motion"] + [h for _, h, _, _ in COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (scene, order), rs in group(runs, lambda m: (m["scenario"], order_of(m))).items():
        lines.append(_row(scene, order, rs))
    for order, rs in group(runs, order_of).items():
        lines.append(_row("**all scenes**", order, rs))
    return "\n".join(lines) + "\n"
