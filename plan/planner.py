"""The outer loop (paper Algorithm 2): contact paths tried in Eq. 2 order until one succeeds.

For each path: MPPI in the fingertip world (:mod:`plan.mppi`), the best rollout simulated again
with recording, then grasp completion: the generator of the final contact mode samples
``completions`` grasps from the final thumb and/or index contacts, and a sample is feasible when
some three of its contacting fingers are in wrench closure and the hand reaches it without
collision in the scene at the final object pose (the datagen check, :mod:`datagen.grasp_check`).
r_suc = feasible / completions on the first successful path; N_path = paths tried. With
``diversity`` the loop goes on through the budget and returns every distinct successful path.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from datagen.cell import SURFACE_SAMPLES, PreparedCell
from datagen.contexts import ContextGeometry
from plan.certification import CertificationConfig, certify
from plan.contact_graph import build_graph, placements_clear, score_nodes
from plan.fingertip_world import FingertipConfig, FingertipWorld
from plan.mppi import MppiConfig, optimize
from plan.paths import best_paths
from plan.rollout import BLOCKED_OVERLAP_M, MODE_NAMES, PathSimulator, check_knot_frame
from plan.rollout_worlds import RolloutWorlds, rollout_processes
from plan.score_function import NET
from pregrasp.errors import ManifestError, SimulationError
from pregrasp.feasibility.wrench_config import WrenchConfig
from pregrasp.geometry.point_cloud import surface_points
from train.clouds import object_cloud
from train.completion import CompletionCheck, certify_completions, complete_with_hands, contact_mask, given_fingers


@dataclass
class Models:
    """What the planner needs from training: the score function, the three generators, and the
    dataset's grasps as IK warm starts for the completion check."""

    score: object  # plan.score_function.ScoreFunction
    cvae: dict  # mode -> LitCvae
    library: object  # datagen.grasp_library.GraspLibrary
    cloud_points: int
    reach: np.ndarray | None = None
    """(5, 5) metres: the dataset's widest spacing per finger pair, widened by ``plan.reach_margin``
    (:func:`plan.closure_prior.finger_reach`); what the closure prior's reach gate allows."""


@dataclass
class PathOutcome:
    path: tuple  # the graph's node ids (empty for a given path, ``plan.path``)
    nodes: np.ndarray  # (N, 2) triangle pairs
    path_score: float | None  # Eq. 2 (None for a given path)
    cost: float
    r_suc: float
    final_mode: str | None
    controls: object = None
    rollout: object = None
    completions: np.ndarray | None = None  # (P, 5, 3)
    feasible: np.ndarray | None = None  # (P,)
    hand_q: np.ndarray | None = None  # (nq,) of the first feasible completion
    wall_s: float = 0.0
    contacts: np.ndarray | None = None  # (5,) bool: the contacting fingers of the completions
    exploded: str | None = None  # the simulation error that ended this path (then no rollout)
    rejected: str | None = None  # why the trajectory failed the physical checks (then no completion)
    failures: dict | None = None  # reason -> how many completions failed the check first there
    verified: list | None = None  # with plan.verify_rollouts > 1: per candidate rollout, its cost and selection draw
    placement: dict | None = None  # with plan.final_placement: the candidates' selection draws, the one chosen


@dataclass
class PlanResult:
    scenario: str
    seed: int
    success: bool
    r_suc: float
    n_path: int
    outcomes: list[PathOutcome] = field(default_factory=list)
    graph_stats: dict = field(default_factory=dict)
    certification: dict = field(default_factory=dict)
    lift: dict | None = None  # grasp-and-lift of the first feasible completion (plan.grasp_lift)
    motion: object = None  # plan.motion.MotionResult of the chosen path, when motion synthesis ran
    wall_time_s: float = 0.0
    timings_s: dict = field(default_factory=dict)


def chosen_outcome(outcomes: list[PathOutcome]) -> PathOutcome | None:
    """The path a run reports: the first successful one, else the last one that has a trajectory."""
    ok = [o for o in outcomes if o.rollout is not None]
    return next((o for o in ok if o.r_suc > 0), ok[-1] if ok else None)


