"""``pregrasp bench``: speed figures as ratios against a baseline measured in the same run."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pregrasp.io.atomic_write import write_json


def _bench_fk(args) -> int:
    """Batched numpy fingertip FK vs pinocchio called per configuration."""
    from pregrasp.hand.hand_model import load_hand

    hand = load_hand()
    rng = np.random.default_rng(0)
    q = hand.random_q(rng, args.batch)
    hand.kinematics.forward(q[:8])
    t = time.perf_counter()
    hand.kinematics.forward(q)
    t_batched = time.perf_counter() - t
    n_ref = min(args.batch, 2000)
    t = time.perf_counter()
    for qi in q[:n_ref]:
        hand.fingertips_pinocchio(qi)
    t_ref = (time.perf_counter() - t) * args.batch / n_ref
    t = time.perf_counter()
    hand.kinematics.jacobians(q)
    t_jac = time.perf_counter() - t
    res = {"batch": args.batch, "fk_batched_per_s": args.batch / t_batched,
           "fk_pinocchio_loop_per_s": args.batch / t_ref, "speedup": t_ref / t_batched,
           "jacobian_batched_per_s": args.batch / t_jac}
    return report("fk", res, args.out)


def _bench_objects(args) -> int:
    """Object processing time per object, hull vs CoACD, computed afresh (cache bypassed)."""
    import tempfile

    from pregrasp.geometry.processed_object import process_object
    from pregrasp.manifest.object_registry import ObjectRegistry

    reg = ObjectRegistry()
    ids = args.objects or reg.ids()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for oid in ids:
            obj = process_object(reg.get(oid), cache_dir=Path(tmp), manifest_path=reg.path(oid))
            rows[oid] = {"collision_kind": obj.collision_kind, "n_parts": obj.info["n_parts"],
                         **{f"{k}_s": round(v, 3) for k, v in obj.info["timings_s"].items()}}
            print(f"{oid:24s} {obj.collision_kind:5s} parts={obj.info['n_parts']:2d} "
                  f"collision parts {obj.info['timings_s']['collision']:6.2f} s, "
                  f"total {obj.info['timings_s']['total']:6.2f} s")
    by = {}
    for kind in ("hull", "coacd"):
        t = [r["total_s"] for r in rows.values() if r["collision_kind"] == kind]
        if t:
            by[kind] = {"n": len(t), "median_total_s": float(np.median(t)), "max_total_s": float(np.max(t))}
    return report("objects", {"per_object": rows, "by_collision": by}, args.out)


def _bench_wrench(args) -> int:
    """Batched wrench-closure checks per second against the per-grasp proxsuite reference."""
    from pregrasp.feasibility.wrench_batched import CHUNK, wrench_closure_batched
    from pregrasp.feasibility.wrench_config import WrenchConfig
    from pregrasp.feasibility.wrench_qp import wrench_closure_qp

    rng = np.random.default_rng(0)
    B, n = args.batch, args.contacts
    d = rng.normal(size=(B, n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    points, normals = 0.05 * d, d + 0.3 * rng.normal(size=(B, n, 3))
    cfg = WrenchConfig()
    wrench_closure_batched(points[:64], normals[:64], cfg)
    t = time.perf_counter()
    bt = wrench_closure_batched(points, normals, cfg, chunk=B)
    t_one = time.perf_counter() - t
    t = time.perf_counter()
    bt = wrench_closure_batched(points, normals, cfg)
    t_b = time.perf_counter() - t
    par = _wrench_processes(points, normals, cfg, args.workers) if args.workers > 1 else None
    n_ref = min(B, args.reference)
    t = time.perf_counter()
    qp = wrench_closure_qp(points[:n_ref], normals[:n_ref], cfg)
    t_q = time.perf_counter() - t
    res = {"batch": B, "contacts": n, "chunk": CHUNK, "batched_checks_per_s": B / t_b,
           "unchunked_checks_per_s": B / t_one, "proxsuite_checks_per_s": n_ref / t_q,
           "speedup": (B / t_b) / (n_ref / t_q), "feasible_fraction": float(bt.feasible.mean()),
           **({"workers": args.workers, "parallel_checks_per_s": par,
               "parallel_speedup": par / (n_ref / t_q)} if par else {}),
           "agreement_with_reference": float((bt.feasible[:n_ref] == qp.feasible).mean()),
           "undecided": int(bt.undecided.sum())}
    return report("wrench", res, args.out)


def _wrench_part(a) -> int:
    from pregrasp.feasibility.wrench_batched import wrench_closure_batched

    return int(wrench_closure_batched(*a).feasible.sum())


def _wrench_processes(points: np.ndarray, normals: np.ndarray, cfg, workers: int) -> float:
    """Checks per second with the batch split over ``workers`` processes (started and warmed
    before the clock runs), as datagen's cells run on the local executor."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as ex:
        list(ex.map(_wrench_part, [(points[:64], normals[:64], cfg)] * workers))
        parts = np.array_split(np.arange(len(points)), workers)
        t = time.perf_counter()
        list(ex.map(_wrench_part, [(points[i], normals[i], cfg) for i in parts]))
        return len(points) / (time.perf_counter() - t)


def report_path(name: str, out: str | None) -> Path:
    """Where :func:`report` writes a benchmark's JSON: ``out``, else ``bench/<name>.json``."""
    return Path(out or f"bench/{name}.json")


def report(name: str, res: dict, out: str | None) -> int:
    """Print a benchmark's figures and write them as JSON (:func:`report_path`)."""
    print(json.dumps({k: v for k, v in res.items() if k != "per_object"}, indent=2))
    path = report_path(name, out)
    write_json(path, res)
    print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (print figures, write JSON)")
    s = p.add_subparsers(dest="bench_command", metavar="WHAT")
    s.required = True
    fk = s.add_parser("fk", help="batched fingertip kinematics vs per-configuration pinocchio")
    fk.add_argument("--batch", type=int, default=10000)
    fk.add_argument("--out")
    fk.set_defaults(func=_bench_fk)
    wr = s.add_parser("wrench", help="batched wrench-closure checks vs the per-grasp proxsuite QP")
    wr.add_argument("--batch", type=int, default=20000)
    wr.add_argument("--contacts", type=int, default=5)
    wr.add_argument("--reference", type=int, default=2000, help="grasps solved one by one for the baseline")
    wr.add_argument("--workers", type=int, default=2, help="processes for the parallel figure (1: none)")
    wr.add_argument("--out")
    wr.set_defaults(func=_bench_wrench)
    # stage packages add their own benchmarks through this entry-point group
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group="pregrasp.bench"), key=lambda e: e.name):
        ep.load()(s)
    ob = s.add_parser("objects", help="object processing time, hull vs CoACD")
    ob.add_argument("objects", nargs="*")
    ob.add_argument("--out")
    ob.set_defaults(func=_bench_objects)
