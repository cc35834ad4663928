"""``pregrasp eval table --runs DIR``: the main table (paper Table 1) from plan runs."""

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
    import platform

    import numpy as np

    from eval.aggregate import load_runs
    from eval.main_table import main_table
    from eval.mcap_log import write_experiment
    from pregrasp.errors import StageError
    from pregrasp.io.atomic_write import write_text

    runs_dir, out = Path(args.runs), Path(args.out)
    by_scene = load_runs(runs_dir)
    if not by_scene:
        raise StageError("no plan runs found (expected <scenario>/seed<S>/metrics.json)", path=runs_dir)
    md = main_table(by_scene)
    runs = [m for scene in sorted(by_scene) for m in sorted(by_scene[scene], key=lambda m: m["seed"])]
    trajs = []
    for m in runs:
        p = runs_dir / m["scenario"] / f"seed{m['seed']}" / "trajectory.npz"
        trajs.append(dict(np.load(p)) if p.is_file() else None)
    out.mkdir(parents=True, exist_ok=True)
    write_experiment(out / "main.mcap", runs, {"main": md}, trajs)
    wall = sum(m["wall_time_s"] for m in runs)
    head = (f"# Main table (paper Table 1)\n\nRuns: {len(runs)}; planning wall time {wall:.1f} s in all; "
            f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}; "
            f"profile: {runs[0].get('profile')}.\n\n")
    write_text(out / "report.md", head + md)
    write_text(out / "summary.json", json.dumps({"runs": len(runs), "wall_s": wall}, indent=2) + "\n")
    print(head + md)
    print(f"-> {out}/report.md, {out}/main.mcap")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="tables from planning runs")
    s = p.add_subparsers(dest="eval_command", required=True)
    q = s.add_parser("table", help="the main table (paper Table 1) beside the paper's numbers")
    q.add_argument("--runs", default="data/plan")
    q.add_argument("--out", default=None, help="also write the Markdown here")
    q.set_defaults(func=_table)
    q = s.add_parser("report", help="the main table as report.md plus main.mcap (metrics, tables, trajectories)")
    q.add_argument("--runs", default="data/plan")
    q.add_argument("--out", default="data/report")
    q.set_defaults(func=_report)


__all__ = ["register"]
