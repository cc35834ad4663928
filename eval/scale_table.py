"""Paper Table 2 beside ours: object scale (per-axis, object frame) x scene."""

from __future__ import annotations

from eval.aggregate import group
from eval.paper_numbers import TABLE2, TABLE2_OCCASIONAL_FAILURES
from eval.wide_table import wide_table


def scale_of(m: dict) -> tuple[float, float, float]:
    """A run's object-scale factors (the cell override; (1, 1, 1) when none)."""
    return tuple(float(x) for x in ((m.get("overrides") or {}).get("object_scale") or (1.0, 1.0, 1.0)))


def scale_label(s) -> str:
    return "[" + ",".join(f"{x:g}" for x in s) + "]"


def scale_table(runs: list[dict]) -> str:
    """Markdown; rows and scenes in the order the runs first show them."""
    cells = group(runs, lambda m: (scale_of(m), m["scenario"]))
    rows = list(dict.fromkeys(s for s, _ in cells))
    scenes = list(dict.fromkeys(c for _, c in cells))

    def paper(s, c):
        return TABLE2.get((c, s)), (c, s) in TABLE2, (c, s) in TABLE2_OCCASIONAL_FAILURES

    return wide_table("scale (x,y,z)", rows, scale_label, scenes, lambda s, c: cells.get((s, c), []), paper)