def physical_failure(record: dict, scene, cfg: CertificationConfig) -> str | None:
    """Why a recorded trajectory fails the certification's physical checks (penetration, no
    telekinesis, at rest; the replay is checked once for the reported path), or None."""
    c = certify(record, scene.obj, None, cfg)
    why = []
    if not c["penetration_ok"]:
        deepest = max(c["max_penetration_fingertip_object_m"], c["max_penetration_object_environment_m"])
        why.append(f"penetration {1e3 * deepest:.1f} mm")
    if not c["no_telekinesis"]:
        why.append(f"energy gain {c['max_energy_gain_untouched_J']:.2g} J untouched")
    if not c["at_rest"]:
        why.append(f"final speed {c['final_object_speed_m_s']:.3f} m/s")
    return ", ".join(why) or None


def final_mode(active: np.ndarray) -> str | None:
    if active.all():
        return "both"
    if active[0]:
        return "thumb"
    if active[1]:
        return "index"
    return None


def complete_in_scene(scene, models: Models, rollout, n: int, seed: int, params: dict, restarts: int,
                      cell: PreparedCell | None = None):
    """(mode, completions (n, 5, 3), feasible (n,), hand_q of the first feasible, failures) at the
    final pose; ``failures`` counts the first test each infeasible completion failed
    (:func:`datagen.grasp_check.check_grasps`'s reasons: spacing, wrench, tip_error, ...);
    ``cell``: the final pose's :func:`scene_cell` (built from ``seed`` if None)."""
    return complete_at(scene, models, rollout.final_contacts, rollout.final_active, rollout.final_pose, n, seed,
                       params, restarts, cell)


def plan_completion_check(params: dict) -> CompletionCheck:
    """How the planner certifies its completions: ``train.completion_check``, with the keys of
    ``plan.completion_check`` (if any) in their place. The override is the planner's alone: the
    generators and the labels keep the check they were made with, and their hashes with it."""
    own = params["plan"].get("completion_check") or {}
    if not isinstance(own, dict):
        raise ManifestError(f"expected a mapping of train.completion_check keys or null, got {own!r}",
                            field="plan.completion_check")
    CompletionCheck.from_dict(own, "plan.completion_check")  # its own keys and values, named as its own
    return CompletionCheck.from_dict({**(params["train"].get("completion_check") or {}), **own})


def scene_cell(scene, pose: np.ndarray, seed: int, params: dict) -> PreparedCell:
    """The datagen check's cell for the scene's object at ``pose`` (4, 4) among the scene's boxes;
    ``seed`` draws its surface samples (``plan.contact_rule`` says which a pad may press)."""
    geom = ContextGeometry(context_id=f"scene:{scene.manifest.id}", object_pose=pose, boxes=scene.boxes)
    rule = str(params["plan"].get("contact_rule", "distance"))
    return PreparedCell(scene.obj.object_id, "free", tuple(scene.obj.scale), seed, params, None, geometry=geom,
                        contact_rule=rule)


def complete_at(scene, models: Models, contacts: np.ndarray, active: np.ndarray, pose: np.ndarray, n: int, seed: int,
                params: dict, restarts: int, cell: PreparedCell | None = None):
    """:func:`complete_in_scene` for thumb and index ``contacts`` (2, 3) object frame, ``active``
    (2,) bool, with the object at ``pose`` (4, 4) among the scene's boxes; ``cell``: that pose's
    :func:`scene_cell` when the caller checks many conditions there (built from ``seed`` if None)."""
    mode = final_mode(np.asarray(active, bool))
    if mode is None:
        return None, None, np.zeros(n, bool), None, {}
    cloud = object_cloud(scene.obj.points, models.cloud_points, 0)
    c = np.asarray(contacts)
    tips, hands = complete_with_hands(models.cvae[mode], cloud, c[None, 0], c[None, 1], n, seed)
    tips, hands = tips[0], None if hands is None else hands[0]
    act = np.broadcast_to(contact_mask(models.cvae[mode]), (n, 5))
    tips = np.where(act[..., None], tips, 0.0)
    cell = scene_cell(scene, pose, seed, params) if cell is None else cell
    res = certify_completions(cell, tips, act, np.broadcast_to(given_fingers(mode), (n, 5)), restarts, seed,
                              models.library, plan_completion_check(params), closure="any3", hands=hands)
    q = res.hand_q[int(np.argmax(res.feasible))] if res.feasible.any() else None
    failures = Counter(str(r) for r, ok in zip(res.reason, res.feasible) if not ok)
    return mode, tips, res.feasible, q, dict(sorted(failures.items()))


