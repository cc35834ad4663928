"""``pregrasp eval tables``: one ``report.md`` with a section per experiment found under the
experiments folder (its table beside the paper's numbers), and one ``<experiment>.mcap`` each
(:func:`eval.mcap_log.write_experiment`: per-run metrics, the table, the trajectories).

The report is assembled as a list of sections ``{"title": str, "markdown": str, "images": [png
paths relative to the report folder]}``, the shape an HTML writer takes; ``report.md`` is their
concatenation.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np

from eval.ablation_table import ablation_table
from eval.aggregate import group, load_experiment_runs
from eval.baseline_table import baseline_table
from eval.ik_order_table import ik_order_table
from eval.main_table import main_table
from eval.scale_table import scale_table
from pregrasp.errors import StageError
from pregrasp.io.atomic_write import write_text
from pregrasp.manifest.experiment_manifest import ExperimentManifest
from pregrasp.manifest.experiment_registry import experiment_names, load_experiment


def table_markdown(manifest: ExperimentManifest, runs: list[dict], others: dict[str, list[dict]]) -> str:
    """The experiment's table; ``others``: the runs of the other experiments (the baseline table
    shows the ``main`` experiment's r_suc beside its own)."""
    kind = manifest.table
    if kind == "main":
        return main_table(group(runs, lambda m: m["scenario"]))
    if kind == "scale":
        return scale_table(runs)
    if kind == "ablation":
        return ablation_table(runs)
    if kind == "ik_order":
        return ik_order_table(runs)
    return baseline_table(runs, others.get("main"))


def _in_manifest_order(manifest: ExperimentManifest, runs: list[dict]) -> list[dict]:
    rank = {c.name: i for i, c in enumerate(manifest.cells)}
    return sorted(runs, key=lambda m: (rank.get(m.get("cell"), len(rank)), m["seed"]))


def sections(exp_dir: Path, names: list[str] | None = None) -> tuple[list[dict], dict[str, list[dict]]]:
    """(report sections, runs by experiment) for the experiments under ``exp_dir`` (default: every
    experiment manifest with a folder there)."""
    exp_dir = Path(exp_dir)
    names = names or [n for n in experiment_names() if (exp_dir / n).is_dir()]
    manifests = {n: load_experiment(n)[1] for n in names}
    runs = {n: _in_manifest_order(manifests[n], load_experiment_runs(exp_dir / n)) for n in names}
    out = []
    for n in names:
        m, rs = manifests[n], runs[n]
        if not rs:
            out.append({"title": m.title or n, "markdown": f"Experiment `{n}`: no runs yet.\n", "images": []})
            continue
        wall = sum(r["wall_time_s"] for r in rs)
        seeds = sorted({r["seed"] for r in rs})
        head = (f"Experiment `{n}`: {len(rs)} runs ({len({r.get('cell') for r in rs})} cells x seeds {seeds}), "
                f"{sum(bool(r['success']) for r in rs)} successful; planning wall time {wall:.1f} s in all; "
                f"profile: {rs[0].get('profile')}. {m.note}\n\n")
        out.append({"title": m.title or n, "markdown": head + table_markdown(m, rs, runs), "images": []})
    return out, runs


def write_report(exp_dir: Path, out: Path, names: list[str] | None = None) -> Path:
    """``out/report.md`` and ``out/<experiment>.mcap`` for each experiment; returns report.md."""
    from eval.mcap_log import write_experiment

    exp_dir, out = Path(exp_dir), Path(out)
    secs, runs = sections(exp_dir, names)
    if not secs:
        raise StageError("no experiment runs found (expected <experiment>/<cell>/seed<S>/metrics.json)",
                         path=exp_dir)
    out.mkdir(parents=True, exist_ok=True)
    for (name, rs), sec in zip(runs.items(), secs):
        trajs = []
        for m in rs:
            p = exp_dir / name / m["cell"] / f"seed{m['seed']}" / "trajectory.npz"
            trajs.append(dict(np.load(p)) if p.is_file() else None)
        write_experiment(out / f"{name}.mcap", rs, {name: sec["markdown"]}, trajs)
    machine = (f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
               f"Python {platform.python_version()}")
    md = "# Experiments\n\n" + machine + ".\n\n" + "".join(f"## {s['title']}\n\n{s['markdown']}\n" for s in secs)
    write_text(out / "report.md", md)
    write_text(out / "sections.json", json.dumps(secs, indent=2) + "\n")
    return out / "report.md"
