"""PNG plots of the evaluation: a grouped bar chart with error bars that every table reuses, and
the main-table plots (per scene r_suc and N_path beside the paper's Table 1, wall time per run).

A value is ``(mean, std)``, a bare mean (no error bar, as the paper's Tables 2-3 give), or None
for NA (every run of the cell failed within budget): NA draws a short hatched stub labelled
"NA" in place of the bar, never a zero-height bar that would read as a measured zero.
matplotlib is the ``report`` extra and runs headless (Agg).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from eval.aggregate import aggregate
from eval.paper_numbers import TABLE1
from pregrasp.errors import MissingExtraError
from pregrasp.io.atomic_write import write_bytes

Value = tuple[float, float] | float | None
PAPER_RUNTIME_BOUND_S = 20 * 60  # "all tasks are completed within 20 minutes of runtime" (paper Sec. 6.1)
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
NA_STUB = 0.04  # height of the NA stub as a fraction of the y range


def pyplot():
    """matplotlib.pyplot on the Agg backend; MissingExtraError if matplotlib is not installed."""
    try:
        import matplotlib
    except ImportError:
        raise MissingExtraError("matplotlib", "report") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _split(v: Value) -> tuple[float | None, float | None]:
    """(mean, std) of a value; (None, None) for NA, std None for a bare mean."""
    if v is None:
        return None, None
    if isinstance(v, (tuple, list)):
        m, s = v
        return float(m), (None if s is None else float(s))
    return float(v), None


def grouped_bars_figure(groups: Sequence[str], series: dict[str, Sequence[Value]], *, title: str, ylabel: str,
                        ylim: tuple[float, float] | None = None, hline: tuple[float, str] | None = None,
                        na_label: str = "NA (every run failed)"):
    """A grouped bar chart as a matplotlib Figure: one group per ``groups`` entry (x axis), one
    bar per series inside each group, error bars from the stds. ``series[name][i]`` is the value
    of group i (see the module doc for NA). ``hline``: (y, label) drawn as a dashed reference
    line when it falls inside the y range. ``na_label`` follows the series name in the legend
    entry of its NA stubs."""
    plt = pyplot()
    groups = list(groups)
    for name, vals in series.items():
        if len(vals) != len(groups):
            raise ValueError(f"series '{name}' has {len(vals)} values for {len(groups)} groups")
    n = max(len(series), 1)
    width = 0.8 / n
    x = np.arange(len(groups))
    tops = [m + (s or 0.0) for vals in series.values() for m, s in map(_split, vals)
            if m is not None and np.isfinite(m)]
    lo, hi = ylim if ylim is not None else (0.0, max(tops, default=1.0) * 1.15 or 1.0)
    fig, ax = plt.subplots(figsize=(max(7.5, 0.9 * len(groups) * max(n, 2) / 2 + 2.0), 4.2))
    for k, (name, vals) in enumerate(series.items()):
        c = COLORS[k % len(COLORS)]
        xs = x - 0.4 + width * (k + 0.5)
        ms = [_split(v) for v in vals]
        ok = [i for i, (m, _) in enumerate(ms) if m is not None and np.isfinite(m)]
        na = [i for i, (m, _) in enumerate(ms) if m is None]
        if ok:
            ax.bar(xs[ok], [ms[i][0] for i in ok], width * 0.92, color=c, label=name)
        err = [i for i in ok if ms[i][1] is not None]
        if err:
            ax.errorbar(xs[err], [ms[i][0] for i in err], yerr=[ms[i][1] for i in err], fmt="none",
                        ecolor="black", elinewidth=1.0, capsize=3)
        if na:
            stub = NA_STUB * (hi - lo)
            ax.bar(xs[na], [stub] * len(na), width * 0.92, bottom=lo, facecolor="white", edgecolor=c,
                   hatch="///", label=f"{name}: {na_label}")
            for i in na:
                ax.text(xs[i], lo + stub * 1.3, "NA", ha="center", va="bottom", fontsize=8, color=c,
                        rotation=90 if n > 2 else 0)
    if hline is not None and lo <= hline[0] <= hi:
        ax.axhline(hline[0], color="gray", linestyle="--", linewidth=1.0, label=hline[1])
    ax.set_xticks(x, groups, fontsize=8 if len(groups) > 5 else 10)
    ax.set_ylim(lo, hi)
    ax.set_ylabel(ylabel)
    fig.suptitle(title, fontsize=11)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    if series:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.tight_layout()
    return fig


def grouped_bars(path: str | Path, groups: Sequence[str], series: dict[str, Sequence[Value]], *, title: str,
                 ylabel: str, ylim: tuple[float, float] | None = None, hline: tuple[float, str] | None = None,
                 na_label: str = "NA (every run failed)", dpi: int = 110) -> Path:
    """Write :func:`grouped_bars_figure` as a PNG at ``path`` and return ``path``."""
    fig = grouped_bars_figure(groups, series, title=title, ylabel=ylabel, ylim=ylim, hline=hline, na_label=na_label)
    return save_png(fig, path, dpi)


def save_png(fig, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG at ``path`` (atomically, with no software stamp, so the same figure
    gives the same bytes), close it and return ``path``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    pyplot().close(fig)
    write_bytes(Path(path), buf.getvalue())
    return Path(path)


def main_plots(runs_by_scene: dict[str, list[dict]], out_dir: str | Path) -> list[Path]:
    """The main-table plots in ``out_dir``: ``r_suc.png`` and ``n_path.png`` (ours beside paper
    Table 1, mean and std over runs; ours over the successful runs, NA when none), and
    ``runtime.png`` (planning wall time per run, every run). Returns the paths in that order."""
    out_dir = Path(out_dir)
    scenes = sorted(runs_by_scene)
    agg = {s: aggregate(runs_by_scene[s]) for s in scenes}
    labels = [f"{s}\n{agg[s]['successes']}/{agg[s]['runs']} ok" for s in scenes]
    paper = [TABLE1.get(s) for s in scenes]
    r = grouped_bars(out_dir / "r_suc.png", labels,
                     {"ours": [agg[s]["r_suc"] for s in scenes], "paper": [p[0] if p else np.nan for p in paper]},
                     title="r_suc per scene (mean, std over runs; ours over successful runs)",
                     ylabel="r_suc", ylim=(0.0, 1.1))
    n_top = max([m + sd for s in scenes for m, sd in [agg[s]["n_path"] or (0, 0)]]
                + [p[1][0] + p[1][1] for p in paper if p] + [1.0])
    n = grouped_bars(out_dir / "n_path.png", labels,
                     {"ours": [agg[s]["n_path"] for s in scenes], "paper": [p[1] if p else np.nan for p in paper]},
                     title="N_path per scene (paths tried up to the first success)", ylabel="N_path",
                     ylim=(0.0, n_top * 1.15))
    t = grouped_bars(out_dir / "runtime.png", scenes, {"ours": [agg[s]["wall_time_s"] for s in scenes]},
                     title=f"planning wall time per run (paper: every task under {PAPER_RUNTIME_BOUND_S} s)",
                     ylabel="wall time (s)", hline=(PAPER_RUNTIME_BOUND_S, "paper bound"))
    return [r, n, t]


__all__ = ["grouped_bars", "grouped_bars_figure", "main_plots", "pyplot"]