def hand_motion(scene, chosen: PathOutcome | None, pc: dict, tip_radius_m: float):
    """The whole hand along the chosen path (:mod:`plan.motion`), or None when motion synthesis is
    switched off (``plan.motion.enabled``) or the path ended with no finger on the object. The last
    frame's grasp is the first certified completion, else the first completion (uncertified)."""
    from plan.motion_config import MotionConfig

    cfg = MotionConfig.from_dict(pc.get("motion"))
    if not cfg.enabled or chosen is None or chosen.final_mode is None or chosen.completions is None:
        return None
    from plan.motion import motion_grasp, synthesize_motion
    from plan.rollout import stage_starts
    from pregrasp.hand.hand_model import load_hand

    rec = chosen.rollout.record
    grasp = motion_grasp(chosen.completions, chosen.feasible, chosen.hand_q, chosen.contacts)
    return synthesize_motion(load_hand(), scene.obj, scene.boxes, rec, stage_starts(rec["stage"], len(chosen.nodes)),
                             tip_radius_m=tip_radius_m, cfg=cfg, **grasp)


def graph_tip_radius(pc: dict) -> float | None:
    """The fingertip radius (m) :func:`scene_graph` checks placements with, or None when
    ``plan.graph_clear_placements`` is off."""
    return FingertipConfig.from_dict(pc.get("fingertip")).radius_m if pc.get("graph_clear_placements", False) else None


def scene_graph(scene, sf, top_percent: float, seed: int, tip_radius_m: float | None = None,
                first_stage_modes: bool = False, first_stage_gate: bool = False):
    """(triangles (F, 3, 3) object frame, :class:`~plan.contact_graph.ContactGraph`) of the scene
    at its initial pose (Algorithm 1: every node scored in context and without). With
    ``tip_radius_m``, in-context queries whose fingertip would start inside an obstacle score 0
    (the rollout would not place it there). ``first_stage_modes``: the graph keeps the per-mode
    in-context scores, so paths rank by the modes their first stage may use
    (:func:`plan.paths.first_term`, ``plan.first_stage_modes``); ``first_stage_gate``: that term
    only decides whether a path may start, and paths rank by the paper's Eq. 2
    (``plan.first_stage_gate``)."""
    tri = scene.triangles
    cloud_c = sf.cloud(scene.obj.points, scene.object_pose, scene.box_poses, scene.box_half_extents)
    cloud_n = sf.cloud(scene.obj.points, None)
    clear_of = None if tip_radius_m is None else (
        lambda pts: placements_clear(tri, pts, scene.object_pose, scene.boxes, tip_radius_m, BLOCKED_OVERLAP_M))
    s_c, s_n, s_c_mode = score_nodes(sf, tri, cloud_c, cloud_n, seed, scene.object_pose, clear_of, by_mode=True)
    per_mode = first_stage_modes or first_stage_gate
    return tri, build_graph(tri, s_c, s_n, top_percent, s_c_mode if per_mode else None, first_stage_modes)


def scene_score(scene, models: Models, params: dict, seed: int, split=None):
    """The score function the planner ranks by in ``scene``: f_theta, times the closure prior of
    the scene's object when ``plan.closure_prior.enabled`` (:mod:`plan.closure_prior`), whose
    closure tests ``split`` cuts among processes (None: all here; see
    :func:`plan.closure_prior.local_split`)."""
    prior = scene_prior(scene, models.cvae, models.cloud_points, models.reach, params, seed, split=split)
    return models.score.with_prior(prior, split)


def scene_prior(scene, cvae: dict, cloud_points: int, reach, params: dict, seed: int, force: bool = False,
                split=None):
    """The closure prior (:class:`plan.closure_prior.ClosurePrior`) of the scene's object as
    ``plan.closure_prior`` configures it, or None when it is disabled (and not ``force``d);
    ``reach`` (5, 5) metres from :func:`plan.closure_prior.finger_reach`."""
    from plan.closure_prior import ClosurePrior, ClosurePriorConfig, local_split

    cfg = ClosurePriorConfig.from_dict(params["plan"].get("closure_prior"))
    if not (cfg.enabled or force):
        return None
    dg = params.get("datagen", {})
    wcfg = WrenchConfig(mu=float(dg.get("mu", 0.5)), f_min_N=float(dg.get("f_min_N", 0.5)))
    cloud = object_cloud(scene.obj.points, cloud_points, 0)
    # the surface samples the completion check projects onto (datagen.cell.PreparedCell), not the
    # object's 4x coarser points: on the plate scene's thin dish the two put a finger on different
    # faces (measured: a final state the prior passed whose every completion failed the check)
    pts, nrm = surface_points(scene.obj.mesh, SURFACE_SAMPLES, seed)
    return ClosurePrior(cvae, cloud, pts, nrm, wcfg, cfg.samples, seed,
                        boxes=scene.boxes if cfg.exposed else (),
                        contact_rule=str(params["plan"].get("contact_rule", "distance")),
                        reach=reach if cfg.reach else None, laplace=cfg.laplace, split=split or local_split)


