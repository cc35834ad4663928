"""How much of a scene the grasp generator can close a grasp on: the closure prior over the
contact graph's queries, and which of its tests rejects the completions.

``pregrasp plan-prior --scenario NAME ...`` answers, before any planning, the question a failing
scene raises first: do the generators complete hand-sized, closable grasps on this object at
all? For every ordered pair of graph triangles it takes the graph's queries (5 placements x
thumb only, index only, both; :func:`plan.contact_graph.node_queries`), draws ``samples``
completions per query and applies the prior's three tests to each: fingertip spacing, the
dataset's finger reach, and any-three wrench closure (:func:`plan.closure_prior.closure_checks`),
context-free and in context at the scene's start pose. It also measures how far the completed
fingers sit from the index fingertip against how far they sit in the dataset: a generator that
stretches its grasps to the size of an object it never saw shows up there first.

Most graph queries cannot be completed by any hand (thumb and index 30 cm apart on a keyboard),
so the map's averages are small even for a good generator. The ``pinch`` probe asks the plainest
question instead: thumb and index across the object's thinnest dimension, 1-4 cm from an edge
(:func:`edge_pinches`), completed context-free. Measured on the keyboard, book and food container:
the generators trained on YCB objects alone pass 0-3 % of those pinches (middle, ring and little
finger 13, 20 and 27 cm from the index on the keyboard); with one large slab among the training
objects, 29-56 % (3, 5 and 8 cm on the keyboard, as in the dataset).

Measured with those YCB-only generators over the graph queries of the four large scene objects
(book, keyboard, cardboard, food container): the reach test passes 1-7 % of the two-finger
completions, whose little finger sits a median 15-23 cm from the index against 7 cm in the
dataset (README, Status).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plan.contact_graph import node_queries
from plan.planner import scene_prior
from train.cvae import MODES

CHECKS = ("spacing", "reach", "wrench")
PINCHES = 40
"""Edge pinches per scene (:func:`edge_pinches`)."""


@dataclass
class PriorMap:
    """The prior of one scene (see the module docstring); rates are fractions of completions."""

    scenario: str
    queries: int
    by_mode: dict = field(default_factory=dict)
    """mode -> {"free": prior, "context": prior, "pass": {check: rate in context}}."""
    spread_m: dict = field(default_factory=dict)
    """{"completions": [middle, ring, little] median distance from the index, metres, of the
    two-finger completions; "dataset": the same over the dataset's grasps}."""
    pinch: dict = field(default_factory=dict)
    """The edge-pinch probe (module docstring): {check: pass rate, "all": prior, "pinches": n}."""
    triangle_prior: np.ndarray | None = None
    """(F,) per graph triangle: the best in-context prior of a query with the thumb (or, index
    only, the index) on it."""

    def summary(self) -> dict:
        return {"scenario": self.scenario, "queries": self.queries, "by_mode": self.by_mode,
                "spread_m": self.spread_m, "pinch": self.pinch,
                "prior_free": _mean(m["free"] for m in self.by_mode.values()),
                "prior_context": _mean(m["context"] for m in self.by_mode.values())}


def _mean(xs) -> float:
    xs = list(xs)
    return round(float(np.mean(xs)), 4) if xs else 0.0


def edge_pinches(bounds: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 6) two-finger conditions (object frame) for an object with axis-aligned ``bounds``
    (2, 3): thumb and index on the two faces of the thinnest dimension, 1-4 cm in from the
    maximum face of the next axis, anywhere (3 cm from the ends) along the third."""
    lo, hi = np.asarray(bounds, float)
    ext = hi - lo
    thin = int(np.argmin(ext))
    a, b = [k for k in range(3) if k != thin]
    p = np.repeat(((lo + hi) / 2)[None], n, 0)
    p[:, a] = hi[a] - rng.uniform(0.01, min(0.04, ext[a] / 2), n)
    p[:, b] = rng.uniform(lo[b] + min(0.03, ext[b] / 4), hi[b] - min(0.03, ext[b] / 4), n)
    thumb, index = p.copy(), p.copy()
    thumb[:, thin], index[:, thin] = lo[thin], hi[thin]
    return np.concatenate([thumb, index], 1)


def prior_map(scene, cvae: dict, cloud_points: int, reach: np.ndarray, dataset_contacts: np.ndarray, params: dict,
              seed: int = 0, max_queries: int = 2000) -> PriorMap:
    """The :class:`PriorMap` of ``scene`` for generators ``cvae`` (mode -> LitCvae), the dataset's
    ``reach`` (5, 5) metres and its contacts (n, 5, 3); at most ``max_queries`` queries per mode,
    drawn at random with ``seed``. The prior is built as the planner builds it
    (:func:`plan.planner.scene_prior`), enabled whatever ``plan.closure_prior.enabled`` says."""
    prior = scene_prior(scene, cvae, cloud_points, reach, params, seed, force=True)
    tri = scene.triangles
    rng = np.random.default_rng(seed)
    q = node_queries(tri, rng)  # (F, F, 15, 6): placements of thumb only, index only, both
    F, _, per, _ = q.shape
    placements = per // len(MODES)
    out = PriorMap(scenario=scene.manifest.id, queries=0, triangle_prior=np.zeros(F))
    for m, mode in enumerate(MODES):
        block = q[:, :, m * placements:(m + 1) * placements].reshape(-1, 6)
        owner = np.repeat(np.arange(F), F * placements) if mode != "index" else \
            np.tile(np.repeat(np.arange(F), placements), F)
        if mode != "both":  # a one-finger query repeats across the other triangle: keep one copy
            block, first = np.unique(block, axis=0, return_index=True)
            owner = owner[first]
        sel = np.sort(rng.choice(len(block), min(int(max_queries), len(block)), replace=False))
        conds, owner = block[sel], owner[sel]
        free = prior.checks(conds).all(-1).mean(1)  # raw fractions, whatever plan.closure_prior.laplace says
        checks = prior.checks(conds, scene.object_pose)  # (Q, S, 3)
        ctx = checks.all(-1).mean(1)
        out.by_mode[mode] = {"free": round(float(free.mean()), 4), "context": round(float(ctx.mean()), 4),
                             "pass": {c: round(float(checks[..., i].mean()), 4) for i, c in enumerate(CHECKS)}}
        np.maximum.at(out.triangle_prior, owner, ctx)
        out.queries += len(conds)
        if mode == "both":
            tips = prior.completions(conds)[0]  # (Q, S, 5, 3)
            d = np.linalg.norm(tips[:, :, 2:] - tips[:, :, 1:2], axis=-1)
            out.spread_m["completions"] = np.round(np.median(d.reshape(-1, 3), 0), 4).tolist()
    ch = prior.checks(edge_pinches(scene.obj.mesh.bounds, PINCHES, rng))  # context-free, (P, S, 3)
    out.pinch = {"pinches": PINCHES, **{c: round(float(ch[..., i].mean()), 4) for i, c in enumerate(CHECKS)},
                 "all": round(float(ch.all(-1).mean()), 4)}
    c = np.asarray(dataset_contacts, float)
    out.spread_m["dataset"] = np.round(np.median(np.linalg.norm(c[:, 2:] - c[:, 1:2], axis=-1), 0), 4).tolist()
    return out


def render_prior_map(pm: PriorMap, scene, path: Path) -> Path:
    """A picture of ``pm.triangle_prior`` on the scene's graph mesh in the world frame, the
    scene's boxes drawn as outlines; written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from plan.scene_figure import cube_limits, draw_boxes, save_with_colourbar

    T = scene.object_pose
    tri = scene.triangles @ T[:3, :3].T + T[:3, 3]
    fig = plt.figure(figsize=(6.4, 5.2))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("viridis")
    ax.add_collection3d(Poly3DCollection(tri, facecolors=cmap(np.clip(pm.triangle_prior, 0, 1)),
                                         edgecolors="k", linewidths=0.2))
    draw_boxes(ax, scene.boxes)
    cube_limits(ax, tri.reshape(-1, 3), 0.25)
    s = pm.summary()
    ax.set_title(f"{pm.scenario}: closure prior in context {s['prior_context']:.3f} (free {s['prior_free']:.3f})\n"
                 "triangle colour: best query with a finger on it (0 dark, 1 yellow)", fontsize=9)
    return save_with_colourbar(fig, ax, cmap, "prior", path)


__all__ = ["CHECKS", "PINCHES", "PriorMap", "edge_pinches", "prior_map", "render_prior_map"]
