"""The closure prior: the part of a score label the planner can compute exactly and cheaply.

A score label (paper 4.3) is the fraction of P generator completions of a (thumb, index)
condition that pass the whole check: fingertip spacing, wrench closure of some three fingers,
then IK and collisions in the context. The first two need no IK and cost microseconds per
completion, so the planner need not learn them. ``w(p1, p2)`` is the fraction of ``samples``
completions (object frame, projected onto the object's surface samples) that pass spacing and
any-three wrench closure; with ``plan.closure_prior.enabled`` the planner ranks conditions by
``f_theta * w`` instead of ``f_theta`` alone (graph nodes and the MPPI objective).

Why (measured on the sanity scene, a cracker box free on a table, paper-profile models): the 12
best-scored graph nodes scored 0.50-0.99 and every one of their 20 completions failed wrench
closure, while the box's own dataset grasps (label 1.0) scored lower. A learned score trained on a
few thousand labels is confidently wrong off its data, and the planner maximises it, so it finds
exactly those places; ``w`` removes the ones that fail on geometry alone. IK and collisions are
still judged by ``f_theta`` only.

In context (``exposed``, given the object's pose and the scene's boxes) the completions are
projected onto the surface samples clear of obstacles, as the check projects them with
``train.completion_check.exposed`` (the check itself projects onto the mesh's closest point,
:mod:`datagen.surface_projection`; the prior keeps the nearest sample: it projects tens of
thousands of fingertips per call, where the mesh query costs about 0.2 ms a point). Without
the exposed projection the prior passes grasps that need the face a box stands on: measured
on the food-container scene, final states whose prior was 0.6-0.8 had
every one of their completions fail wrench closure once the check moved those fingers off the
occluded face.

With ``reach`` a completion also fails when two of its contacting fingertips are farther apart
than any certified grasp of the dataset spreads those two fingers (plus ``plan.reach_margin``):
measured on the same scene with exposure, the next final states (prior 0.4-0.6) had completions
whose thumb sat 17-24 cm from the other fingers, against at most 11-15 cm in the dataset, and
every one failed IK.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy.spatial import cKDTree

from datagen.cell import crowded
from datagen.surface_projection import pressable
from plan.force_closure_filter import not_in_force_closure
from pregrasp.config_dict import config_from_dict
from pregrasp.feasibility.wrench_batched import wrench_closure_batched
from train.completion import complete, contact_mask
from train.cvae import INVALID_TOKEN, MODES


@dataclass(frozen=True)
class ClosurePriorConfig:
    """``params.yaml: plan.closure_prior``."""

    enabled: bool = False
    samples: int = 4
    """Generator completions per condition (the label uses P = 20; fewer keep it cheap)."""
    exposed: bool = True
    """In context, project onto the surface clear of obstacles only (see the module docstring)."""
    reach: bool = True
    """Fail completions that spread two fingers wider than the dataset does (:func:`finger_reach`)."""
    laplace: bool = True
    """Rank by the rule-of-succession estimate (k + 1) / (samples + 2) of the closure fraction,
    k of ``samples`` completions passing, instead of k / samples (see :meth:`ClosurePrior.__call__`)."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "ClosurePriorConfig":
        return config_from_dict(cls, d, "plan.closure_prior")


def finger_reach(contacts: np.ndarray, margin: float) -> np.ndarray:
    """(5, 5) metres: per finger pair, the widest spacing among certified grasps ``contacts``
    (n, 5, 3), widened by the fraction ``margin``."""
    c = np.asarray(contacts, float)
    widest = np.zeros((5, 5))
    for i in range(0, len(c), 4096):  # bounded memory on large datasets
        part = c[i:i + 4096]
        widest = np.maximum(widest, np.linalg.norm(part[:, :, None] - part[:, None], axis=-1).max(0))
    return widest * (1.0 + float(margin))


_TREES_KEPT = 64
"""Trees over clear samples a :class:`ClosurePrior` keeps (see :func:`nearest_sample`)."""


