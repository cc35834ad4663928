"""MPPI rollouts of one scene spread over worker processes, each with a fingertip world of its own.

An MPPI iteration's rollouts are independent (each starts from the world's saved initial state),
and physics is half of a planning run on the paper scenes (measured on the food-container scene:
5.1 of 11.1 s per path on one core, the score function's encoder most of the rest). PhysX steps
one small scene on one thread, so a second core only helps with a second world. ``workers`` - 1
processes are started once per plan; the calling process simulates its own share meanwhile.

The split is fixed (rollout ``i`` of an iteration goes to world ``i mod workers``), so a rerun
with the same number of workers gives the same rollouts. A different number of workers can
change them in their last digits: PhysX keeps caches (contact warm starts) that a saved state
does not hold, so a rollout depends slightly on what its world simulated before; which is why
the planner re-simulates its chosen rollouts in fresh worlds (:func:`plan.planner.best_verified`).
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np

WORKER_START_TIMEOUT_S = 120.0


def _simulator(world, triangles, pairs, steps: int, settle: int):
    from plan.rollout import PathSimulator

    return PathSimulator(world, triangles, pairs, steps, settle)


def run_rollouts(sim, controls: list) -> list:
    """Rollouts of ``controls`` in ``sim`` (a :class:`~plan.rollout.PathSimulator`), None where the
    simulation blew up (:class:`~pregrasp.errors.SimulationError`)."""
    from pregrasp.errors import SimulationError

    out = []
    for c in controls:
        try:
            out.append(sim.run(c))
        except SimulationError:
            out.append(None)
    return out


def _worker(conn, scene, tip_cfg, triangles, steps: int, settle: int) -> None:
    from plan.fingertip_world import FingertipWorld

    world = FingertipWorld(scene, tip_cfg)
    sim = None
    conn.send("ready")
    while True:
        msg = conn.recv()
        if msg[0] == "path":
            sim = _simulator(world, triangles, np.asarray(msg[1]), steps, settle)
        elif msg[0] == "run":
            conn.send(run_rollouts(sim, msg[1]))
        else:
            return


class RolloutPool:
    """``workers`` worlds of ``scene`` (the caller's and ``workers`` - 1 processes'); use as a
    context manager so the processes end with the plan."""

    def __init__(self, scene, tip_cfg, triangles: np.ndarray, steps: int, settle: int, workers: int):
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        for _ in range(max(int(workers), 1) - 1):
            a, b = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(b, scene, tip_cfg, triangles, int(steps), int(settle)), daemon=True)
            p.start()
            self.conns.append(a)
            self.procs.append(p)
        for c in self.conns:
            if not c.poll(WORKER_START_TIMEOUT_S) or c.recv() != "ready":
                self.close()
                raise RuntimeError("a rollout worker did not start")

    @property
    def workers(self) -> int:
        return len(self.conns) + 1

    def set_path(self, pairs: np.ndarray) -> None:
        """The contact path (N, 2) triangle pairs the next rollouts follow, in every worker."""
        for c in self.conns:
            c.send(("path", np.asarray(pairs)))

    def run(self, sim, controls: list) -> list:
        """Rollouts of ``controls`` in order: share 0 in ``sim`` (the caller's simulator of the
        current path), share k in worker k."""
        W = self.workers
        for k, c in enumerate(self.conns, start=1):
            c.send(("run", controls[k::W]))
        out: list = [None] * len(controls)
        out[0::W] = run_rollouts(sim, controls[0::W])
        for k, c in enumerate(self.conns, start=1):
            out[k::W] = c.recv()
        return out

    def close(self) -> None:
        for c in self.conns:
            try:
                c.send(("stop",))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
        self.conns, self.procs = [], []

    def __enter__(self) -> "RolloutPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
