"""``pregrasp eval tables``: ``report.md`` and a self-contained ``report.html`` with a section
per experiment found under the experiments folder (its table beside the paper's numbers and the
difference, its plots in ``<experiment>/*.png``: :mod:`eval.experiment_plots`), a first section
with the hardware and the wall time per experiment and stage (:mod:`eval.run_timing`), and one
``<experiment>.mcap`` each (:func:`eval.mcap_log.write_experiment`: per-run metrics, the table,
the trajectories and the hand joint trajectories).

The report is assembled as a list of sections ``{"title": str, "markdown": str, "images": [png
paths relative to the report folder]}`` (``sections.json``), the shape
:func:`eval.report_html.write_html` takes; ``report.md`` is their concatenation, each section's
images referenced after its Markdown.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from eval.ablation_table import ablation_table
from eval.aggregate import group, load_experiment_runs
from eval.baseline_table import baseline_table
from eval.failure_table import failure_table
from eval.ik_order_table import ik_order_table
from eval.main_table import main_table
from eval.run_timing import read_run_summary, timing_markdown
from eval.scale_table import scale_table
from pregrasp.errors import AssetError, StageError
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
        ends = f"\nWhere the paths end (every path tried, all seeds):\n\n{failure_table(rs)}"
        out.append({"title": m.title or n, "markdown": head + table_markdown(m, rs, runs) + ends, "images": []})
    return out, runs


def run_arrays(run_dir: Path) -> tuple[dict | None, dict | None]:
    """(trajectory.npz, motion.npz) arrays of a run folder, None for a file it lacks."""
    out = []
    for name in ("trajectory.npz", "motion.npz"):
        p = Path(run_dir) / name
        if p.is_file():
            with np.load(p) as z:
                out.append(dict(z))
        else:
            out.append(None)
    return out[0], out[1]


def hand_joint_names(nq: int) -> list[str] | None:
    """The built hand's joint names (the order of ``hand_q``) when its metadata is at hand and
    has ``nq`` joints, else None (the MCAP writer then names them ``q0`` ...)."""
    from pregrasp.hand.hand_metadata import HandMetadata
    from pregrasp.hand.hand_model import hand_paths

    try:
        names = HandMetadata.load(hand_paths()[1]).joint_names
    except AssetError:  # no hand fetched here, or a broken cache: only the names are lost
        return None
    return names if len(names) == nq else None


def write_report(exp_dir: Path, out: Path, names: list[str] | None = None) -> Path:
    """``out/report.md``, ``out/report.html``, ``out/sections.json``, ``out/<experiment>/*.png``
    and ``out/<experiment>.mcap`` for each experiment; returns report.md."""
    from eval.experiment_plots import experiment_plots
    from eval.mcap_log import write_experiment
    from eval.plots import pyplot
    from eval.report_html import write_html

    pyplot()  # a missing 'report' extra fails here, before any work
    exp_dir, out = Path(exp_dir), Path(out)
    secs, runs = sections(exp_dir, names)
    if not secs:
        raise StageError("no experiment runs found (expected <experiment>/<cell>/seed<S>/metrics.json)",
                         path=exp_dir)
    out.mkdir(parents=True, exist_ok=True)
    joint_names: list[str] | None = None
    for (name, rs), sec in zip(runs.items(), secs):
        trajs, motions = [], []
        for m in rs:
            tr, mo = run_arrays(exp_dir / name / m["cell"] / f"seed{m['seed']}")
            trajs.append(tr)
            motions.append(mo)
            if mo is not None and joint_names is None:
                joint_names = hand_joint_names(np.shape(mo["hand_q"])[1])
        write_experiment(out / f"{name}.mcap", rs, {name: sec["markdown"]}, trajs, motions=motions,
                         joint_names=joint_names)
        if rs:
            kind = load_experiment(name)[1].table
            sec["images"] = [p.relative_to(out).as_posix() for p in experiment_plots(kind, rs, runs, out / name)]
    summaries = {n: read_run_summary(exp_dir / n) for n in runs}
    secs.insert(0, {"title": "Hardware and wall time", "markdown": timing_markdown(runs, summaries), "images": []})
    md = "# Experiments\n\n" + "".join(
        f"## {s['title']}\n\n{s['markdown']}\n" + "".join(f"![{Path(i).stem}]({i})\n" for i in s["images"])
        + ("\n" if s["images"] else "") for s in secs)
    write_text(out / "report.md", md)
    write_text(out / "sections.json", json.dumps(secs, indent=2) + "\n")
    write_html(out, "Experiments", secs)
    return out / "report.md"
