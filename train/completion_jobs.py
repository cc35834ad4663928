"""The generators' completion check on held-out grasps, fanned out over the executor.

Each held-out grasp's check is independent of the others (its completions and IK starts are
seeded by the grasp's row, its cell rebuilt with the cell's own seed), so the grasps are grouped
by cell, the cells into jobs, and the jobs run wherever the executor puts them; the figures are
the same for any backend and any number of workers (tested). A job rebuilds each of its cells
once, for every mode and for the check of the dataset grasp itself (the recall).
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from dataclasses import dataclass

import numpy as np

from pregrasp.errors import StageError
from pregrasp.executor import Failure, concurrent_runs

RECALL = ""
"""The mode of a task that checks the held-out grasp as it is (what a perfect generator scores)."""

JOBS_PER_WORKER = 4
"""Jobs per concurrent worker: enough for an even finish and a moving progress bar, few enough that
sending the generators and the warm-start library to each job stays cheap."""


@dataclass
class CheckSettings:
    """What every job shares: the generators by mode (after :func:`train.completion.generators_for`),
    the warm-start library, the check, the dataset manifest and params its cells are rebuilt from."""

    models: dict
    library: object
    check: object  # train.completion.CompletionCheck
    ds_manifest: dict
    params: dict
    samples: int
    restarts: int
    seed: int
    manifests_root: object = None


@dataclass
class CheckJob:
    """Tasks (row, mode) of a few cells; ``mode`` RECALL checks the grasp itself. Per row: its cell
    key, its cloud (N, 3) and fingertips (5, 3), object frame."""

    tasks: list
    cell_key: dict
    cloud: dict
    tips: dict
    settings: CheckSettings


def run_check_job(job: CheckJob) -> list[tuple]:
    """Per task (row, mode, value, reasons, seconds): value the feasible fraction of the
    completions (or, for RECALL, whether the grasp passes), reasons the first failed criterion of
    each infeasible completion counted."""
    import torch

    from datagen.grasp_check import check_grasps
    from train.completion import checked_completions, dataset_cell

    torch.set_num_threads(1)  # the executor spreads the cores; one thread gives the same bits everywhere
    s, cells, out = job.settings, {}, []
    for row, mode in job.tasks:
        key = job.cell_key[row]
        if key not in cells:
            cells[key] = dataset_cell(s.ds_manifest, key, s.params, s.manifests_root)
        t0 = time.perf_counter()
        tips = job.tips[row]
        if mode == RECALL:
            c = s.check
            ok = check_grasps(cells[key], tips[None], restarts=s.restarts, candidates=c.candidates, exposed=c.exposed,
                              projection=c.projection, seed=s.seed + row, library=s.library).feasible[0]
            out.append((row, mode, bool(ok), Counter(), time.perf_counter() - t0))
        else:
            f, why = checked_completions(s.models[mode], cells[key], job.cloud[row], tips[None, 0], tips[None, 1],
                                         s.samples, s.seed + row, s.library, s.restarts, s.check)
            out.append((row, mode, float(f.mean()), Counter(str(r) for r in why[~f]), time.perf_counter() - t0))
    return out


def run_checks(tasks: set, cell_key: np.ndarray, clouds: np.ndarray, cloud_idx: np.ndarray, tips: np.ndarray,
               settings: CheckSettings, executor, executor_cfg: dict | None, progress: bool = True) -> dict:
    """{(row, mode): (value, reasons, seconds)} for ``tasks`` (row, mode), grouped by cell into jobs
    for ``executor``; a failed job is one StageError naming its first cell."""
    by_cell: dict = defaultdict(list)
    for row, mode in sorted(tasks):
        by_cell[str(cell_key[row])].append((row, mode))
    keys = sorted(by_cell)
    workers = concurrent_runs(executor, executor_cfg) or 1
    n_jobs = max(1, min(len(keys), workers * JOBS_PER_WORKER))
    jobs = []
    for part in np.array_split(np.arange(len(keys)), n_jobs):
        mine = [t for k in part for t in by_cell[keys[k]]]
        rows = sorted({r for r, _ in mine})
        jobs.append(CheckJob(mine, {r: str(cell_key[r]) for r in rows}, {r: clouds[cloud_idx[r]] for r in rows},
                             {r: tips[r] for r in rows}, settings))
    results = executor.map(run_check_job, jobs, desc="completion checks", progress=progress)
    out = {}
    for job, res in zip(jobs, results):
        if isinstance(res, Failure):
            raise StageError(f"completion check of cell {job.cell_key[job.tasks[0][0]]} failed: {res.error}")
        out.update({(row, mode): (v, why, dt) for row, mode, v, why, dt in res})
    return out
