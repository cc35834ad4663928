"""The Ray backend of the executor: the same ``map`` contract as the local pool, on a Ray cluster.

``map(fn, items)`` sends one Ray task per item, each running ``fn(item)`` through the same
per-item wrapper as the local backends, so results come back in item order and a raising item
returns a :class:`~pregrasp.executor.Failure` with the same fields. Ray itself is imported only
when an executor is made (the ``ray`` extra); without it, a one-line MissingExtraError.

Where the work runs (``address``):

- ``None`` or ``"local"``: a Ray instance already running in this process is used as it is;
  otherwise a private local instance with ``num_cpus`` CPUs is started for the call and shut
  down when it returns.
- ``"auto"`` or ``"host:port"``: join the cluster started with ``ray start`` (on this machine, or
  as a node of it); ``"ray://host:port"``: join a remote cluster through the Ray Client. The
  cluster decides the CPUs; ``num_cpus`` is not used. A cluster that cannot be reached is a
  one-line StageError (after Ray's own connection timeout).

Workers import the project by name, so every node needs the same pregrasp installed, and the
stages' input and output folders must be the same paths on every node (a shared filesystem).
Workers start in the driver's working directory on this machine.
"""

from __future__ import annotations

import logging
import traceback
from collections.abc import Callable, Sequence

from tqdm import tqdm

from pregrasp.errors import MissingExtraError, StageError
from pregrasp.executor import Failure, call_item


def _import_ray():
    try:
        import ray
    except ImportError:
        raise MissingExtraError("ray", "ray") from None
    return ray


def _task_failure(ray, item, exc: BaseException) -> Failure:
    """A Failure for an item whose task died in Ray (worker crash, lost node, unpicklable item)."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, KeyboardInterrupt):  # Ctrl-C in a worker stops the stage, as locally
        raise KeyboardInterrupt
    first = (str(exc).strip().splitlines() or [""])[0]
    return Failure(item=item, error=f"{type(exc).__name__}: {first}",
                   traceback=getattr(exc, "traceback_str", None) or traceback.format_exc())


class RayExecutor:
    """One Ray task per item (``num_cpus=1`` each); see the module docstring for ``address``."""

    def __init__(self, address: str | None = None, num_cpus: int = 2):
        self.address = None if address in (None, "", "local") else str(address)
        self.num_cpus = max(1, int(num_cpus))
        self._ray = _import_ray()

    def _connect(self) -> bool:
        """Make sure this process is connected to Ray; True when this call connected it (and so
        shuts the connection down after: a started local instance stops, a joined cluster stays)."""
        ray = self._ray
        if ray.is_initialized():
            return False
        if self.address is None:
            ray.init(address="local", num_cpus=self.num_cpus, include_dashboard=False,
                     logging_level=logging.WARNING)
        else:
            try:
                ray.init(address=self.address, logging_level=logging.WARNING)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                raise StageError(f"cannot join the Ray cluster at '{self.address}': {first}",
                                 field="executor.ray_address") from None
        return True

    def map(self, fn: Callable, items: Sequence, desc: str = "", progress: bool = True) -> list:
        items = list(items)
        if not items:
            return []
        ray = self._ray
        started = self._connect()
        try:
            task = ray.remote(num_cpus=1)(call_item)
            fn_ref = ray.put(fn)  # sent once, not once per item
            refs = [task.remote(fn_ref, it) for it in items]
            slot = {ref: i for i, ref in enumerate(refs)}
            results: list = [None] * len(items)
            pending = list(refs)
            with tqdm(total=len(refs), desc=desc, disable=not progress or not desc, leave=False) as bar:
                try:
                    while pending:
                        ready, pending = ray.wait(pending, num_returns=1)
                        for ref in ready:
                            i = slot[ref]
                            try:
                                results[i] = ray.get(ref)
                            except ray.exceptions.RayError as exc:
                                results[i] = _task_failure(ray, items[i], exc)
                            bar.update(1)
                except BaseException:
                    for ref in pending:
                        ray.cancel(ref)
                    raise
            return results
        finally:
            if started:
                ray.shutdown()


def make_ray_executor(cfg: dict) -> RayExecutor:
    """From ``params.yaml: executor``: ``ray_address`` (None: a local instance) and ``workers``
    (the CPUs of a local instance)."""
    return RayExecutor(cfg.get("ray_address"), cfg.get("workers", 2))


__all__ = ["RayExecutor", "make_ray_executor"]
