"""``pregrasp eval run``: an experiment manifest expanded into plan runs, fanned out with the
executor, each written by the plan run writer to ``OUT/<experiment>/<cell>/seed<S>/``, plus
``OUT/<experiment>/summary.json`` (the runs) and ``OUT/<experiment>/run_summary.json`` (when,
how long, on what: :mod:`eval.run_timing`). Neither enters a run's hash or its outputs.

Resume: a run whose ``metrics.json`` parses and carries the run's current hash (the plan settings
with the cell's overrides, and the models' own recorded hashes: :func:`plan.stage.plan_hash`) is
kept as is; every write is atomic, so an interrupted experiment loses no finished run, and a run
whose settings changed is recomputed.

Reuse: a run that is not finished but has a twin elsewhere under ``OUT`` (another experiment's
finished run of the same scenario and seed with the same hash: the ``ik_order`` reverse cells
are the ``main`` runs, the ``ablation`` full cells are ``main``'s plate and food container) is
copied from it instead of planned again; its metrics name the twin (``reused_from``).

Precedence of the run settings: command line, then the profile's ``eval`` section of
``params.yaml`` (``seeds``, ``budget_paths``, ``scenarios``), then the manifest (``seeds``,
``budget_paths``), then the profile's ``plan`` section.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from eval.run_timing import RUN_SUMMARY, now_iso, read_run_summary, run_record
from plan.rollout_worlds import runs_with_rollout_processes
from pregrasp.errors import ManifestError, StageError
from pregrasp.executor import Failure, concurrent_runs, make_executor
from pregrasp.io.atomic_write import write_json
from pregrasp.manifest.experiment_manifest import ExperimentManifest


@dataclass(frozen=True)
class RunJob:
    """One plan run of an experiment: what the run function needs (picklable)."""

    experiment: str
    cell: str
    row: str
    scenario: str
    seed: int
    params: dict  # the effective parameters, the cell's overrides merged into params['plan']
    models: str  # folder with cvae/, score/ and the label sets the score was fitted on
    dataset: str  # datagen output folder
    out_dir: str  # OUT/<experiment>/<cell>/seed<S>
    extra: dict = field(default_factory=dict)  # keys added to metrics.json (plan_hash, experiment, cell, ...)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _split(values: str | Sequence[str] | None) -> list[str] | None:
    if values is None:
        return None
    if isinstance(values, str):
        values = [values]
    return [v.strip() for s in values for v in s.split(",") if v.strip()]


def expand(manifest: ExperimentManifest, params: dict, out: Path, models: Path, dataset: Path,
           seeds: Sequence[int] | None = None, rows=None, cells=None, budget_paths: int | None = None
           ) -> list[RunJob]:
    """Every (cell, seed) of ``manifest`` selected by ``rows`` / ``cells`` (names, or comma lists),
    as run jobs in manifest order, cell-major. Raises ManifestError for a row or cell that names
    nothing."""
    from plan.stage import plan_hash

    ev = params.get("eval") or {}
    seeds = list(seeds if seeds is not None else (ev.get("seeds") or manifest.seeds))
    budget = budget_paths or ev.get("budget_paths") or manifest.budget_paths
    rows, cells, scen = _split(rows), _split(cells), ev.get("scenarios")
    chosen = list(manifest.cells)
    for what, sel, key in (("row", rows, lambda c: c.row_label), ("cell", cells, lambda c: c.name)):
        if sel is not None:
            valid = sorted({key(c) for c in chosen})
            bad = [s for s in sel if s not in valid]
            if bad:
                raise ManifestError(f"unknown {what} '{bad[0]}' of experiment '{manifest.id}'; valid: "
                                    + ", ".join(valid), field=f"--{what}")
            chosen = [c for c in chosen if key(c) in sel]
    if scen:
        chosen = [c for c in chosen if c.scenario in scen]
    jobs = []
    for c in chosen:
        unknown = sorted(set(c.plan) - set(params["plan"]))
        if unknown:
            valid = ", ".join(sorted(params["plan"]))
            raise ManifestError(f"cell '{c.name}' sets plan key '{unknown[0]}', which the profile's plan settings "
                                f"do not have; valid: {valid}", field=f"cells.{c.name}.plan")
        over = c.plan_overrides()
        if budget:
            over["budget_paths"] = int(budget)
        p = copy.deepcopy(params)
        p["plan"] = _merge(p["plan"], over)
        h = plan_hash(p, models)
        for s in seeds:
            extra = {"plan_hash": h, "experiment": manifest.id, "cell": c.name, "row": c.row_label,
                     "overrides": over}
            jobs.append(RunJob(manifest.id, c.name, c.row_label, c.scenario, int(s), p, str(models), str(dataset),
                               str(Path(out) / manifest.id / c.name / f"seed{int(s)}"), extra))
    return jobs


def finished(job: RunJob) -> dict | None:
    """The run's metrics when its folder holds a complete, current ``metrics.json``, else None."""
    p = Path(job.out_dir) / "metrics.json"
    try:
        m = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return m if isinstance(m, dict) and m.get("plan_hash") == job.extra["plan_hash"] else None