SELECTION_SEED_OFFSET = 7919
"""Completion seeds of the rollouts :func:`best_verified` chooses among are ``seed + this x (j +
1)`` for the j-th, apart from the report's ``seed``: the reported r_suc is a fresh draw, not the
maximum of the draws it was chosen by."""


def simulated_rollout(scene, params: dict, controls, new_sim, ccfg) -> dict:
    """PathOutcome fields for one rollout's ``controls`` before its completion: simulated again
    with recording in a fresh world (``new_sim()``: PhysX keeps caches that pack/unpack does not
    restore; measured: the same controls replayed in a world that ran other rollouts drift by up
    to 7 cm, so the stored trajectory must not depend on which rollouts came before it) and
    checked physically. ``rollout`` is absent when it exploded, ``rejected`` says why the checks
    failed it."""
    try:
        if controls is None:
            raise SimulationError("every rollout of the path exploded")
        roll = new_sim().run(controls, record=True)
    except SimulationError as exc:  # this rollout failed; the next one may not
        return {"r_suc": 0.0, "final_mode": None, "exploded": str(exc)}
    why = physical_failure(roll.record, scene, ccfg) if params["plan"].get("require_physical", False) else None
    out = {"r_suc": 0.0, "final_mode": None, "controls": controls, "rollout": roll}
    return out if why is None else {**out, "rejected": why}


def completed_rollout(scene, models: Models, params: dict, sim: dict, seed: int, sf=None) -> dict:
    """``sim`` (from :func:`simulated_rollout`) completed with ``seed`` where it passed the checks;
    where none of its completions is feasible and ``plan.final_placement`` is above 0, the
    placement one more stage allows (:mod:`plan.final_placement`, ranked by ``sf``) instead."""
    if "rollout" not in sim or "rejected" in sim:  # not a pregrasp the simulation vouches for
        return sim
    pc = params["plan"]
    roll, n, restarts = sim["rollout"], int(pc["completions"]), int(pc["check_restarts"])
    k = int(pc.get("final_placement", 0) or 0)
    T = roll.final_pose
    place = k > 0 and sf is not None
    cell = scene_cell(scene, T, seed, params) if place else None  # the placement's checks share it
    out = {**sim, **completion_fields(models, *complete_in_scene(scene, models, roll, n, seed, params, restarts,
                                                                 cell))}
    if out["feasible"].any() or not place:
        return out
    from plan.final_placement import PLACEMENT_SEED_OFFSET, placement_candidates
    from plan.pose_probe import FALLBACK_REACH_M

    reach = float(models.reach[0, 1]) if models.reach is not None else FALLBACK_REACH_M
    conds, on = placement_candidates(scene, sf, cell, T, roll.final_contacts, roll.final_active, k, reach,
                                     np.random.default_rng(seed))
    r_sel = [float(complete_at(scene, models, c, a, T, n, seed + PLACEMENT_SEED_OFFSET * (j + 1), params, restarts,
                               cell)[2].mean()) for j, (c, a) in enumerate(zip(conds, on))]
    log = {"own_failures": out["failures"], "candidates": [{"thumb": on_[0], "index": on_[1], "r_select": round(r, 6)}
                                                    for on_, r in zip(on.tolist(), r_sel)]}
    if not r_sel or max(r_sel) <= 0:
        return {**out, "placement": log}
    j = int(np.argmax(r_sel))  # the first (best-scored) of the best; the report's draw is a fresh one
    log.update(chosen=j, contacts=np.round(conds[j], 5).tolist())
    return {**out, **completion_fields(models, *complete_at(scene, models, conds[j], on[j], T, n, seed, params,
                                                            restarts, cell)), "placement": log}


def completion_fields(models: Models, mode, tips, feas, q, failures) -> dict:
    """The PathOutcome fields of one :func:`complete_at` draw."""
    return {"r_suc": float(feas.mean()), "final_mode": mode, "completions": tips, "feasible": feas, "hand_q": q,
            "failures": failures, "contacts": None if mode is None else contact_mask(models.cvae[mode])}


