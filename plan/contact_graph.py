"""The contact-state graph (paper Algorithm 1).

Nodes are ordered pairs of triangles (thumb triangle T1, index triangle T2) of the object's
30-50-triangle graph mesh, T1 = T2 allowed. Each node is scored by the score function at 5
fingertip placements (uniform in each triangle) for each of the three contact modes (thumb only,
index only, both), 15 queries whose mean is the node's score: in context (s_c: the scene's
environment distance, occluded points removed; a query whose fingertip could not be put at its
placement without entering an obstacle scores 0) and without it (s_n). A node is kept when either
score is in the top ``top_percent`` of all nodes; the nodes kept for s_c form V_c, the allowed
first contact states. Edges join kept nodes that share T1 or T2 (one finger keeps its triangle
while the other may move), and every node has a self-loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.geometry.environment_distance import box_arrays, box_distance
from train.cvae import INVALID_TOKEN

PLACEMENTS = 5


def sample_in_triangles(tri: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` uniform samples in each of F triangles (F, 3, 3): points (F, n, 3), barycentric (F, n, 3)."""
    u = rng.random((len(tri), n, 2))
    flip = u.sum(-1) > 1
    u[flip] = 1 - u[flip]
    bary = np.concatenate([1 - u.sum(-1, keepdims=True), u], -1)
    return np.einsum("fnk,fkd->fnd", bary, tri), bary


@dataclass
class ContactGraph:
    triangles: np.ndarray  # (F, 3, 3) object frame
    nodes: np.ndarray  # (V, 2) kept nodes: (thumb triangle, index triangle)
    s_c: np.ndarray  # (V,) in-context score
    s_n: np.ndarray  # (V,) context-free score
    in_vc: np.ndarray  # (V,) bool: allowed as the first contact state
    adjacency: list[np.ndarray]  # per node, its neighbours (indices into nodes; includes itself)
    all_s_c: np.ndarray  # (F, F) every node's in-context score (before pruning)
    all_s_n: np.ndarray  # (F, F)
    vc_threshold: float = 0.0  # the s_c a node needs to be in V_c (the top ``top_percent`` of all nodes)
    s_c_mode: np.ndarray | None = None
    """(V, 3) in-context score of each kept node per contact mode (thumb only, index only, both;
    the mean of that mode's 5 queries), for :func:`plan.paths.first_term`; None: not computed."""
    rank_first_stage: bool = True
    """With ``s_c_mode``: True, a path ranks by its first stage's term (``plan.first_stage_modes``);
    False, that term only decides whether the path may start and it ranks by s_c(v_1), the
    paper's Eq. 2 (``plan.first_stage_gate``)."""

    @property
    def n_edges(self) -> int:
        """Undirected edges, self-loops included."""
        return int(sum(len(a) for a in self.adjacency) + len(self.nodes)) // 2


def triangle_normals(tri: np.ndarray) -> np.ndarray:
    """(F, 3) unit normals of triangles (F, 3, 3), by their winding."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def node_queries(tri: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Conditions (F, F, 15, 6) of every ordered triangle pair: 5 placements x (thumb only,
    index only, both), absent fingers as the invalid token."""
    return queries_at(sample_in_triangles(tri, PLACEMENTS, rng)[0])


def queries_at(pts: np.ndarray) -> np.ndarray:
    """:func:`node_queries` for given placements ``pts`` (F, 5, 3) per triangle."""
    F = len(pts)
    thumb = np.broadcast_to(pts[:, None], (F, F, PLACEMENTS, 3))
    index = np.broadcast_to(pts[None, :], (F, F, PLACEMENTS, 3))
    tok = np.full((F, F, PLACEMENTS, 3), INVALID_TOKEN)
    modes = [np.concatenate([thumb, tok], -1), np.concatenate([tok, index], -1), np.concatenate([thumb, index], -1)]
    return np.concatenate(modes, axis=2)


def connect(nodes: np.ndarray) -> list[np.ndarray]:
    """Neighbours of each node: the nodes sharing its thumb or its index triangle (itself included)."""
    return [np.flatnonzero((nodes[:, 0] == a) | (nodes[:, 1] == b)) for a, b in nodes]


