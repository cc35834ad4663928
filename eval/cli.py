"""``pregrasp eval``: ``table`` / ``report`` (the main table from plan-stage runs), ``run`` (an
experiment manifest's plan runs, resumable) and ``tables`` (every experiment's table and MCAP);
``pregrasp view RUN_DIR``: a Rerun recording of one run."""

from __future__ import annotations

import argparse
from pathlib import Path


def _table(args) -> int:
    from eval.aggregate import load_runs
    from eval.main_table import main_table
    from pregrasp.errors import StageError
    from pregrasp.io.atomic_write import write_text

    runs = load_runs(Path(args.runs))
    if not runs:
        raise StageError("no plan runs found (expected <scenario>/seed<S>/metrics.json)", path=args.runs)
    md = main_table(runs)
    print(md)
    if args.out:
        write_text(Path(args.out), md)
    return 0


def _report(args) -> int:
    import json

    from eval.aggregate import load_runs
    from eval.experiment_report import hand_joint_names, run_arrays
    from eval.main_table import main_table
    from eval.mcap_log import write_experiment
    from eval.plots import main_plots, pyplot
    from eval.report_html import write_html
    from eval.run_timing import hardware, hardware_text
    from pregrasp.errors import StageError
    from pregrasp.io.atomic_write import write_text

    pyplot()  # a missing 'report' extra fails here, before any work
    runs_dir, out = Path(args.runs), Path(args.out)
    by_scene = load_runs(runs_dir)
    if not by_scene:
        raise StageError("no plan runs found (expected <scenario>/seed<S>/metrics.json)", path=runs_dir)
    md = main_table(by_scene)
    runs = [m for scene in sorted(by_scene) for m in sorted(by_scene[scene], key=lambda m: m["seed"])]
    arrays = [run_arrays(runs_dir / m["scenario"] / f"seed{m['seed']}") for m in runs]
    motions = [mo for _, mo in arrays]
    nq = next((mo["hand_q"].shape[1] for mo in motions if mo is not None), None)
    out.mkdir(parents=True, exist_ok=True)
    write_experiment(out / "main.mcap", runs, {"main": md}, [tr for tr, _ in arrays], motions=motions,
                     joint_names=hand_joint_names(nq) if nq else None)
    pngs = [p.name for p in main_plots(by_scene, out)]
    wall = sum(m["wall_time_s"] for m in runs)
    line = (f"Runs: {len(runs)}; planning wall time {wall:.1f} s in all; "
            f"machine: {hardware_text(hardware())}; "
            f"profile: {runs[0].get('profile')}.")
    figs = "\n".join(f"![{Path(p).stem}]({p})" for p in pngs)
    head = f"# Main table (paper Table 1)\n\n{line}\n\n"
    write_text(out / "report.md", head + md + "\n" + figs + "\n")
    write_html(out, "Evaluation report", [{"title": "Main table (paper Table 1)", "markdown": line + "\n\n" + md,
                                           "images": pngs}])
    write_text(out / "summary.json", json.dumps({"runs": len(runs), "wall_s": wall}, indent=2) + "\n")
    print(head + md)
    print(f"-> {out}/report.md, {out}/report.html, {out}/main.mcap, " + ", ".join(f"{out}/{p}" for p in pngs))
    return 0


def _view(args) -> int:
    from eval.rerun_log import write_run_recording

    dest = write_run_recording(Path(args.run_dir), save=None if args.spawn else args.save, spawn=args.spawn,
                               params_path=args.params, scenario=args.scenario)
    print(f"-> {dest}" if dest is not None else "spawned the Rerun viewer")
    return 0