def best_verified(scene, models: Models, params: dict, elite: list, seed: int, new_sim, ccfg, sf=None) -> dict:
    """PathOutcome fields (less the path's identity and wall time) of the rollout a path reports.

    One candidate (``plan.verify_rollouts`` 1, the paper): MPPI's best, completed with ``seed``.
    Several (our addition): each of MPPI's cheapest rollouts ``elite`` ((cost, controls), cheapest
    first) is simulated, checked and completed with a seed of its own; the one with the most
    feasible completions (the cheapest among equals) is completed again with ``seed``, and that
    draw is what the path reports. The learned score is right in the large and wrong at the
    centimetre that decides a grasp (README: the ladder), so the completion check itself picks
    among the rollouts the score ranks near the top. A rollout is simulated once: in a fresh
    world the same controls give the same trajectory, so the report's draw completes the
    selection's own simulation."""
    if len(elite) <= 1:
        cost, controls = elite[0] if elite else (np.inf, None)
        return {"cost": cost, **completed_rollout(scene, models, params,
                                                  simulated_rollout(scene, params, controls, new_sim, ccfg), seed, sf)}
    sims = [simulated_rollout(scene, params, c, new_sim, ccfg) for _, c in elite]
    tried = [completed_rollout(scene, models, params, s, seed + SELECTION_SEED_OFFSET * (j + 1), sf)
             for j, s in enumerate(sims)]
    j = int(np.argmax([t["r_suc"] for t in tried]))  # the first (cheapest) of the best
    log = [{"mppi_cost": round(float(c), 6), "r_select": round(t["r_suc"], 6),
            **{k: t[k] for k in ("rejected", "exploded") if k in t}} for (c, _), t in zip(elite, tried)]
    if tried[j]["r_suc"] <= 0:  # no selection draw completes: MPPI's cheapest, as with one candidate
        j = 0
    # the report's own draw, from the rollout the selection draws chose (never a selection draw: the
    # best of several would flatter it; and where none completes, the cheapest gets the draw the
    # paper's single candidate would, so more candidates never take that chance away)
    out = completed_rollout(scene, models, params, sims[j], seed, sf)
    return {"cost": float(elite[j][0]), **out, "verified": log}


