"""PNG plots of each experiment's table (:func:`eval.plots.grouped_bars`), written into the
experiment's own folder of the report:

- ``main``: :func:`eval.plots.main_plots` (r_suc, N_path beside Table 1, wall time per run);
- ``scale``: ``r_suc.png``, ``n_path.png``, one group per (scene, object scale), ours beside
  Table 2;
- ``ablation``: ``r_suc.png``, one group per (scene, score variant), ours beside Table 3;
- ``ik_order``: ``palm_angle.png`` (max palm angle change per frame, degrees),
  ``joint_velocity.png`` (finger joint velocity RMS, rad/s), ``failed_frames.png`` (frames no
  tolerance rung met): reverse beside forward per scene, mean and std over the runs with motion
  figures (NA where none has them);
- ``baseline``: ``r_suc.png``, the direct grasp beside the pregrasp planner (ours from ``main``,
  and the paper's Table 1) per scene;
- every experiment: ``path_ends.png``, where each cell's paths end (:mod:`eval.path_ends_plot`).

Ours is mean and std over the successful runs (:func:`eval.aggregate.aggregate`), NA when every
run failed; the paper's value is its (mean, std), NA where it reports failure, and absent (no bar)
where it reports nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from eval.ablation_table import VARIANT_LABELS
from eval.aggregate import aggregate, group
from eval.ik_order_table import motion_stat, order_of
from eval.paper_numbers import TABLE1, TABLE2, TABLE3
from eval.path_ends_plot import path_ends_plot
from eval.plots import grouped_bars, main_plots
from eval.scale_table import scale_label, scale_of

NO_PAPER = float("nan")  # the paper reports nothing for the cell: no bar, no NA stub
IK_FIGURES = [  # (motion metrics key, file stem, y label, title)
    ("max_palm_angle_change_deg", "palm_angle", "degrees", "max palm angle change per frame"),
    ("joint_velocity_rms", "joint_velocity", "rad/s", "finger joint velocity RMS"),
    ("failed_frames", "failed_frames", "frames", "frames with no tolerance rung met"),
]


def _paper(table: dict, key, metric: int):
    """The paper's (mean, std) of ``metric`` (0: r_suc, 1: N_path); None for its NA, NaN when absent."""
    if key not in table:
        return NO_PAPER
    entry = table[key]
    return None if entry is None else entry[metric]


def _label(*parts: str, runs: list[dict]) -> str:
    a = aggregate(runs)
    return "\n".join(parts) + f"\n{a['successes']}/{a['runs']} ok"


def _top(*series: list) -> float:
    """1.15 x the highest mean + std among the values (1 when none is finite)."""
    tops = [v[0] + v[1] for s in series for v in s if isinstance(v, tuple) and np.isfinite(v[0])]
    return max(tops + [1.0]) * 1.15


def _ours_vs_paper(path: Path, cells: dict, labels: list[str], paper: Callable, metric: int, title: str) -> Path:
    key = ("r_suc", "n_path")[metric]
    ours = [aggregate(rs)[key] for rs in cells.values()]
    theirs = [paper(k) for k in cells]
    ylim = (0.0, 1.1) if metric == 0 else (0.0, _top(ours, theirs))
    return grouped_bars(path, labels, {"ours": ours, "paper": theirs}, title=title, ylabel=key.replace("n_", "N_"),
                        ylim=ylim)


def scale_plots(runs: list[dict], out_dir: str | Path) -> list[Path]:
    """``r_suc.png`` and ``n_path.png`` in ``out_dir``, groups in the order the runs show them."""
    out_dir = Path(out_dir)
    cells = group(runs, lambda m: (m["scenario"], scale_of(m)))
    labels = [_label(c, scale_label(s), runs=rs) for (c, s), rs in cells.items()]
    return [_ours_vs_paper(out_dir / f"{k}.png", cells, labels, lambda cs, i=i: _paper(TABLE2, cs, i), i,
                           f"{k.replace('n_', 'N_')} per object scale (paper Table 2; mean, std over successful runs)")
            for i, k in enumerate(("r_suc", "n_path"))]