def nearest_sample(tree: cKDTree, pts: np.ndarray, query: np.ndarray, clear: np.ndarray | None = None,
                   trees: dict | None = None) -> np.ndarray:
    """(Q,) index of the nearest surface sample (``tree`` over ``pts`` (M, 3)) to each point of
    ``query`` (Q, 3); with ``clear`` (M,) bool the nearest clear one (all samples when none is
    clear, as the check does), from a tree over the clear samples alone.

    ``trees``: a dict the trees over clear samples are kept in, keyed by the mask. An MPPI
    iteration asks about some 20 points at each of a few hundred poses, and a tree built anew
    for each pose took 2 ms of a call (the 16 nearest of all samples first, the tree only for
    points with none clear among them, still built one for nearly every pose: completions inside
    the table); one path's MPPI run on the food container gave 19 distinct masks in 588 calls."""
    if clear is None or clear.all() or not clear.any():
        return tree.query(query)[1]
    key = np.packbits(clear).tobytes()
    hit = None if trees is None else trees.get(key)
    if hit is None:
        sub = np.flatnonzero(clear)
        hit = (sub, cKDTree(pts[sub]))
        if trees is not None:
            if len(trees) >= _TREES_KEPT:
                trees.pop(next(iter(trees)))  # the oldest
            trees[key] = hit
    sub, t = hit
    return sub[t.query(query)[1]]


def _projected(tips: np.ndarray, active: np.ndarray, pts: np.ndarray, nrm: np.ndarray, tree: cKDTree,
               reach: np.ndarray | None, clear: np.ndarray | None, trees: dict | None = None):
    """(contacts (C, 5, 3), normals (C, 5, 3), spacing ok (C,), reach ok (C,)) for completions
    ``tips`` (B, S, 5, 3) flattened to C = B S, projected as :func:`closure_rate` does
    (``trees``: see :func:`nearest_sample`)."""
    flat = tips.reshape(-1, 5, 3)
    idx = nearest_sample(tree, pts, flat.reshape(-1, 3), clear, trees=trees).reshape(-1, 5)
    c, n = pts[idx], nrm[idx]
    a = np.flatnonzero(active)
    ca = c[:, a]
    ok_space = ~crowded(ca, n[:, a])  # the check's spacing rule (a pinch across a thin part passes)
    ok_reach = np.ones(len(flat), bool)
    if reach is not None:
        gap = np.linalg.norm(ca[:, :, None] - ca[:, None], axis=-1)
        ok_reach = (gap <= np.asarray(reach)[np.ix_(a, a)] + np.eye(len(a)) * 1e9).reshape(len(flat), -1).all(1)
    return c, n, ok_space, ok_reach


def _any_three_closure(c: np.ndarray, n: np.ndarray, todo: np.ndarray, active: np.ndarray, wcfg) -> np.ndarray:
    """(C,) bool: some three of the ``active`` fingers of contacts ``c``/normals ``n`` (C, 5, 3) are in
    wrench closure, tested only on the rows where ``todo`` (C,) holds (False elsewhere). Each row
    on its own (tested: the same verdicts in chunks), so :func:`_verdicts` may cut the rows among
    processes."""
    ok = np.zeros(len(c), bool)
    trios = list(combinations(np.flatnonzero(active).tolist(), 3))
    rows0 = np.flatnonzero(todo)
    excluded = np.zeros((len(c), len(trios)), bool)
    excluded[rows0] = not_in_force_closure(n[rows0], wcfg.mu, trios)  # the LP would reject these too
    for j, trio in enumerate(trios):
        rows = np.flatnonzero(todo & ~ok & ~excluded[:, j])
        if len(rows):
            t = list(trio)
            ok[rows[wrench_closure_batched(c[rows][:, t], n[rows][:, t], wcfg).feasible]] = True
    return ok


def closure_rate(tips: np.ndarray, active: np.ndarray, pts: np.ndarray, nrm: np.ndarray, tree: cKDTree,
                 wcfg, reach: np.ndarray | None = None, clear: np.ndarray | None = None) -> np.ndarray:
    """(B,) fraction of completions ``tips`` (B, S, 5, 3) object frame, ``active`` (5,) contacting
    fingers, that pass spacing, ``reach`` ((5, 5) metres, :func:`finger_reach`; None: no limit)
    and any-three wrench closure once projected onto the surface samples ``pts``/``nrm`` (M, 3)
    (``tree`` over ``pts``), onto the ``clear`` (M,) ones only when given."""
    return _verdicts(tips.shape[1], active, wcfg, False, *_projected(tips, active, pts, nrm, tree, reach, clear))