def _run(args) -> int:
    import time

    from eval.aggregate import load_experiment_runs
    from eval.experiment_runner import run_experiment
    from eval.failure_table import failure_table
    from pregrasp.errors import ManifestError
    from pregrasp.manifest.experiment_registry import load_experiment
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    names = [args.experiment] if args.experiment else list((params.get("eval") or {}).get("experiments") or [])
    if not names:
        raise ManifestError("no experiment given and none listed", path=args.params, field="eval.experiments")
    manifests = [load_experiment(n)[1] for n in names]  # every name checked before any run
    seeds = [int(s) for s in args.seeds.split(",")] if args.seeds else None
    for m in manifests:
        t0 = time.perf_counter()
        s = run_experiment(m, params, Path(args.out), Path(args.models), Path(args.dataset), seeds=seeds,
                           rows=args.row, cells=args.cell, budget_paths=args.budget_paths)
        ok = sum(bool(r["success"]) for r in s["runs"])
        print(f"experiment {m.id}: {len(s['runs'])} runs ({s['computed']} computed, {s['reused']} reused from "
              f"another experiment, {s['resumed']} resumed), "
              f"{ok} successful, {time.perf_counter() - t0:.1f} s -> {args.out}/{m.id}/")
        for r in s["runs"]:
            print(f"  {r['cell']} seed {r['seed']}: success {r['success']}, r_suc {r['r_suc']}, N_path {r['n_path']}, "
                  f"{r['wall_time_s']} s{' (resumed)' if r['resumed'] else ''}{' (reused)' if r['reused'] else ''}")
        these = {(r["cell"], r["seed"]) for r in s["runs"]}
        ran = [r for r in load_experiment_runs(Path(args.out) / m.id) if (r.get("cell"), r["seed"]) in these]
        print(f"\nwhere the paths end ({m.id}):\n" + failure_table(ran))
    return 0


def _tables(args) -> int:
    from eval.experiment_report import write_report

    names = [n.strip() for n in args.experiments.split(",")] if args.experiments else None
    p = write_report(Path(args.experiments_dir), Path(args.out), names)
    print(p.read_text())
    print(f"-> {p}, {args.out}/report.html, {args.out}/<experiment>/*.png, {args.out}/<experiment>.mcap")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Adds ``eval`` (``table``, ``report``, ``run``, ``tables``) and ``view``."""
    p = sub.add_parser("eval", help="tables from planning runs")
    s = p.add_subparsers(dest="eval_command", required=True)
    q = s.add_parser("table", help="the main table (paper Table 1) beside the paper's numbers")
    q.add_argument("--runs", default="data/plan")
    q.add_argument("--out", default=None, help="also write the Markdown here")
    q.set_defaults(func=_table)
    q = s.add_parser("report", help="the main table as report.md, report.html and PNG plots, plus main.mcap "
                                    "(metrics, tables, trajectories)")
    q.add_argument("--runs", default="data/plan")
    q.add_argument("--out", default="data/report")
    q.set_defaults(func=_report)
    q = s.add_parser("run", help="an experiment (manifests/experiments/<name>.yaml) as plan runs, resumable")
    q.add_argument("--experiment", default=None, help="experiment name or path (default: the profile's "
                                                      "eval.experiments)")
    q.add_argument("--params", default="params.yaml")
    q.add_argument("--profile", default=None, help="smoke | paper (default: params.yaml's profile)")
    q.add_argument("--models", default="data/train",
                   help="folder with cvae/, score/ and the label sets that score/metrics.json names "
                        "(labels/, labels_mined/)")
    q.add_argument("--dataset", default="data/datagen")
    q.add_argument("--out", required=True, help="runs go to OUT/<experiment>/<cell>/seed<S>/")
    q.add_argument("--row", action="append", default=None, help="only the cells of this row (repeat or comma list)")
    q.add_argument("--cell", action="append", default=None, help="only this cell (repeat or comma list)")
    q.add_argument("--seeds", default=None, help="comma list (default: eval.seeds, else the manifest's)")
    q.add_argument("--budget-paths", type=int, default=None, help="paths per run (default: eval.budget_paths, "
                                                                  "else the manifest's, else plan.budget_paths)")
    q.set_defaults(func=_run)
    q = s.add_parser("tables", help="every experiment's table beside the paper's: report.md, report.html, PNG plots, "
                                    "<name>.mcap")
    q.add_argument("--experiments-dir", required=True, help="the --out folder of 'eval run'")
    q.add_argument("--out", required=True)
    q.add_argument("--experiments", default=None, help="comma list (default: every experiment found)")
    q.set_defaults(func=_tables)
    v = sub.add_parser("view", help="a Rerun recording of one plan run (scene, object, fingertips, contacts, stages)")
    v.add_argument("run_dir", help="a plan run folder with metrics.json and trajectory.npz")
    v.add_argument("--save", default=None, help="where to write the .rrd (default: RUN_DIR/run.rrd)")
    v.add_argument("--spawn", action="store_true", help="open the Rerun viewer instead of writing a file")
    v.add_argument("--params", default="params.yaml", help="params file for object processing")
    v.add_argument("--scenario", default=None, help="scenario name or .yaml (default: the run's metrics.json)")
    v.set_defaults(func=_view)


__all__ = ["register"]