def build_graph(tri: np.ndarray, s_c_all: np.ndarray, s_n_all: np.ndarray, top_percent: float,
                s_c_mode_all: np.ndarray | None = None, rank_first_stage: bool = True) -> ContactGraph:
    """Prune the node scores (F, F) each and connect what is kept (see the module docstring);
    ``s_c_mode_all`` (F, F, 3): the in-context scores per contact mode, kept for the kept nodes;
    ``rank_first_stage``: see :class:`ContactGraph`."""
    q = 100.0 - float(top_percent)
    vc_threshold = float(np.percentile(s_c_all, q))
    keep_c = s_c_all >= vc_threshold
    keep_n = s_n_all >= np.percentile(s_n_all, q)
    keep = keep_c | keep_n
    ii, jj = np.nonzero(keep)
    nodes = np.stack([ii, jj], 1)
    return ContactGraph(triangles=tri, nodes=nodes, s_c=s_c_all[ii, jj], s_n=s_n_all[ii, jj], in_vc=keep_c[ii, jj],
                        adjacency=connect(nodes), all_s_c=s_c_all, all_s_n=s_n_all,
                        s_c_mode=None if s_c_mode_all is None else s_c_mode_all[ii, jj], vc_threshold=vc_threshold,
                        rank_first_stage=rank_first_stage)


def placements_clear(tri: np.ndarray, pts: np.ndarray, pose: np.ndarray, boxes, radius_m: float,
                     tolerance_m: float) -> np.ndarray:
    """(F, n) bool: a fingertip sphere put on each placement ``pts`` (F, n, 3) object frame, off
    along its triangle's normal by ``radius_m``, stays within ``tolerance_m`` of every box at
    ``pose`` (the rollout's rule, :data:`plan.rollout.BLOCKED_OVERLAP_M`)."""
    c = (pts + radius_m * triangle_normals(tri)[:, None]).reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]
    return (radius_m - box_distance(c, *box_arrays(boxes)) <= tolerance_m).reshape(pts.shape[:2])


def query_clear(clear: np.ndarray) -> np.ndarray:
    """(F, F, 15) bool per node query of :func:`node_queries`: every given finger's placement clear,
    from ``clear`` (F, 5) per triangle placement."""
    F = len(clear)
    thumb = np.broadcast_to(clear[:, None], (F, F, PLACEMENTS))
    index = np.broadcast_to(clear[None, :], (F, F, PLACEMENTS))
    return np.concatenate([thumb, index, thumb & index], axis=2)


def score_nodes(score_fn, tri: np.ndarray, cloud_c: np.ndarray, cloud_n: np.ndarray, seed: int,
                pose: np.ndarray | None = None, clear_of=None, by_mode: bool = False) -> tuple:
    """(s_c, s_n), each (F, F): mean score of each node's 15 queries with and without context
    (``by_mode``: and (F, F, 3) the in-context mean of each mode's 5 queries, thumb, index, both);
    ``pose`` (4, 4) the object's pose in the context (for the prior's exposed surface);
    ``clear_of`` maps the placements (F, 5, 3) to (F, 5) bool (:func:`placements_clear`): in
    context, a query with a finger on a blocked placement scores 0."""
    F = len(tri)
    pts = sample_in_triangles(tri, PLACEMENTS, np.random.default_rng(seed))[0]
    q = queries_at(pts).reshape(-1, 6)
    feat = score_fn.features(np.stack([cloud_c, cloud_n]))
    raw_c = score_fn.scores(feat[0], q, with_prior=False)
    raw_n = score_fn.scores(feat[1], q, with_prior=False)
    w_c, w_n = np.zeros(len(q)), np.zeros(len(q))  # the prior is needed only where a score is not 0
    live_c, live_n = raw_c > 0, raw_n > 0
    w_c[live_c] = score_fn.prior_of(q[live_c], pose)
    w_n[live_n] = score_fn.prior_of(q[live_n])
    if clear_of is not None:
        raw_c = raw_c * query_clear(clear_of(pts)).reshape(-1)
    scored_c = raw_c * w_c
    s_c = scored_c.reshape(F, F, -1).mean(-1)
    s_n = (raw_n * w_n).reshape(F, F, -1).mean(-1)
    if by_mode:
        return s_c, s_n, scored_c.reshape(F, F, 3, PLACEMENTS).mean(-1)
    return s_c, s_n
