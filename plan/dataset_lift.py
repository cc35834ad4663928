"""How far the grasp-and-lift test can be trusted: it run on the dataset's own certified grasps
(``pregrasp plan-lift``). A grasp the certification passed and the lift drops says as much
about the lift's finger controller, or about how much force the grasp asks of a hand, as about
the planner; this puts figures on both per (object, context, scale) cell."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from plan.grasp_lift import LiftConfig, lift_test


def lift_cell(shards_dir: Path, key: str, n: int, params: dict, cfg: LiftConfig) -> dict:
    """Lift ``n`` grasps of cell ``key`` (evenly spread over the shard's order); the cell's
    figures and one row per grasp. Raises StageError naming the shard if it is unreadable."""
    from datagen.cell import PreparedCell
    from datagen.shard_io import read_shard

    shard = read_shard(Path(shards_dir) / key)
    b = shard.batch
    cell = PreparedCell(b.object_id, b.context_id, tuple(b.scale), 0, params, None)
    idx = np.unique(np.linspace(0, len(b.hand_q) - 1, min(n, len(b.hand_q))).astype(int))
    rows = []
    for i in idx:
        r = lift_test(cell.hand, cell.obj, b.object_pose, cell.ctx.boxes, b.hand_q[i], cell.obj.friction_mu, cfg)
        rows.append({"grasp": int(i), **r})
    force = [r["holding_force_N"] for r in rows if r["holding_balanced"]]
    return {"cell": key, "object": b.object_id, "context": b.context_id, "mass_kg": round(float(cell.obj.mass_kg), 4),
            "controller": cfg.controller, "lifted": len(rows), "held": sum(r["held"] for r in rows),
            "balanced": len(force),
            "holding_force_N": [round(float(np.min(force)), 2), round(float(np.median(force)), 2),
                                round(float(np.max(force)), 2)] if force else None,
            "median_slip_m": round(float(np.median([r["slip_m"] for r in rows])), 4), "grasps": rows}


def lift_cells(params: dict, dataset_dir: str | Path, keys: list[str], n: int, controller: str | None = None,
               progress: bool = True) -> list[dict]:
    """:func:`lift_cell` for each cell key of the dataset at ``dataset_dir``, with
    ``plan.lift_test`` (its ``controller`` replaced by ``controller`` when given)."""
    from tqdm import tqdm

    from pregrasp.errors import UnknownNameError

    shards = Path(dataset_dir) / "shards"
    have = sorted(q.name[:-len(".json")] for q in shards.glob("*.json") if not q.name.endswith(".timing.json"))
    for k in keys:  # every name checked before any work
        if k not in have:
            raise UnknownNameError("dataset cell", k, have, path=shards, field="--cell")
    cfg = LiftConfig.from_dict((params.get("plan") or {}).get("lift_test"))
    if controller is not None:
        cfg = replace(cfg, controller=controller)
    return [lift_cell(shards, k, n, params, cfg) for k in tqdm(keys, desc="lift", disable=not progress)]
