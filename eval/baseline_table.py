"""The direct-grasp baseline (no pregrasp) per scene, beside the pregrasp planner's r_suc: ours
from the ``main`` experiment where given, and the paper's Table 1. The paper reports no such
baseline; its text states that the scenes are ungraspable from their initial state."""

from __future__ import annotations

from eval.aggregate import aggregate, fmt, group
from eval.paper_numbers import TABLE1


def baseline_table(runs: list[dict], main_runs: list[dict] | None = None) -> str:
    """Markdown, one row per scene (in the order the runs first show them)."""
    by_scene = group(runs, lambda m: m["scenario"])
    main = group(main_runs or [], lambda m: m["scenario"])
    lines = ["| scene | runs | successes | r_suc baseline (ours) | r_suc pregrasp (ours, main) | "
             "r_suc pregrasp (paper) | lift held | wall s (ours) |", "|---|---|---|---|---|---|---|---|"]
    for scene, rs in by_scene.items():
        a = aggregate(rs)
        m = fmt(aggregate(main[scene])["r_suc"]) if scene in main else "-"
        p = fmt(TABLE1[scene][0]) if scene in TABLE1 else "-"
        lines.append(f"| {scene} | {a['runs']} | {a['successes']} | {fmt(a['r_suc'])} | {m} | {p} | "
                     f"{a['lift_held']} | {fmt(a['wall_time_s'], 1)} |")
    return "\n".join(lines) + "\n"
