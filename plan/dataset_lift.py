"""How far the grasp-and-lift test can be trusted: the test run on the dataset's own certified
grasps (``pregrasp plan-lift``). A grasp the certification passed and the lift drops says as
much about the grip, or about how much force the grasp asks of a hand, as about the planner;
this puts figures on both per (object, context, scale) cell."""

from __future__ import annotations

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
            "lifted": len(rows), "held": sum(r["held"] for r in rows),
            "held_by_squeeze": {f"{lv:g}": sum(r["by_squeeze"][j]["held"] for r in rows)
                                for j, lv in enumerate(cfg.squeeze_levels_rad)},
            "balanced": len(force),
            "holding_force_N": [round(float(np.min(force)), 2), round(float(np.median(force)), 2),
                                round(float(np.max(force)), 2)] if force else None,
            "median_slip_m": round(float(np.median([r["slip_m"] for r in rows])), 4) if rows else None,
            "grasps": rows}


def dataset_cells(dataset_dir: str | Path, cells: list[str] | None = None, objects: list[str] | None = None
                  ) -> list[str]:
    """The cell keys ``cells`` of the dataset at ``dataset_dir`` (those its ``dataset.json`` lists)
    followed by every cell of each of ``objects`` (in key order), each once; UnknownNameError
    (listing what the dataset holds) for a name it does not hold."""
    from datagen.dataset import MANIFEST_NAME, read_dataset_manifest
    from pregrasp.errors import UnknownNameError

    where = Path(dataset_dir) / MANIFEST_NAME
    have = sorted(row["cell_key"] for row in read_dataset_manifest(dataset_dir)["cells"])
    for k in cells or []:
        if k not in have:
            raise UnknownNameError("dataset cell", k, have, path=where, field="--cell")
    out = list(cells or [])
    owners = sorted({k.split("__")[0] for k in have})
    for o in objects or []:
        if o not in owners:
            raise UnknownNameError("dataset object", o, owners, path=where, field="--object")
        out += [k for k in have if k.split("__")[0] == o]
    return list(dict.fromkeys(out))


def lift_cells(params: dict, dataset_dir: str | Path, keys: list[str] | None, n: int,
               objects: list[str] | None = None, progress: bool = True) -> list[dict]:
    """:func:`lift_cell` for the cells :func:`dataset_cells` names (``keys``, then every cell of
    ``objects``) of the dataset at ``dataset_dir``, with ``plan.lift_test``."""
    from tqdm import tqdm

    from datagen.dataset import SHARDS_DIR

    keys = dataset_cells(dataset_dir, keys, objects)  # every name checked before any work
    shards = Path(dataset_dir) / SHARDS_DIR
    cfg = LiftConfig.from_dict((params.get("plan") or {}).get("lift_test"))
    return [lift_cell(shards, k, n, params, cfg) for k in tqdm(keys, desc="lift", disable=not progress)]


def render_lift(cells: list[dict], path: str | Path) -> Path:
    """One row per cell of :func:`lift_cells`: each lifted grasp at the fingertip force it needs to
    hold the object (log scale; grasps no forces balance at the right edge), filled where the
    lift held, hollow where it dropped the object; PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.0, 0.6 * len(cells) + 1.8))
    balanced = [g["holding_force_N"] for c in cells for g in c["grasps"] if g["holding_balanced"]]
    top = max(balanced, default=10.0) * 3.0  # where "no forces balance" is drawn
    for y, c in enumerate(cells):
        for g in c["grasps"]:
            x = g["holding_force_N"] if g["holding_balanced"] else top
            ax.scatter([x], [y], s=40, marker="o", facecolors="tab:green" if g["held"] else "none",
                       edgecolors="tab:green" if g["held"] else "tab:red", linewidths=1.2)
    ax.axvline(top / 1.7, color="0.7", linewidth=0.8)
    ax.text(top, len(cells) - 0.5, "no forces\nbalance", ha="center", va="top", fontsize=7, color="0.4")
    ax.set_xscale("log")
    ax.set_yticks(range(len(cells)), [f"{c['cell']} ({c['mass_kg']:.2f} kg)" for c in cells], fontsize=7)
    ax.set_xlabel("largest fingertip force needed to hold the weight (N)")
    held = sum(c["held"] for c in cells)
    lifted = sum(c["lifted"] for c in cells)
    ax.set_title(f"grasp-and-lift of certified dataset grasps: {held} of {lifted} held (filled), dropped hollow",
                 fontsize=9)
    ax.set_ylim(-0.5, len(cells) - 0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
