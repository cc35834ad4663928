"""Where the paths of an experiment's runs end, per cell: how many the physical checks rejected,
with which fingers on the object they finished, how many stages lost a finger (and of those how
many placements were refused as blocked), how far the object moved, and which check the failed
completions failed first. Read from each path's record in the runs' ``metrics.json``
(:func:`plan.run_output.metrics_of`); a field older runs lack is left out of the figure, never
counted as 0.

This is the table to read when a cell fails: a path that ends with no finger on the object has
nothing to complete, an object that never moved is still where it cannot be grasped, and the
completions' first failures say which part of the check stands in the way.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from eval.aggregate import group

MODES = ("thumb", "index", "both")


def cell_failures(runs: list[dict]) -> dict:
    """The figures of one cell's runs: counts over every path tried, object motion in metres
    (median and max over the paths that record it; None where none does), and the completions'
    first failed checks as (check, count), most frequent first."""
    paths = [p for r in runs for p in r.get("paths", [])]
    ended = [p for p in paths if "rejected" not in p and "exploded" not in p]
    moved = [p["object_moved_m"] for p in paths if "object_moved_m" in p]
    fails: Counter = Counter()
    for p in paths:
        fails.update(p.get("completion_failures", {}))
    lost = [p for p in paths if "lost_stages" in p]
    return {
        "runs": len(runs),
        "paths": len(paths),
        "rejected": sum("rejected" in p or "exploded" in p for p in paths),
        "no_finger": sum(p.get("final_mode") is None for p in ended),
        "modes": {m: sum(p.get("final_mode") == m for p in ended) for m in MODES},
        "lost_stages": sum(p["lost_stages"] for p in lost) if lost else None,
        "blocked": sum(p.get("blocked", 0) for p in lost) if lost else None,
        "moved_m": (float(np.median(moved)), float(np.max(moved))) if moved else None,
        "completing": sum(p.get("r_suc", 0.0) > 0 for p in paths),
        "failed_completions": sum(fails.values()),
        "first_failures": fails.most_common(),
    }


def first_failures_text(f: dict, top: int = 3) -> str:
    """The ``top`` first failed checks of :func:`cell_failures` ``f``, each with its share of the
    failed completions (``wrench 0.77, spacing 0.23``); empty when no completion failed."""
    n = f["failed_completions"]
    return ", ".join(f"{k} {v / n:.2f}" for k, v in f["first_failures"][:top]) if n else ""


def failure_table(runs: list[dict], top: int = 3) -> str:
    """Markdown, one row per cell (in the order the runs first show them); ``top`` first failed
    checks per cell, each with its share of the cell's failed completions."""
    lines = ["| cell | runs | paths | rejected | no finger | thumb / index / both | lost stages (blocked) | "
             "object moved, median / max (cm) | paths completing | failed completions: first check |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for cell, rs in group(runs, lambda m: m.get("cell", m["scenario"])).items():
        f = cell_failures(rs)
        modes = " / ".join(str(f["modes"][m]) for m in MODES)
        lost = "-" if f["lost_stages"] is None else f"{f['lost_stages']} ({f['blocked']})"
        moved = "-" if f["moved_m"] is None else f"{100 * f['moved_m'][0]:.1f} / {100 * f['moved_m'][1]:.1f}"
        n = f["failed_completions"]
        first = f"{n}: {first_failures_text(f, top)}" if n else "-"
        lines.append(f"| {cell} | {f['runs']} | {f['paths']} | {f['rejected']} | {f['no_finger']} | {modes} | {lost} | "
                     f"{moved} | {f['completing']} | {first} |")
    return "\n".join(lines) + "\n"
