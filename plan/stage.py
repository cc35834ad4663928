"""The ``plan`` DVC stage: every scenario x seed of ``params['plan']``, fanned out with the
executor, into ``OUT/<scenario>/seed<S>/`` plus ``OUT/summary.json``. A run whose metrics carry
the current plan hash is kept (resume after an interruption loses no finished run)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from plan.rollout_worlds import runs_with_rollout_processes
from pregrasp.errors import StageError
from pregrasp.executor import Failure, make_executor
from pregrasp.io.atomic_write import write_json
from pregrasp.io.content_hash import params_hash, source_hash

_MODELS: dict = {}


@dataclass(frozen=True)
class _Run:
    scenario: str
    seed: int
    params: dict
    phash: str
    out: str
    models: str
    dataset: str


NOT_IN_HASH = ("scenarios", "seeds", "rollout_processes")
"""Plan settings a run's result does not depend on: which runs there are, and how many processes
simulate the rollout worlds (:mod:`plan.rollout_worlds`)."""


PLAN_SOURCES = ("pregrasp/**/*.py", "datagen/*.py", "train/*.py", "plan/*.py")
"""The code a plan run's result may depend on: the planner and everything below it in the import
order. Broad on purpose: a planner edit that changes a run must not let ``eval run`` resume the
run the code before made (it did: a run of an option's first version was kept under its second);
an edit elsewhere in these packages re-runs plans that would have come out the same, which costs
time, not trust. Docstrings, comments and layout are not part of it (:func:`source_hash`)."""


@lru_cache(maxsize=1)
def plan_code_version(root: str = str(Path(__file__).resolve().parents[1])) -> str:
    """Hash of :data:`PLAN_SOURCES` under ``root`` (the repository), once per process (about 1 s)."""
    return source_hash(root, PLAN_SOURCES)


def plan_hash(params: dict, models_dir: Path) -> str:
    """Hash of the plan settings (less :data:`NOT_IN_HASH`), of the models' own recorded hashes
    and of the planner's code (:func:`plan_code_version`)."""
    ups = {}
    for sub in ("cvae", "score"):
        p = Path(models_dir) / sub / "metrics.json"
        ups[sub] = json.loads(p.read_text())["params_hash"] if p.is_file() else None
    plan = {k: v for k, v in params["plan"].items() if k not in NOT_IN_HASH}
    return params_hash({"plan": plan, "models": ups, "datagen_ik": params["datagen"].get("ik"),
                        "completion_check": params.get("train", {}).get("completion_check"),
                        "code": plan_code_version()})


def _models(params: dict, models_dir: Path, dataset_dir: Path):
    """The models of this worker process, loaded once per (models, dataset, and every setting
    :func:`plan.cli.load_models` reads: the score variant, the reach gate, the planner's completion
    check, the train section). Torch runs one thread on every call, not only on loading: a serial
    executor restores the count after each map, and a cached model must not run with another."""
    import torch

    from plan.cli import load_models

    pc = params["plan"]  # the settings as given (their defaults live with load_models): a key only tells them apart
    reads = {k: pc.get(k) for k in ("score_variant", "reach_gate", "reach_margin", "completion_check")}
    reads["train"] = params["train"]
    key = (str(models_dir), str(dataset_dir), json.dumps(reads, sort_keys=True, default=str))
    torch.set_num_threads(1)
    if key not in _MODELS:
        _MODELS.clear()
        _MODELS[key] = load_models(params, Path(models_dir), Path(dataset_dir))
    return _MODELS[key]


def run_one(scenario: str, seed: int, params: dict, models_dir: Path, dataset_dir: Path, out_dir: Path,
            extra: dict | None = None) -> dict:
    """Plan one scenario x seed into ``out_dir`` (``metrics.json``, ``trajectory.npz``) and return the
    metrics, ``extra`` merged in. Reads from ``params['plan']`` besides the planner's settings:
    ``object_scale`` (optional per-axis factors, multiplied with the scenario's scale) and
    ``baseline`` (true: the direct-grasp baseline of :mod:`plan.baseline` instead of the planner)."""
    from plan.planner import plan_scene
    from plan.run_output import write_run
    from plan.scene import load_scene

    pc = params["plan"]
    models = _models(params, models_dir, dataset_dir)
    scene = load_scene(scenario, params, scale=pc.get("object_scale"))
    out = Path(out_dir)
    if pc.get("baseline", False):
        from plan.baseline import baseline_scene, write_baseline_run

        m = write_baseline_run(out, baseline_scene(scene, models, params, seed), params)
    else:
        m = write_run(out, plan_scene(scene, models, params, seed), params)
    if extra:
        m.update(extra)
        write_json(out / "metrics.json", m)
    return m


def _one(run: _Run) -> dict:
    return run_one(run.scenario, run.seed, run.params, Path(run.models), Path(run.dataset),
                   Path(run.out) / run.scenario / f"seed{run.seed}", {"plan_hash": run.phash})


def run_plan_stage(params: dict, out: Path, models_dir: Path, dataset_dir: Path) -> dict:
    pc = params["plan"]
    phash = plan_hash(params, models_dir)
    out = Path(out)
    runs, done = [], {}
    for scn in pc["scenarios"]:
        for seed in pc["seeds"]:
            mp = out / scn / f"seed{seed}" / "metrics.json"
            if mp.is_file():
                try:
                    m = json.loads(mp.read_text())
                    if m.get("plan_hash") == phash:
                        done[(scn, seed)] = m
                        continue
                except (OSError, json.JSONDecodeError):
                    pass
            runs.append(_Run(scn, int(seed), params, phash, str(out), str(models_dir), str(dataset_dir)))
    executor = make_executor(params.get("executor"))
    runs = runs_with_rollout_processes(runs, executor, params.get("executor"))
    results = executor.map(_one, runs, desc="plan runs")
    failed = {}
    for r, m in zip(runs, results):
        if isinstance(m, Failure):
            failed[f"{r.scenario}/seed{r.seed}"] = m.error
        else:
            done[(r.scenario, r.seed)] = m
    rows = [done[(s, k)] for s in pc["scenarios"] for k in pc["seeds"] if (s, k) in done]
    summary = {"plan_hash": phash, "runs": [{k: m[k] for k in ("scenario", "seed", "success", "r_suc", "n_path",
                                                                 "wall_time_s")} | {
        "certified": m["certification"].get("certified")} for m in rows], "failed": failed}
    write_json(out / "summary.json", summary)
    if failed:
        raise StageError(f"{len(failed)} plan runs failed: " + "; ".join(f"{k}: {e}" for k, e in failed.items()))
    return summary
