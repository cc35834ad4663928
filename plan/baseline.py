"""The direct-grasp baseline: no pregrasp. The contact graph is built and scored exactly as the
planner does (paper Algorithm 1), its top-ranked first contact state (the node of V_c with the
highest in-context score s_c) gives the thumb and index placements, mode ``both``, at the object's
initial pose, and the planner's grasp completion and in-scene check
(:func:`plan.planner.complete_in_scene`) run there without any MPPI or motion. r_suc = feasible /
``plan.completions``; success when r_suc > 0; N_path = 1.

Placements: the object surface point nearest each triangle's centroid (object frame, metres), the
same surface samples the planner's rollouts project their contacts onto.
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plan.planner import (
    Models,
    PathOutcome,
    PlanResult,
    complete_in_scene,
    completion_fields,
    graph_tip_radius,
    scene_graph,
    scene_score,
)
from plan.run_output import metrics_of
from pregrasp.io.atomic_write import write_bytes, write_json


@dataclass(frozen=True)
class StaticContacts:
    """What :func:`complete_in_scene` reads of a rollout: both fingertips on the object at rest."""

    final_pose: np.ndarray  # (4, 4) object -> world
    final_contacts: np.ndarray  # (2, 3) object frame: thumb, index
    final_active: np.ndarray  # (2,) bool


def top_node(graph) -> int:
    """Index (into ``graph.nodes``) of the highest-s_c node allowed as a first contact state."""
    vc = np.flatnonzero(graph.in_vc)
    return int(vc[np.argmax(graph.s_c[vc])])


def baseline_scene(scene, models: Models, params: dict, seed: int) -> PlanResult:
    """The baseline on ``scene``, as a one-path :class:`PlanResult` (no controls, no rollout)."""
    pc = params["plan"]
    t0 = time.perf_counter()
    tri, g = scene_graph(scene, scene_score(scene, models, params, seed), float(pc["top_percent"]), seed,
                         graph_tip_radius(pc))
    k = top_node(g)
    pair = g.nodes[k]
    centroids = tri[pair].mean(1)  # (2, 3)
    pts = scene.obj.points
    contacts = pts[np.argmin(np.linalg.norm(pts[None] - centroids[:, None], axis=-1), axis=1)]
    t_graph = time.perf_counter() - t0
    state = StaticContacts(final_pose=scene.object_pose.copy(), final_contacts=contacts,
                           final_active=np.array([True, True]))
    fields = completion_fields(models, *complete_in_scene(scene, models, state, int(pc["completions"]), seed,
                                                          params, int(pc["check_restarts"])))
    t_complete = time.perf_counter() - t0 - t_graph
    r_suc, q = fields["r_suc"], fields["hand_q"]
    out = PathOutcome(path=(k,), nodes=pair[None].copy(), path_score=float(g.s_c[k]), cost=0.0, rollout=state,
                      wall_s=time.perf_counter() - t0, **fields)
    result = PlanResult(scenario=scene.manifest.id, seed=seed, success=r_suc > 0, r_suc=r_suc, n_path=1,
                        outcomes=[out],
                        graph_stats={"triangles": len(tri), "nodes_all": len(tri) ** 2, "nodes_kept": len(g.nodes),
                                     "nodes_vc": int(g.in_vc.sum()), "edges": g.n_edges, "paths_ranked": 1},
                        certification={"certified": None, "note": "no motion: nothing to certify"})
    if q is not None and pc.get("lift", True):
        from plan.grasp_lift import LiftConfig, lift_test
        from pregrasp.hand.hand_model import load_hand

        result.lift = lift_test(load_hand(), scene.obj, scene.object_pose, scene.boxes, q,
                                float(scene.manifest.friction_mu), LiftConfig.from_dict(pc.get("lift_test")))
    result.wall_time_s = time.perf_counter() - t0
    result.timings_s = {"graph": round(t_graph, 3), "mppi": 0.0, "completion": round(t_complete, 3)}
    return result


def write_baseline_run(out: Path, result: PlanResult, params: dict) -> dict:
    """``out/metrics.json`` (the plan run keys, :func:`plan.run_output.metrics_of`) and
    ``out/trajectory.npz`` with one step: ``object_pose`` (1, 4, 4), ``tips`` (1, 2, 3) the contact points, world,
    ``active`` (1, 2), ``stage`` (1,), ``path_nodes`` (1, 2), ``final_contacts`` (2, 3) object
    frame, ``completions`` (P, 5, 3), ``feasible`` (P,), ``hand_q`` (nq,) (NaN if none)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = metrics_of(result, params)
    o = result.outcomes[0]
    T = o.rollout.final_pose
    tips_w = o.rollout.final_contacts @ T[:3, :3].T + T[:3, 3]
    arrays = {"object_pose": T[None], "tips": tips_w[None], "active": np.ones((1, 2), bool),
              "stage": np.zeros(1, int), "stage_boundaries": np.zeros(1, int), "path_nodes": o.nodes,
              "final_contacts": o.rollout.final_contacts,
              "completions": o.completions if o.completions is not None else np.zeros((0, 5, 3)),
              "feasible": o.feasible, "hand_q": o.hand_q if o.hand_q is not None else np.full(28, np.nan)}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    write_bytes(out / "trajectory.npz", buf.getvalue())
    write_json(out / "metrics.json", m)
    return m
