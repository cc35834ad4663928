"""``pregrasp bench datagen``: certified grasps per second end to end, per phase."""

from __future__ import annotations

import argparse
import time


def _bench(args) -> int:
    from datagen.generation import generate_cell
    from pregrasp.cli.bench import report
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    rows, total_grasps, total_s = [], 0, 0.0
    for cell in args.cells:
        obj, ctx = cell.split(":")
        t = time.perf_counter()
        b = generate_cell(obj, ctx, (1.0, 1.0, 1.0), args.grasps, args.max_attempts, 0, params)
        dt = time.perf_counter() - t
        total_grasps += len(b)
        total_s += dt
        walk_rate = (len(b) - b.seeds_found) / b.timings_s["walk"] if b.timings_s["walk"] > 0 else 0.0
        rows.append({"cell": cell, "grasps": len(b), "attempted": b.attempted, "seeds": b.seeds_found,
                     "wall_s": round(dt, 3), "grasps_per_s": len(b) / dt, "walk_grasps_per_s": walk_rate,
                     "acceptance": len(b) / max(1, b.attempted), "timings_s": b.timings_s, "rejections": b.stats})
        print(f"{cell:28s} {len(b):4d} grasps in {dt:6.1f} s ({len(b) / dt:5.2f}/s; walk {walk_rate:5.2f}/s), "
              f"acceptance {len(b) / max(1, b.attempted):.3f}, seeds {b.seeds_found}")
    res = {"cells": rows, "grasps": total_grasps, "wall_s": total_s,
           "certified_grasps_per_s": total_grasps / total_s if total_s else 0.0, "workers": 1}
    return report("datagen", res, args.out)


def _bench_stage(args) -> int:
    """The whole datagen stage of a profile into a fresh folder, on the profile's executor: the
    end-to-end figure (certified grasps per second of wall time, seed search and shard writing
    included), with where the processes' time went."""
    import json
    import tempfile
    from collections import Counter
    from pathlib import Path

    from datagen.stage import run_datagen
    from pregrasp.cli.bench import report
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    with tempfile.TemporaryDirectory(prefix="pregrasp-bench-datagen-") as tmp:
        out = Path(args.work) if args.work else Path(tmp)
        t = time.perf_counter()
        s = run_datagen(params, out, params_path=args.params)
        wall = time.perf_counter() - t
        if s["skipped"]:
            print(f"note: {len(s['skipped'])} cells were already current in {out} and were not recomputed")
        cpu, cells = Counter(), Counter()
        for f in sorted((out / "shards").glob("*.timing.json")):
            shard = json.loads(f.with_name(f.name.replace(".timing.json", ".json")).read_text())
            kind = "with_grasps" if shard["n_grasps"] else "seedless"
            cells[kind] += 1
            for k, v in json.loads(f.read_text())["timings_s"].items():
                if k in ("seeds", "walk", "setup"):
                    cpu[f"{kind}_{k}"] += v
        ds = json.loads((out / "dataset.json").read_text())
    res = {"profile": s["profile"], "workers": (params.get("executor") or {}).get("workers"),
           "cells": s["cells_planned"], "cells_with_grasps": cells["with_grasps"], "grasps": s["grasps"],
           "wall_s": round(wall, 1), "certified_grasps_per_s": round(s["grasps"] / wall, 2),
           "process_s": {k: round(v, 1) for k, v in sorted(cpu.items())},
           "acceptance_rate_by_context": ds.get("acceptance_rate_by_context"), "recomputed": len(s["done"])}
    return report("datagen_stage", res, args.out)


def register(sub: argparse._SubParsersAction) -> None:
    st = sub.add_parser("datagen-stage", help="the whole datagen stage of a profile: certified grasps per second")
    st.add_argument("--params", default="params.yaml")
    st.add_argument("--profile", default=None)
    st.add_argument("--work", default=None, help="folder to generate into (default: a temporary one, removed after)")
    st.add_argument("--out")
    st.set_defaults(func=_bench_stage)
    p = sub.add_parser("datagen", help="certified grasps per second (single process)")
    p.add_argument("cells", nargs="*", default=["013_apple:table", "003_cracker_box:wall", "036_wood_block:table"],
                   help="OBJECT:CONTEXT cells")
    p.add_argument("--grasps", type=int, default=60)
    p.add_argument("--max-attempts", type=int, default=4000)
    p.add_argument("--params", default="params.yaml")
    p.add_argument("--profile", default=None)
    p.add_argument("--out")
    p.set_defaults(func=_bench)
