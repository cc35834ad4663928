"""MPPI's rollouts in several identical fingertip worlds, in this process or beside it.

PhysX's step depends on what a world simulated before (``pack``/``unpack`` restore poses and
velocities, not whatever else PhysX keeps; what that is was not traced): the same controls, run
in a world that ran other rollouts first, can end some millimetres elsewhere (measured on the
food container: 5 of 30 random rollouts, up to 6 mm). Moving the bodies out of each other's
reach and stepping once, or taking them out of the scene and back, before each rollout does not
remove it (tried: 4 and 15 of 30 then differ). So a rollout's result is defined by the world it
runs in and that world's history: rollout ``i`` of every batch runs in world ``i mod worlds``.
A world's history is then the same whichever process holds it (tested: a world gives the same
results alone in a process and after other worlds were built and run beside it), and the
planner's result depends on ``worlds`` (a planning setting) but not on ``processes`` (how many
cores simulate them).

With ``processes`` > 1, worlds ``j`` with ``j mod processes`` = p > 0 live in worker process p,
and a batch's rollouts run there while this process runs its own. Between the batches the
workers would sit idle while this process scores the rollouts, so :meth:`RolloutWorlds.split_rows`
deals them a share of whatever the planner computes row by row: the contact graph's closure
tests, MPPI's clouds, clear masks and encodings (the score network is handed over once, at the
start, with ``keep``). The sampling, the generator's completions and the rest of MPPI stay in this
process. On Linux a worker is forked: it inherits the loaded modules and is ready in about
0.4 s; spawned, it imported the planner's modules (torch among them) anew, 5 s and 6 s of CPU
taken from the contact graph that this process builds meanwhile (measured). A worker runs torch
on one thread, as a forked data-loader worker does, and starts no thread of its own.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import traceback
from dataclasses import dataclass

import numpy as np

from pregrasp.errors import ManifestError, StageError


def rollout_processes(setting, worlds: int, concurrent_plans: int = 1) -> int:
    """How many processes simulate one plan's ``worlds`` rollout worlds (``plan.rollout_processes``):
    an int >= 1 as given (at most ``worlds``), or ``"auto"``: this machine's CPUs shared among the
    ``concurrent_plans`` plans that run at once, at least 1 and at most ``worlds``. The plan does
    not depend on it."""
    if setting == "auto":
        n = (os.cpu_count() or 1) // max(1, int(concurrent_plans))
    elif isinstance(setting, int) and not isinstance(setting, bool) and setting >= 1:
        n = setting
    else:
        raise ManifestError(f"must be a whole number >= 1 or 'auto', got {setting!r}", field="plan.rollout_processes")
    return max(1, min(int(n), max(1, int(worlds))))


def with_rollout_processes(params: dict, concurrent_plans: int | None) -> dict:
    """``params`` with ``plan.rollout_processes`` resolved (:func:`rollout_processes`) for a stage
    that runs ``concurrent_plans`` plans at once (None: unknown, taken as one per CPU); a copy,
    the input is left as it is."""
    pc = dict(params["plan"])
    pc["rollout_processes"] = rollout_processes(pc.get("rollout_processes", 1), int(pc.get("rollout_worlds", 1)),
                                                concurrent_plans or os.cpu_count() or 1)
    return {**params, "plan": pc}


def runs_with_rollout_processes(runs: list, executor, executor_cfg: dict | None) -> list:
    """``runs`` (dataclasses with a ``params`` field) with ``plan.rollout_processes`` resolved for
    ``executor`` running them (:func:`with_rollout_processes`, the plans at once counted by
    :func:`pregrasp.executor.concurrent_runs`)."""
    from dataclasses import replace

    from pregrasp.executor import concurrent_runs

    at_once = concurrent_runs(executor, executor_cfg, len(runs))
    return [replace(r, params=with_rollout_processes(r.params, at_once)) for r in runs]


@dataclass(frozen=True)
class Kept:
    """In the ``shared`` arguments of :meth:`RolloutWorlds.split_rows`: the object kept under
    ``name`` (``RolloutWorlds(..., keep=)``), in every process its own copy, so that a large
    object (a network) is not sent with every call."""

    name: str


def _resolve(shared: tuple, kept: dict) -> tuple:
    missing = [a.name for a in shared if isinstance(a, Kept) and a.name not in kept]
    if missing:
        raise ValueError(f"no object kept as {missing[0]!r} (RolloutWorlds(..., keep=) names {sorted(kept)})")
    return tuple(kept[a.name] if isinstance(a, Kept) else a for a in shared)


@dataclass(frozen=True)
class _Path:
    triangles: np.ndarray
    pairs: np.ndarray
    steps_per_stage: int
    settle_steps: int
    knot_frame: str = "world"


def _simulators(worlds: dict, path: _Path) -> dict:
    from plan.rollout import PathSimulator

    return {j: PathSimulator(w, path.triangles, path.pairs, path.steps_per_stage, path.settle_steps, path.knot_frame)
            for j, w in worlds.items()}


def _run_batch(sims: dict, n_worlds: int, batch: list) -> list:
    """[(i, Rollout or None)] for the (i, controls) of ``batch`` (None: the simulation exploded)."""
    from plan.rollout import run_or_none

    return [(i, run_or_none(sims[i % n_worlds], c)) for i, c in batch]


def _serve(conn, parent_end, scene, tip_cfg, world_ids: list[int], n_worlds: int, kept: dict) -> None:
    """A worker process: builds its worlds, then answers ``("path", _Path)``, ``("run", batch)``,
    ``("call", fn, args)`` and ``("close",)`` until told to close or the parent goes away (its end
    of the pipe, which a forked worker inherits, is closed here so that the parent's exit reads as
    end of file)."""
    from plan.fingertip_world import FingertipWorld

    parent_end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle; it closes the workers
    if "torch" in sys.modules:  # one thread, as a forked data-loader worker runs it (its pool was the parent's)
        sys.modules["torch"].set_num_threads(1)
    try:
        worlds = {j: FingertipWorld(scene, tip_cfg) for j in world_ids}
        sims: dict = {}
        conn.send(("ready", None))
        while True:
            msg = conn.recv()
            if msg[0] == "close":
                return
            if msg[0] == "path":
                sims = _simulators(worlds, msg[1])
                continue
            if msg[0] == "call":
                conn.send(("done", msg[1](*msg[2], *_resolve(msg[3], kept))))
                continue
            conn.send(("done", _run_batch(sims, n_worlds, msg[1])))
    except EOFError:  # the parent is gone
        return
    except Exception:
        conn.send(("error", traceback.format_exc()))


class RolloutWorlds:
    """``worlds`` fingertip worlds of ``scene`` over ``processes`` processes (this one included).

    Use as a context manager (the workers are closed on exit). :meth:`set_path` before
    :meth:`run`; :meth:`run` returns the rollouts in the order of the controls given. ``keep``:
    objects :meth:`split_rows` may name (:class:`Kept`), handed to the workers once, at their start."""

    def __init__(self, scene, tip_cfg, worlds: int = 1, processes: int = 1, keep: dict | None = None):
        from plan.fingertip_world import FingertipWorld

        self.n_worlds = max(1, int(worlds))
        self.n_proc = min(max(1, int(processes)), self.n_worlds)
        self._conns, self._procs = [], []
        self.kept = dict(keep or {})
        ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        for p in range(1, self.n_proc):  # started first: they build their worlds while this one works
            ids = [j for j in range(self.n_worlds) if j % self.n_proc == p]
            a, b = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(b, a, scene, tip_cfg, ids, self.n_worlds, self.kept),
                               daemon=True)
            proc.start()
            b.close()
            self._conns.append(a)
            self._procs.append(proc)
        self.worlds = {j: FingertipWorld(scene, tip_cfg) for j in range(self.n_worlds) if j % self.n_proc == 0}
        self._sims: dict = {}
        self._ready = False

    def _recv(self, conn):
        try:
            kind, payload = conn.recv()
        except EOFError as exc:
            raise StageError("a rollout worker process died") from exc
        if kind == "error":
            raise StageError(f"a rollout worker failed:\n{payload}")
        return payload

    def _await_ready(self) -> None:
        """Wait for the workers' first answer, that their worlds are built."""
        if not self._ready:
            for c in self._conns:
                self._recv(c)
            self._ready = True

    def set_path(self, triangles: np.ndarray, pairs: np.ndarray, steps_per_stage: int, settle_steps: int = 0,
                 knot_frame: str = "world"):
        """Simulate along this path from now on (see :class:`~plan.rollout.PathSimulator`); returns
        the first world's simulator (for everything MPPI asks besides the rollouts: the path's
        triangles and normals)."""
        self._await_ready()
        path = _Path(np.asarray(triangles), np.asarray(pairs), int(steps_per_stage), int(settle_steps), knot_frame)
        for c in self._conns:
            c.send(("path", path))
        self._sims = _simulators(self.worlds, path)
        return self._sims[0]

    def run(self, controls: list) -> list:
        """The Rollout of each controls (None where its simulation exploded), rollout ``i`` in
        world ``i mod worlds``."""
        by_proc = [[] for _ in range(self.n_proc)]
        for i, c in enumerate(controls):
            by_proc[(i % self.n_worlds) % self.n_proc].append((i, c))
        mine, theirs = self._exchange([("run", b) for b in by_proc[1:]],
                                      lambda: _run_batch(self._sims, self.n_worlds, by_proc[0]))
        out: list = [None] * len(controls)
        for part in (mine, *theirs):
            for i, r in part:
                out[i] = r
        return out

    def _exchange(self, messages: list, here):
        """Send ``messages[p - 1]`` to worker p, compute ``here()`` meanwhile, and return (its
        result, the workers' answers in order). The answers are read whatever ``here`` raised,
        so that the pipes stay in step for the next call."""
        for conn, msg in zip(self._conns, messages):
            conn.send(msg)
        try:
            mine = here()
        finally:
            theirs = [self._recv(conn) for conn in self._conns]
        return mine, theirs

    def split_rows(self, fn, rows: tuple, shared: tuple = (), min_rows: int = 0) -> np.ndarray:
        """``fn(*rows, *shared)`` with the arrays of ``rows`` (equal length along axis 0) dealt out
        among the processes, row ``r`` to process ``r mod processes``; this process computes its
        share while the workers compute theirs, and the shares' results (arrays along axis 0) are
        put back in row order. The same as one call wherever ``fn`` treats each row on its own (the
        caller's promise), and one call when there are fewer than ``min_rows`` rows or one process.
        Dealt rather than cut into blocks: a caller's rows come grouped (by condition, pose, contact
        mask), and dealing gives each process a like share whatever the grouping (measured on a
        contact graph's closure tests: the two shares took 1.87 s and 1.94 s).

        ``fn`` must be a module-level function (it is sent by reference); the shares travel
        pickled through a pipe, ``shared`` too, but for its :class:`Kept` names. A worker runs torch
        on one thread."""
        n = len(rows[0]) if rows else 0
        P = self.n_proc
        if P == 1 or n < max(int(min_rows), 2):
            return fn(*rows, *_resolve(tuple(shared), self.kept))
        self._await_ready()
        share = [slice(p, None, P) for p in range(P)]
        mine, theirs = self._exchange(
            [("call", fn, tuple(np.ascontiguousarray(r[share[p]]) for r in rows), tuple(shared)) for p in range(1, P)],
            lambda: fn(*(r[share[0]] for r in rows), *_resolve(tuple(shared), self.kept)))
        out = np.empty((n, *mine.shape[1:]), mine.dtype)
        out[share[0]] = mine
        for p, part in enumerate(theirs, start=1):
            out[share[p]] = part
        return out

    def close(self) -> None:
        for c in self._conns:
            try:
                c.send(("close",))
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=10)
            if p.is_alive():
                p.kill()
        self._conns, self._procs = [], []

    def __enter__(self) -> "RolloutWorlds":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["Kept", "RolloutWorlds", "runs_with_rollout_processes", "rollout_processes", "with_rollout_processes"]
