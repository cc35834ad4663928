"""Contact paths on the graph, ranked by paper Eq. 2: s_p = s_c(v_1) + sum_{i >= 2} s_n(v_i).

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
    for _ in range(n_nodes - 1):
        nxt: list[list] = [[] for _ in range(V)]
        for u in range(V):
            if not best[u]:
                continue
            for v in g.adjacency[u]:
                for s, p in best[u]:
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


def all_paths(g: ContactGraph, n_nodes: int) -> list[tuple[float, tuple[int, ...]]]:
    """Every path (for small graphs and tests), sorted high to low."""
    out = [(float(g.s_c[v]), (int(v),)) for v in np.flatnonzero(g.in_vc)]
    for _ in range(n_nodes - 1):
        out = [(s + float(g.s_n[v]), p + (int(v),)) for s, p in out for v in g.adjacency[p[-1]]]
    out.sort(key=lambda t: (-t[0], t[1]))
    return out
