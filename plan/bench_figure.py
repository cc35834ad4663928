"""The picture of ``pregrasp bench plan``: where each scene's planning time went (the contact
graph, MPPI over the tried paths, the grasp completions, the hand motion), against the goal."""

from __future__ import annotations

from pathlib import Path

PARTS = ("graph", "mppi", "completion", "motion")
"""The planner's timed phases (``timings_s`` of a plan), in the order they run."""


def plan_time_figure(rows: list[dict], path, goal_s: float | None = 60.0) -> Path | None:
    """Stacked bars (s) of each planned scene's :data:`PARTS`, the rest of its wall time as
    "other", and a line at ``goal_s`` (the median the issue asks for); written to ``path`` (PNG).
    None, and nothing written, when no row was planned (``--rollouts-only``)."""
    planned = [r for r in rows if "timings_s" in r]
    if not planned:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 0.45 * len(planned) + 1.4))
    names = [r["scenario"] for r in planned]
    left = [0.0] * len(planned)
    for part in (*PARTS, "other"):
        w = [r["plan_wall_s"] - sum(r["timings_s"].get(p, 0.0) for p in PARTS) if part == "other"
             else r["timings_s"].get(part, 0.0) for r in planned]
        w = [max(x, 0.0) for x in w]
        ax.barh(names, w, left=left, label=part)
        left = [a + b for a, b in zip(left, w)]
    if goal_s is not None:
        ax.axvline(goal_s, color="k", linestyle="--", linewidth=1, label=f"goal (median) {goal_s:g} s")
    ax.invert_yaxis()
    ax.set_xlabel("wall time per plan (s), one plan at a time")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["PARTS", "plan_time_figure"]
