"""``pregrasp datagen``: the DVC ``datagen`` stage (certified grasps per object, context and scale)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pregrasp.cli.executor_option import add_executor_options, apply_executor_options


def _datagen(args) -> int:
    from datagen.stage import run_datagen
    from pregrasp.params import resolve_params

    params = apply_executor_options(resolve_params(args.params, args.profile), args)
    s = run_datagen(params, Path(args.out), cells=args.cells, params_path=args.params)
    rest = f", {len(s['not_selected'])} not selected" if s["not_selected"] else ""
    print(f"datagen ({s['profile']} profile): {s['cells_planned']} cells: {len(s['done'])} done, "
          f"{len(s['skipped'])} skipped (current), {len(s['failed'])} failed{rest}; {s['grasps']} grasps -> "
          f"{s['manifest']}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("datagen", help="generate certified grasps (the DVC 'datagen' stage; resumes)")
    p.add_argument("--params", default="params.yaml")
    p.add_argument("--profile", default=None, help="smoke | paper (default: params.yaml's 'profile')")
    p.add_argument("--out", required=True, help="output folder (shards/, dataset.json)")
    p.add_argument("--cells", nargs="+", metavar="KEY", default=None,
                   help="compute only these cells, e.g. 013_apple__table__s1.000-1.000-1.000")
    add_executor_options(p)
    p.set_defaults(func=_datagen)


__all__ = ["register"]
