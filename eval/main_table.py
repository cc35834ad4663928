"""Paper Table 1 beside ours, as Markdown: per scene r_suc and N_path, mean (std), and the
difference of the means (ours minus paper)."""

from __future__ import annotations

from eval.aggregate import DIFF_NOTE, aggregate, fmt, fmt_diff, fmt_force
from eval.paper_numbers import TABLE1

HOLDING_NOTE = ("holding N: the largest fingertip force the lifted grasps need to hold the object's weight, "
                "median over the successful runs (- where none balances it).\n")


def main_table(runs_by_scene: dict[str, list[dict]]) -> str:
    rows = ["| scene | runs | successes | r_suc (ours) | r_suc (paper) | r_suc diff | N_path (ours) | N_path (paper) | "
            "N_path diff | wall s (ours) | certified | lift held | holding N |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for scene, runs in sorted(runs_by_scene.items()):
        a = aggregate(runs)
        paper = TABLE1.get(scene)
        pr, pn = (fmt(paper[0]), fmt(paper[1])) if paper else ("-", "-")
        dr = fmt_diff(a["r_suc"], paper and paper[0], have_paper=paper is not None)
        dn = fmt_diff(a["n_path"], paper and paper[1], have_paper=paper is not None)
        rows.append(f"| {scene} | {a['runs']} | {a['successes']} | {fmt(a['r_suc'])} | {pr} | {dr} | "
                    f"{fmt(a['n_path'])} | {pn} | {dn} | {fmt(a['wall_time_s'], 1)} | {a['certified']}/{a['runs']} | "
                    f"{a['lift_held']} | {fmt_force(a['holding_force_N'])} |")
    return "\n".join(rows) + "\n" + DIFF_NOTE + HOLDING_NOTE