def closure_checks(tips: np.ndarray, active: np.ndarray, pts: np.ndarray, nrm: np.ndarray, tree: cKDTree,
                   wcfg, reach: np.ndarray | None = None, clear: np.ndarray | None = None) -> np.ndarray:
    """(B, S, 3) bool: each completion's spacing, reach and wrench-closure test on its own (the
    wrench test also on completions that fail the other two), with :func:`closure_rate`'s
    arguments; a completion passes the prior when all three hold. For diagnosis: which test
    rejects a generator's completions (:mod:`plan.prior_map`)."""
    return _verdicts(tips.shape[1], active, wcfg, True, *_projected(tips, active, pts, nrm, tree, reach, clear))


def local_split(fn, rows: tuple, shared: tuple = (), min_rows: int = 0) -> np.ndarray:
    """``fn(*rows, *shared)`` in this process: the default ``split`` of :class:`ClosurePrior` (the
    planner's is :meth:`plan.rollout_worlds.RolloutWorlds.split_rows`, with the same signature)."""
    return fn(*rows, *shared)


SPLIT_MIN_ROWS = 256
"""Fewer completions than this are tested in one process (an MPPI iteration asks about some 800;
measured on 400 of a contact graph's: 51 ms in one process, 40 ms dealt out over two)."""
SPLIT_MIN_POSES = 8
"""Fewer poses than this get their clear masks in one process."""


def clear_masks(poses: np.ndarray, pts: np.ndarray, nrm: np.ndarray, boxes, rule: str) -> np.ndarray:
    """(P, M) bool: the surface samples ``pts``/``nrm`` (M, 3) object frame a pad may press with the
    object at each pose (P, 4, 4) among ``boxes`` (:func:`~datagen.surface_projection.pressable`
    under ``rule``)."""
    out = np.empty((len(poses), len(pts)), bool)
    for i, T in enumerate(poses):
        out[i] = pressable(pts @ T[:3, :3].T + T[:3, 3], nrm @ T[:3, :3].T, boxes, rule)
    return out


def _verdicts(S: int, active: np.ndarray, wcfg, checks: bool, c: np.ndarray, n: np.ndarray, ok_space: np.ndarray,
              ok_reach: np.ndarray, split=local_split) -> np.ndarray:
    """:func:`closure_rate` (B,) or, with ``checks``, :func:`closure_checks` (B, S, 3) of B S
    projected completions (:func:`_projected`'s output, S per condition); the closure tests cut
    among processes by ``split`` (see :func:`local_split`)."""
    todo = np.ones(len(c), bool) if checks else ok_space & ok_reach
    ok_wrench = split(_any_three_closure, (c, n, todo), (active, wcfg), min_rows=SPLIT_MIN_ROWS)
    if checks:
        return np.stack([ok_space, ok_reach, ok_wrench], -1).reshape(-1, S, 3)
    return ok_wrench.reshape(-1, S).mean(1)


