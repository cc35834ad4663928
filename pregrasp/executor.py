"""Fan work out: one small interface; serial, local-process and Ray backends.

Stages hand an executor a picklable function and a list of work items; results come back in
item order, whatever order they finish in, so outputs do not depend on the backend or the
number of workers. A failed item does not stop the others: its exception is returned in its
slot (``Failure``) for the stage to report.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import importlib.util
import multiprocessing as mp
import sys
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from tqdm import tqdm

from pregrasp.errors import ManifestError


@dataclass(frozen=True)
class Failure:
    """The outcome of an item whose function raised."""

    item: Any
    error: str  # one line
    traceback: str


class Executor(Protocol):
    def map(self, fn: Callable, items: Sequence, desc: str = "", progress: bool = True) -> list:
        """``[fn(item) or its Failure for item in items]``, in item order; a bar named ``desc``."""


def call_item(fn: Callable, item):
    """``fn(item)``, or the Failure it raised (the per-item wrapper every backend runs)."""
    try:
        return fn(item)
    except Exception as exc:  # reported per item, never swallowed
        from pregrasp.errors import PregraspError

        msg = exc.one_line() if isinstance(exc, PregraspError) else f"{type(exc).__name__}: {exc}"
        return Failure(item=item, error=msg, traceback=traceback.format_exc())


@contextlib.contextmanager
def torch_threads_kept():
    """Restore torch's intra-op thread count on exit. Work items made for pool workers set it to 1
    (the pool spreads the cores); run serially they would leave it so for the rest of the process,
    and a model trained afterwards in it would differ in its last digits from one trained before
    (measured: a seeded CVAE rerun after a serial label stage, 66.010361 against 66.010353 mm)."""
    torch = sys.modules.get("torch")
    if torch is None and importlib.util.find_spec("torch") is not None:
        import torch
    before = torch.get_num_threads() if torch is not None else None
    try:
        yield
    finally:
        if before is not None:
            torch.set_num_threads(before)


class SerialExecutor:
    """Everything in this process, in order (debugging, tests, one-core machines)."""

    def map(self, fn: Callable, items: Sequence, desc: str = "", progress: bool = True) -> list:
        with torch_threads_kept():
            return [call_item(fn, it) for it in tqdm(items, desc=desc, disable=not progress or not desc,
                                                     leave=False)]


class LocalProcessExecutor:
    """A pool of worker processes on this machine (``spawn``, so no state leaks from the parent)."""

    def __init__(self, workers: int = 2):
        self.workers = max(1, int(workers))

    def map(self, fn: Callable, items: Sequence, desc: str = "", progress: bool = True) -> list:
        items = list(items)
        if self.workers == 1 or len(items) <= 1:
            return SerialExecutor().map(fn, items, desc, progress)
        results: list = [None] * len(items)
        ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx) as pool:
            futs = {pool.submit(call_item, fn, it): i for i, it in enumerate(items)}
            for fut in tqdm(cf.as_completed(futs), total=len(futs), desc=desc, disable=not progress or not desc,
                            leave=False):
                results[futs[fut]] = fut.result()
        return results


def _ray(cfg: dict) -> Executor:
    from pregrasp.ray_executor import make_ray_executor  # ray is an optional extra

    return make_ray_executor(cfg)


BACKENDS = {"serial": lambda cfg: SerialExecutor(),
            "local": lambda cfg: LocalProcessExecutor(cfg.get("workers", 2)),
            "ray": _ray}


def make_executor(cfg: dict | None = None) -> Executor:
    """An executor from ``params.yaml: executor``: ``backend`` (serial | local | ray), ``workers``
    (processes of the local pool, CPUs of a local Ray instance), ``ray_address`` (see
    :mod:`pregrasp.ray_executor`)."""
    cfg = dict(cfg or {})
    backend = cfg.get("backend", "local")
    if backend not in BACKENDS:
        raise ManifestError(f"unknown executor backend '{backend}'; valid: {', '.join(sorted(BACKENDS))}",
                            field="executor.backend")
    return BACKENDS[backend](cfg)


def concurrent_runs(executor, cfg: dict | None, items: int | None = None) -> int | None:
    """How many items ``executor`` (made from ``cfg``) runs at once: 1 for serial, the local
    pool's workers, a Ray instance's CPUs, and no more than ``items`` when given; None where it
    cannot tell."""
    for attr in ("workers", "num_cpus"):
        if isinstance(getattr(executor, attr, None), int):
            n = getattr(executor, attr)
            break
    else:
        backend = (cfg or {}).get("backend", "local")
        n = 1 if backend == "serial" else (cfg or {}).get("workers")
    return n if n is None or items is None else max(1, min(int(n), int(items)))


def failures(results: Iterable) -> list[Failure]:
    return [r for r in results if isinstance(r, Failure)]
