"""Paper Table 1 beside ours, as Markdown: per scene r_suc and N_path, mean (std)."""

from __future__ import annotations

from eval.aggregate import aggregate, fmt
from eval.paper_numbers import TABLE1


def main_table(runs_by_scene: dict[str, list[dict]]) -> str:
    rows = ["| scene | runs | successes | r_suc (ours) | r_suc (paper) | N_path (ours) | N_path (paper) | "
            "wall s (ours) | certified | lift held |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for scene, runs in sorted(runs_by_scene.items()):
        a = aggregate(runs)
        paper = TABLE1.get(scene)
        pr, pn = (fmt(paper[0]), fmt(paper[1])) if paper else ("-", "-")
        rows.append(f"| {scene} | {a['runs']} | {a['successes']} | {fmt(a['r_suc'])} | {pr} | {fmt(a['n_path'])} | "
                    f"{pn} | {fmt(a['wall_time_s'], 1)} | {a['certified']}/{a['runs']} | {a['lift_held']} |")
    return "\n".join(rows) + "\n"