class ClosurePrior:
    """``w`` for conditions (B, 6) (object frame; the invalid token marks an absent finger) of one
    object: its surface samples, the generators (mode -> LitCvae) and their object cloud; with
    ``boxes`` (the scene's, world frame) a call may give the object's pose per condition."""

    def __init__(self, cvae: dict, cloud: np.ndarray, points: np.ndarray, normals: np.ndarray, wcfg,
                 samples: int = 4, seed: int = 0, boxes=(), contact_rule: str = "distance",
                 reach: np.ndarray | None = None, laplace: bool = False, split=local_split):
        self.split = split
        """How the closure tests of a call are computed (:func:`local_split`: here)."""
        self.cvae, self.cloud, self.wcfg = cvae, np.asarray(cloud, np.float32), wcfg
        self.laplace = bool(laplace)
        self.pts, self.nrm = np.asarray(points, float), np.asarray(normals, float)
        self.tree = cKDTree(self.pts)
        self._clear_trees: dict = {}  # see nearest_sample
        self.samples, self.seed = int(samples), int(seed)
        self.boxes, self.contact_rule = list(boxes), contact_rule
        self.reach = reach

    def __call__(self, conds: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        """(B,) for conditions (B, 6) and the object's pose (4, 4) object -> world, one for all or
        one per condition (B, 4, 4); ``poses`` None (or no boxes): context-free.

        With ``laplace`` the fraction of passing completions k / S becomes (k + 1) / (S + 2): four
        samples that all fail do not prove that no completion passes, and a prior of exactly 0
        erases the learned score it multiplies. Measured on the bookshelf and keyboard scenes
        (paper-profile models): at the start pose every node's prior was 0, so every graph node
        scored 0, the top-10 % pruning kept all 2,304 nodes, the path ranking was a tie decided by
        node order (all 10 paths tried ended at the same node), and the MPPI objective was flat.
        The estimate keeps f_theta's ranking where no sample passes, and a state whose samples
        all pass still outranks it five to one."""
        rate = self._apply(conds, poses, checks=False)
        return (rate * self.samples + 1.0) / (self.samples + 2.0) if self.laplace else rate

    def checks(self, conds: np.ndarray, poses: np.ndarray | None = None) -> np.ndarray:
        """(B, samples, 3) bool: :func:`closure_checks` of each condition's completions, with the
        arguments of :meth:`__call__`; rows with no finger given are all False."""
        return self._apply(conds, poses, checks=True).astype(bool)

    def _apply(self, conds: np.ndarray, poses: np.ndarray | None, checks: bool) -> np.ndarray:
        """:func:`closure_rate` (B,) or, with ``checks``, :func:`closure_checks` (B, samples, 3)
        of conditions (B, 6); zeros where no finger is given.

        Only the projection depends on the pose (which samples are clear); the spacing, reach
        and closure tests do not. So the completions are projected per distinct pose, and the
        closure test then runs once per contact mask over all poses together: an MPPI
        iteration asks for a few hundred conditions at as many distinct poses, and one batched
        closure call per pose spent most of the planner's time in per-call overhead (measured
        on the food-container scene under the profiler: 99 of 208 s of a run, 22,046 closure calls)."""
        conds = np.asarray(conds, float).reshape(-1, 6)
        # a graph's one-finger queries repeat across the other triangle: each distinct one once
        uniq, inv = np.unique(conds, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        tips, groups = self.completions(uniq)
        out = np.zeros((len(conds), *((self.samples, 3) if checks else ())))
        if poses is None or not self.boxes:  # context-free: one group of rows, the whole surface
            pose_of, clears = np.zeros(len(conds), int), [None]
        else:
            poses = np.broadcast_to(np.asarray(poses, float), (len(conds), 4, 4))
            upose, pose_of = np.unique(poses.reshape(len(conds), 16), axis=0, return_inverse=True)
            pose_of = pose_of.reshape(-1)
            clears = list(self.split(clear_masks, (upose.reshape(-1, 4, 4),),
                                     (self.pts, self.nrm, self.boxes, self.contact_rule), min_rows=SPLIT_MIN_POSES))
        for active, members in groups.items():
            act = np.array(active)
            of_mask = np.isin(inv, members)
            parts = []  # per pose: (rows, contacts, normals, spacing ok, reach ok)
            for k, clear in enumerate(clears):
                rows = np.flatnonzero(of_mask & (pose_of == k))
                if len(rows):
                    parts.append((rows, *_projected(tips[inv[rows]], act, self.pts, self.nrm, self.tree,
                                                    self.reach, clear, self._clear_trees)))
            if not parts:
                continue
            rows, *projected = (np.concatenate(x) for x in zip(*parts))
            out[rows] = _verdicts(self.samples, act, self.wcfg, checks, *projected, split=self.split)
        return out

    def completions(self, conds: np.ndarray) -> tuple[np.ndarray, dict]:
        """(completions (U, S, 5, 3), {contact mask as a tuple: rows with it}) for distinct
        conditions (U, 6); rows with no finger given keep zeros and are in no group."""
        c = conds.reshape(-1, 2, 3)
        present = np.all(np.abs(c) < INVALID_TOKEN / 2, axis=-1)
        mode = np.where(present.all(1), MODES.index("both"),
                        np.where(present[:, 0], MODES.index("thumb"), MODES.index("index")))
        tips = np.zeros((len(c), self.samples, 5, 3))
        groups: dict = {}
        for m, name in enumerate(MODES):
            rows = np.flatnonzero((mode == m) & present.any(1))
            if len(rows) == 0:
                continue
            tips[rows] = complete(self.cvae[name], self.cloud, c[rows, 0].astype(np.float32),
                                  c[rows, 1].astype(np.float32), self.samples, self.seed)
            key = tuple(contact_mask(self.cvae[name]).tolist())
            groups[key] = np.concatenate([groups.get(key, np.zeros(0, int)), rows])
        return tips, groups


__all__ = ["ClosurePrior", "ClosurePriorConfig", "closure_checks", "closure_rate", "finger_reach",
           "nearest_sample"]
