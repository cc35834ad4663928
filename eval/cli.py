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


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="tables from planning runs")
    s = p.add_subparsers(dest="eval_command", required=True)
    q = s.add_parser("table", help="the main table (paper Table 1) beside the paper's numbers")
    q.add_argument("--runs", default="data/plan")
    q.add_argument("--out", default=None, help="also write the Markdown here")
    q.set_defaults(func=_table)


__all__ = ["register"]