def ablation_plots(runs: list[dict], out_dir: str | Path) -> list[Path]:
    """``r_suc.png`` in ``out_dir``: per (scene, score variant), ours beside Table 3."""
    cells = group(runs, lambda m: (m["scenario"], m.get("score_variant", "full")))
    labels = [_label(c, VARIANT_LABELS.get(v, v), runs=rs) for (c, v), rs in cells.items()]
    return [_ours_vs_paper(Path(out_dir) / "r_suc.png", cells, labels, lambda cv: _paper(TABLE3, cv, 0), 0,
                           "r_suc per score variant (paper Table 3; mean, std over successful runs)")]


def ik_order_plots(runs: list[dict], out_dir: str | Path) -> list[Path]:
    """The three motion figures in ``out_dir``, reverse beside forward per scene (module doc)."""
    out_dir = Path(out_dir)
    cells = group(runs, lambda m: (m["scenario"], order_of(m)))
    scenes = list(dict.fromkeys(c for c, _ in cells))
    orders = [o for o in ("reverse", "forward") if any(k[1] == o for k in cells)]
    orders += sorted({o for _, o in cells} - set(orders))
    labels = []
    for c in scenes:
        n = [sum(isinstance(r.get("motion"), dict) for r in cells.get((c, o), [])) for o in orders]
        labels.append(c + "\n" + "/".join(map(str, n)) + " with motion")
    out = []
    for key, stem, ylabel, title in IK_FIGURES:
        series = {o: [motion_stat(cells.get((c, o), []), key) for c in scenes] for o in orders}
        out.append(grouped_bars(out_dir / f"{stem}.png", labels, series, ylabel=ylabel,
                                title=f"{title} ({' vs '.join(orders)} keyframe order; mean, std over runs)",
                                ylim=(0.0, _top(*series.values())), na_label="NA (no motion figures)"))
    return out


def baseline_plots(runs: list[dict], main_runs: list[dict] | None, out_dir: str | Path) -> list[Path]:
    """``r_suc.png`` in ``out_dir``: per scene the baseline's r_suc beside the pregrasp planner's
    (``main_runs``; no bar where ``main`` has no run of the scene) and the paper's Table 1."""
    by_scene = group(runs, lambda m: m["scenario"])
    main = group(main_runs or [], lambda m: m["scenario"])
    scenes = list(by_scene)
    series = {"baseline (ours)": [aggregate(by_scene[c])["r_suc"] for c in scenes],
              "pregrasp (ours, main)": [aggregate(main[c])["r_suc"] if c in main else NO_PAPER for c in scenes],
              "pregrasp (paper)": [_paper(TABLE1, c, 0) for c in scenes]}
    labels = [_label(c, runs=by_scene[c]) for c in scenes]
    return [grouped_bars(Path(out_dir) / "r_suc.png", labels, series, ylabel="r_suc", ylim=(0.0, 1.1),
                         title="r_suc per scene: direct grasp (no pregrasp) vs the pregrasp planner")]


def experiment_plots(kind: str, runs: list[dict], others: dict[str, list[dict]], out_dir: str | Path) -> list[Path]:
    """The plots of one experiment whose manifest's ``table`` is ``kind``, written into
    ``out_dir``, then ``path_ends.png`` (:mod:`eval.path_ends_plot`); ``others``: the runs of
    every experiment by name (the baseline reads ``main``)."""
    return _table_plots(kind, runs, others, out_dir) + [path_ends_plot(runs, Path(out_dir) / "path_ends.png")]


def _table_plots(kind: str, runs: list[dict], others: dict[str, list[dict]], out_dir: str | Path) -> list[Path]:
    if kind == "main":
        return main_plots(group(runs, lambda m: m["scenario"]), out_dir)
    if kind == "scale":
        return scale_plots(runs, out_dir)
    if kind == "ablation":
        return ablation_plots(runs, out_dir)
    if kind == "ik_order":
        return ik_order_plots(runs, out_dir)
    if kind == "baseline":
        return baseline_plots(runs, others.get("main"), out_dir)
    return []


__all__ = ["ablation_plots", "baseline_plots", "experiment_plots", "ik_order_plots", "scale_plots"]