def twins(out: Path) -> dict[tuple, Path]:
    """Finished runs under ``OUT/<experiment>/<cell>/seed<S>/`` by (plan_hash, scenario, seed)."""
    found: dict[tuple, Path] = {}
    for p in sorted(Path(out).glob("*/*/seed*/metrics.json")):
        try:
            m = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if isinstance(m, dict) and m.get("plan_hash") and "reused_from" not in m:
            found.setdefault((m["plan_hash"], m.get("scenario"), m.get("seed")), p.parent)
    return found


def reuse(job: RunJob, twin: Path, out: Path) -> dict:
    """Copy the twin run's files into the job's folder (metrics last, with the job's own keys and
    ``reused_from``: the twin's folder relative to ``OUT``); returns the metrics."""
    from pregrasp.io.atomic_write import write_bytes

    dst = Path(job.out_dir)
    dst.mkdir(parents=True, exist_ok=True)
    for f in sorted(twin.iterdir()):
        if f.is_file() and f.name != "metrics.json" and not f.name.startswith("."):
            write_bytes(dst / f.name, f.read_bytes())
    m = json.loads((twin / "metrics.json").read_text()) | job.extra
    m["reused_from"] = twin.relative_to(out).as_posix()
    write_json(dst / "metrics.json", m)
    return m


def plan_job(job: RunJob) -> dict:
    """The real run function: :func:`plan.stage.run_one` (planner, or baseline for baseline cells)."""
    from plan.stage import run_one

    return run_one(job.scenario, job.seed, job.params, Path(job.models), Path(job.dataset), Path(job.out_dir),
                   job.extra)


def run_experiment(manifest: ExperimentManifest, params: dict, out: Path, models: Path, dataset: Path,
                   seeds=None, rows=None, cells=None, budget_paths: int | None = None,
                   run_fn: Callable[[RunJob], dict] = plan_job) -> dict:
    """Run what is not finished yet; write and return ``OUT/<experiment>/summary.json``
    (``runs``: per run cell, seed, success, r_suc, n_path, wall_time_s, resumed; ``failed``), and
    write ``OUT/<experiment>/run_summary.json`` (:func:`eval.run_timing.run_record`).
    ``run_fn`` must be picklable for the process executor and write ``job.out_dir/metrics.json``
    with ``job.extra`` merged in. Raises StageError after the summary when a run failed."""
    started, t0 = now_iso(), time.perf_counter()
    jobs = expand(manifest, params, out, models, dataset, seeds, rows, cells, budget_paths)
    done = {j.out_dir: m for j in jobs if (m := finished(j)) is not None}
    have = twins(out)
    reused = set()
    for j in jobs:
        twin = have.get((j.extra["plan_hash"], j.scenario, j.seed))
        if j.out_dir not in done and twin is not None and twin != Path(j.out_dir):
            done[j.out_dir] = reuse(j, twin, Path(out))
            reused.add(j.out_dir)
    todo = [j for j in jobs if j.out_dir not in done]
    executor = make_executor(params.get("executor"))
    todo = runs_with_rollout_processes(todo, executor, params.get("executor"))
    results = executor.map(run_fn, todo, desc=f"{manifest.id} runs")
    failed = {}
    for j, m in zip(todo, results):
        if isinstance(m, Failure):
            failed[f"{j.cell}/seed{j.seed}"] = m.error
        else:
            done[j.out_dir] = m
    computed = {j.out_dir for j in todo}
    runs = [{"cell": j.cell, "seed": j.seed, "resumed": j.out_dir not in computed and j.out_dir not in reused,
             "reused": j.out_dir in reused}
            | {k: done[j.out_dir].get(k) for k in ("scenario", "success", "r_suc", "n_path", "wall_time_s")}
            for j in jobs if j.out_dir in done]
    summary = {"experiment": manifest.id, "profile": params.get("profile"), "runs": runs, "failed": failed,
               "computed": len(todo) - len(failed), "reused": len(reused),
               "resumed": len(jobs) - len(todo) - len(reused)}
    write_json(Path(out) / manifest.id / "summary.json", summary)
    folder = Path(out) / manifest.id
    cfg = params.get("executor") or {}
    write_json(folder / RUN_SUMMARY, run_record(manifest.id, started, time.perf_counter() - t0, summary["computed"],
                                                summary["resumed"], len(failed), cfg.get("backend", "local"),
                                                concurrent_runs(executor, cfg), read_run_summary(folder), len(reused)))
    if failed:
        raise StageError(f"{len(failed)} runs of experiment '{manifest.id}' failed: "
                         + "; ".join(f"{k}: {e}" for k, e in failed.items()))
    return summary
