"""``path_ends.png``: where each cell's paths end, as one stacked horizontal bar per cell (the
share of its paths rejected by the physical checks, ending with no finger on the object, or with
the thumb, the index or both on it), the cell's first failed completion check written beside it.
The picture of :func:`eval.failure_table.failure_table`: which cells lose their paths before the
completion, and which lose them in it, at a glance."""

from __future__ import annotations

from pathlib import Path

from eval.aggregate import group
from eval.failure_table import MODES, cell_failures, first_failures_text
from eval.plots import COLORS, pyplot, save_png

PARTS = ("rejected", "no finger") + MODES
PART_COLORS = {"rejected": "#7f7f7f", "no finger": "#d62728", "thumb": COLORS[0], "index": COLORS[1],
               "both": COLORS[2]}


def _cells(runs: list[dict]) -> dict[str, dict]:
    """:func:`~eval.failure_table.cell_failures` per cell, in the order the runs first show it."""
    return {cell: cell_failures(rs) for cell, rs in group(runs, lambda m: m.get("cell", m["scenario"])).items()}


def _shares(f: dict) -> dict[str, float]:
    counts = {"rejected": f["rejected"], "no finger": f["no_finger"], **f["modes"]}
    n = f["paths"]
    return {k: (counts[k] / n if n else 0.0) for k in PARTS}


def path_end_shares(runs: list[dict]) -> dict[str, dict[str, float]]:
    """Per cell (in the order the runs first show it) the share of its paths in each of
    :data:`PARTS`; a cell with no path records gets all zeros."""
    return {cell: _shares(f) for cell, f in _cells(runs).items()}


def path_ends_plot(runs: list[dict], path: str | Path, dpi: int = 110) -> Path:
    """Write the plot (module doc) at ``path`` and return ``path``."""
    plt = pyplot()
    fails = _cells(runs)
    cells = list(fails)[::-1]  # the first cell on top
    fig, ax = plt.subplots(figsize=(9.0, 0.45 * len(cells) + 1.6))
    left = [0.0] * len(cells)
    shares = {c: _shares(fails[c]) for c in cells}
    for part in PARTS:
        vals = [shares[c][part] for c in cells]
        ax.barh(cells, vals, left=left, color=PART_COLORS[part], label=part, height=0.7)
        left = [a + b for a, b in zip(left, vals)]
    for i, c in enumerate(cells):
        ax.text(1.02, i, first_failures_text(fails[c], 2) or "no completion failed", va="center", fontsize=8)
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("share of the cell's paths (every path tried, all seeds)")
    ax.tick_params(axis="y", labelsize=8)
    fig.suptitle("Where the paths end; beside each cell the first failed check of its failed completions",
                 fontsize=10)
    ax.legend(fontsize=8, ncol=len(PARTS), loc="lower left", bbox_to_anchor=(0.0, 1.0), frameon=False)
    fig.tight_layout()
    fig.subplots_adjust(right=0.62)
    return save_png(fig, path, dpi)
