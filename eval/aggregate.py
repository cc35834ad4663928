"""Per-cell aggregation of planning runs: mean (std) over runs of r_suc and N_path, the success
count, wall time and the certification figures. r_suc is averaged over the successful runs (a
failed run has no first successful path); N_path over the successful runs too, as the paper
does; a cell where every run failed within budget is NA."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _ms(values: list[float]) -> tuple[float, float] | None:
    if not values:
        return None
    a = np.asarray(values, float)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


def aggregate(runs: list[dict]) -> dict:
    """Summary of the runs of one cell (each a plan ``metrics.json`` dict)."""
    ok = [r for r in runs if r.get("success")]
    cert = [r.get("certification") or {} for r in runs]
    lift = [r.get("lift") for r in ok if r.get("lift")]
    hold = [x["holding_force_N"] for x in lift if x.get("holding_balanced")]
    return {
        "runs": len(runs),
        "successes": len(ok),
        "r_suc": _ms([r["r_suc"] for r in ok]),
        "n_path": _ms([r["n_path"] for r in ok]),
        "wall_time_s": _ms([r["wall_time_s"] for r in runs]),
        "certified": sum(bool(c.get("certified")) for c in cert),
        "max_penetration_m": max((max(c.get("max_penetration_fingertip_object_m", 0.0),
                                      c.get("max_penetration_object_environment_m", 0.0)) for c in cert), default=None),
        "lift_held": sum(bool(x.get("held")) for x in lift) if lift else 0,
        # the fingertip force the lifted grasps need to hold the weight (plan.grasp_lift), median
        "holding_force_N": float(np.median(hold)) if hold else None,
    }


def fmt(ms: tuple[float, float] | None, digits: int = 3) -> str:
    """``mean (std)`` or ``NA``."""
    return "NA" if ms is None else f"{ms[0]:.{digits}f} ({ms[1]:.{digits}f})"


def fmt_force(value: float | None) -> str:
    """A force in newtons to one decimal, or ``-``."""
    return "-" if value is None else f"{value:.1f}"


DIFF_NOTE = "\ndiff: ours minus the paper, means; NA where a side failed every run, - where a side has no number.\n"


def fmt_diff(ours: tuple[float, float] | None, paper: tuple[float, float] | None, *, have_ours: bool = True,
             have_paper: bool = True, digits: int = 3) -> str:
    """Ours minus the paper, means only, signed (``-0.417``). ``-`` when a side has nothing to
    compare (no runs of ours, or no number in the paper); ``NA`` when a side is NA (every run
    failed within budget)."""
    if not have_ours or not have_paper:
        return "-"
    if ours is None or paper is None:
        return "NA"
    return f"{ours[0] - paper[0]:+.{digits}f}"


def load_runs(folder: Path) -> dict[str, list[dict]]:
    """Plan runs under ``folder/<scenario>/seed*/metrics.json``, by scenario."""
    out: dict[str, list[dict]] = {}
    for p in sorted(Path(folder).glob("*/seed*/metrics.json")):
        m = json.loads(p.read_text())
        out.setdefault(m["scenario"], []).append(m)
    return out


def load_experiment_runs(folder: Path) -> list[dict]:
    """Runs of one experiment, ``folder/<cell>/seed*/metrics.json``, by cell name then seed."""
    runs = [json.loads(p.read_text()) for p in Path(folder).glob("*/seed*/metrics.json")]
    return sorted(runs, key=lambda m: (m.get("cell", m["scenario"]), m["seed"]))


def group(runs: list[dict], key) -> dict:
    """Runs grouped by ``key(run)``, groups in order of first appearance."""
    out: dict = {}
    for m in runs:
        out.setdefault(key(m), []).append(m)
    return out
