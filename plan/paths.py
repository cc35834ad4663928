"""Contact paths on the graph, ranked by paper Eq. 2: s_p = s_c(v_1) + sum_{i >= 2} s_n(v_i). Our
additions: the first stage's term (:func:`first_term`: s_c(v_1) over only the contact modes the
path's first stage may use) may decide whether the path may start (:func:`first_stage_in_vc`,
``plan.first_stage_gate``), and may also replace s_c(v_1) in the ranking
(``ContactGraph.rank_first_stage``, ``plan.first_stage_modes``).

The first node must be in V_c; consecutive nodes are neighbours (self-loops allowed). Eq. 2 is a
sum of per-node terms, so the best paths can be found exactly without listing all of them: a
k-best dynamic programme keeps, for every node and path length, the ``k`` best path prefixes
ending there; the top ``k`` full paths are then exact (ties broken by node order). This matters for
N >= 3, where the number of paths grows as |V| deg^(N-1).
"""

from __future__ import annotations

import heapq

import numpy as np

from plan.contact_graph import ContactGraph


def best_paths(g: ContactGraph, n_nodes: int, k: int, distinct_ends: bool = False
               ) -> list[tuple[float, tuple[int, ...]]]:
    """The ``k`` highest-scoring paths of ``n_nodes`` nodes: [(score, (node indices...)), ...], high to low.

    ``distinct_ends``: the best path ending at each node, the ``k`` best of those, so no two
    paths tried end in the same contact state. Measured on the bookshelf (paper-profile models):
    all 10 paths of the budget ended at one node and differed only in a first node whose index
    triangle the thumb-only first stage never touches; the budget bought one attempt ten times."""
    if n_nodes < 1:
        raise ValueError("a path has at least one node")
    V = len(g.nodes)
    # best[v]: up to k (score, path) ending at v
    best: list[list[tuple[float, tuple[int, ...]]]] = [
        [(float(g.s_c[v]), (v,))] if g.in_vc[v] else [] for v in range(V)]
    for step in range(n_nodes - 1):
        nxt: list[list] = [[] for _ in range(V)]
        for u in range(V):
            if not best[u]:
                continue
            for v in g.adjacency[u]:
                for s, p in best[u]:
                    if step == 0:  # the first stage's modes decide the first term, and whether u may start
                        t = first_term(g, u, int(v))
                        if not first_stage_in_vc(g, t):
                            continue
                        s = t if g.rank_first_stage else s
                    item = (s + float(g.s_n[v]), p + (int(v),))
                    h = nxt[v]
                    if len(h) < k:
                        heapq.heappush(h, item)
                    elif item > h[0]:
                        heapq.heapreplace(h, item)
        best = nxt
    allp = [max(h, key=lambda t: (t[0], tuple(-i for i in t[1]))) for h in best if h] if distinct_ends else \
        [it for h in best for it in h]
    allp.sort(key=lambda t: (-t[0], t[1]))
    return allp[:k]


def first_term(g: ContactGraph, u: int, v: int) -> float:
    """Eq. 2's first term for a path whose first two nodes are ``u`` then ``v``: s_c(u), over
    only the contact modes its first stage may use (our addition). By the relocation rule a
    finger that changes triangle between the two nodes is detached in the first stage, so the
    first stage runs on the finger(s) that keep theirs: a node whose index finger on the top of
    the book scores well but whose thumb lies on a face pressed against the neighbour book would
    otherwise open a path that moves the index away, leaving the first stage the blocked thumb
    alone (measured on the bookshelf: each of the ten paths tried lost a finger in both stages
    and ended with none on the book). Both fingers keep their triangles: s_c(u) itself. Without
    per-mode scores (``g.s_c_mode`` None): s_c(u)."""
    if g.s_c_mode is None:
        return float(g.s_c[u])
    keeps = g.nodes[u] == g.nodes[v]  # (thumb, index) keep their triangle
    if keeps.all():
        return float(g.s_c[u])
    if not keeps.any():  # not an edge of the graph; no first stage could serve it
        return 0.0
    return float(g.s_c_mode[u, 0 if keeps[0] else 1])


def first_stage_in_vc(g: ContactGraph, term: float) -> bool:
    """Whether a path whose first term (:func:`first_term`) is ``term`` may start: with per-mode
    scores, only if that term would put its first node in V_c (a first stage left only a finger
    whose every placement is blocked scores 0 there); without them, always (V_c was checked)."""
    return g.s_c_mode is None or term >= g.vc_threshold


def all_paths(g: ContactGraph, n_nodes: int) -> list[tuple[float, tuple[int, ...]]]:
    """Every path (for small graphs and tests), sorted high to low."""
    out = [(float(g.s_c[v]), (int(v),)) for v in np.flatnonzero(g.in_vc)]
    if n_nodes > 1:  # the first edge decides the first term, and whether the path may start
        out = [((t if g.rank_first_stage else s) + float(g.s_n[v]), p + (int(v),))
               for s, p in out for v in g.adjacency[p[0]]
               for t in [first_term(g, p[0], int(v))] if first_stage_in_vc(g, t)]
    for _ in range(n_nodes - 2):
        out = [(s + float(g.s_n[v]), p + (int(v),)) for s, p in out for v in g.adjacency[p[-1]]]
    out.sort(key=lambda t: (-t[0], t[1]))
    return out