def given_path(path, n_triangles: int) -> np.ndarray | None:
    """``plan.path`` as (N, 2) ints, the thumb's and the index finger's triangle of each stage on
    the object's decimated mesh (:attr:`~pregrasp.geometry.processed_object.ProcessedObject.graph_faces`),
    or None when it is null: the planner then tries this path alone, with no graph and no
    ranking, so a strategy can be tried by hand (the relocation rule still holds: a finger may
    change triangle only after a stage it was detached in, which MPPI's modes obey)."""
    if path is None:
        return None
    try:
        p = np.asarray(path, dtype=np.int64)
    except (TypeError, ValueError):
        p = np.zeros((0, 0), np.int64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        raise ManifestError(f"expected a list of [thumb, index] triangle pairs, got {path!r}", field="plan.path")
    if (p < 0).any() or (p >= n_triangles).any():
        raise ManifestError(f"triangles must lie in 0..{n_triangles - 1} (the object's decimated mesh), got "
                            f"{p.tolist()}", field="plan.path")
    return p


def plan_scene(scene, models: Models, params: dict, seed: int, progress=None) -> PlanResult:
    pc = params["plan"]
    t0 = time.perf_counter()
    tip_cfg = FingertipConfig.from_dict(pc.get("fingertip"))
    # started first: worker processes build their worlds while this one builds the graph
    worlds = int(pc.get("rollout_worlds", 1))
    with RolloutWorlds(scene, tip_cfg, worlds, rollout_processes(pc.get("rollout_processes", 1), worlds),
                       keep={NET: models.score.model.net}) as rw:
        return _plan_scene(scene, models, params, seed, progress, rw, tip_cfg, t0)


def _plan_scene(scene, models: Models, params: dict, seed: int, progress, rw: RolloutWorlds, tip_cfg,
                t0: float) -> PlanResult:
    pc = params["plan"]
    rng = np.random.default_rng(seed)
    sf = scene_score(scene, models, params, seed, split=rw.split_rows)  # the idle worker tests closures too
    given = given_path(pc.get("path"), len(scene.obj.graph_faces))
    if given is None:
        tri, g = scene_graph(scene, sf, float(pc["top_percent"]), seed, graph_tip_radius(pc),
                             bool(pc.get("first_stage_modes", False)), bool(pc.get("first_stage_gate", False)))
        paths = [(score, g.nodes[list(path)], tuple(int(v) for v in path))
                 for score, path in best_paths(g, int(pc["n_stages"]), int(pc["budget_paths"]),
                                               bool(pc.get("distinct_ends", False)))]
        stats = {"triangles": len(tri), "nodes_all": len(tri) ** 2, "nodes_kept": len(g.nodes),
                 "nodes_vc": int(g.in_vc.sum()), "edges": g.n_edges, "paths_ranked": len(paths)}
    else:  # a hand-picked path: no graph, this path alone
        tri = scene.triangles
        paths = [(None, given, ())]
        stats = {"triangles": len(tri), "given_path": given.tolist()}
    t_graph = time.perf_counter() - t0

    knot_frame = check_knot_frame(str(pc.get("knot_frame", "world")))

    def path_sim(w, pairs):
        return PathSimulator(w, tri, pairs, int(pc["steps_per_stage"]), int(pc.get("settle_steps", 0)), knot_frame)

    mcfg = MppiConfig.from_dict(pc.get("mppi"))
    ccfg = CertificationConfig.from_dict(pc.get("certification"))
    result = PlanResult(scenario=scene.manifest.id, seed=seed, success=False, r_suc=0.0, n_path=0, graph_stats=stats)
    t_mppi = t_complete = t_replay = 0.0

    def report(k: int, out: PathOutcome) -> PathOutcome:
        result.outcomes.append(out)
        if progress:
            progress(k, out)
        return out

    verify = int(pc.get("verify_rollouts", 1))
    for k, (score, pairs, path) in enumerate(paths):
        tp = time.perf_counter()
        ident = {"path": path, "nodes": pairs, "path_score": None if score is None else float(score)}
        sim = rw.set_path(tri, pairs, int(pc["steps_per_stage"]), int(pc.get("settle_steps", 0)), knot_frame)
        best, cost, _, elite = optimize(sim, sf, scene, mcfg, int(pc["knots"]), rng, keep=verify, run_many=rw.run)
        t1 = time.perf_counter()
        t_mppi += t1 - tp
        out = best_verified(scene, models, params, elite if verify > 1 else [(cost, best)], seed + k,
                            lambda: path_sim(FingertipWorld(scene, tip_cfg), pairs), ccfg, sf)
        t_complete += time.perf_counter() - t1
        out = report(k, PathOutcome(**ident, **out, wall_s=time.perf_counter() - tp))
        if out.r_suc > 0 and not result.success:
            result.success, result.r_suc, result.n_path = True, out.r_suc, k + 1
            if not pc.get("diversity", False):
                break
    if not result.success:
        result.n_path = len(result.outcomes)
    chosen = chosen_outcome(result.outcomes)
    if chosen is not None:
        t_replay = time.perf_counter()
        fresh = FingertipWorld(scene, tip_cfg)  # the replay, too, in a world of its own
        replay = path_sim(fresh, chosen.nodes).run(chosen.controls, record=True)
        result.certification = certify(chosen.rollout.record, scene.obj, replay.record, ccfg)
        t_replay = time.perf_counter() - t_replay
    t_motion = time.perf_counter()
    result.motion = hand_motion(scene, chosen, pc, tip_cfg.radius_m)
    t_motion = time.perf_counter() - t_motion
    t_lift = time.perf_counter()
    if chosen is not None and chosen.hand_q is not None and pc.get("lift", True):
        from plan.grasp_lift import LiftConfig, lift_test
        from pregrasp.hand.hand_model import load_hand

        # at the motion's final keyframe when it met a tolerance rung, else at the certified completion
        q, src = chosen.hand_q, "completion"
        m = result.motion
        if m is not None and m.solution.level[-1] < m.rungs:
            q, src = m.solution.q[-1], "final_keyframe"
        result.lift = lift_test(load_hand(), scene.obj, chosen.rollout.final_pose, scene.boxes, q,
                                float(scene.manifest.friction_mu), LiftConfig.from_dict(pc.get("lift_test")))
        result.lift["hand_q_source"] = src
    t_lift = time.perf_counter() - t_lift
    result.wall_time_s = time.perf_counter() - t0
    result.timings_s = {"graph": round(t_graph, 3), "mppi": round(t_mppi, 3), "completion": round(t_complete, 3),
                        "replay": round(t_replay, 3), "motion": round(t_motion, 3), "lift": round(t_lift, 3)}
    return result


__all__ = ["MODE_NAMES", "Models", "PlanResult", "plan_scene", "scene_score"]
