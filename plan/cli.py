"""``pregrasp plan --scenario NAME|PATH --seed S --out DIR``: plan one scene."""

from __future__ import annotations

import argparse
from pathlib import Path

from pregrasp.cli.executor_option import add_executor_options, apply_executor_options


def load_generators_and_reach(params: dict, train_dir: Path, dataset_dir: Path):
    """(dataset, generators (mode -> LitCvae) from ``train_dir/cvae``, the dataset's finger reach
    (5, 5) metres widened by ``plan.reach_margin``, :func:`plan.closure_prior.finger_reach`)."""
    from datagen.dataset import load_dataset
    from plan.closure_prior import finger_reach
    from train.inference import load_generators

    ds = load_dataset(dataset_dir)
    cvae = load_generators(params, train_dir / "cvae", ds.params_hash)
    return ds, cvae, finger_reach(ds.contacts, float(params["plan"].get("reach_margin", 0.1)))


def load_models(params: dict, train_dir: Path, dataset_dir: Path):
    from datagen.grasp_library import GraspLibrary
    from plan.planner import Models
    from plan.score_function import ScoreFunction
    from train.inference import load_score, score_label_dirs

    score = load_score(params, train_dir / "score", score_label_dirs(train_dir), params["plan"]["score_variant"])
    from plan.planner import plan_completion_check
    from train.completion import generators_for

    ds, cvae, reach = load_generators_and_reach(params, train_dir, dataset_dir)  # one reach for both gates
    cvae = generators_for(cvae, plan_completion_check(params))  # what makes the planner's completions
    n = int(params["train"]["cloud_points"])
    thumb_index = float(reach[0, 1]) if params["plan"].get("reach_gate", True) else None
    return Models(score=ScoreFunction(score, n, int(params["train"]["seed"]), thumb_index), cvae=cvae,
                  library=GraspLibrary(ds.contacts, ds.hand_q, ds.object_pose, ds.object_id), cloud_points=n,
                  reach=reach)


def parse_path(text: str) -> list[list[int]]:
    """``--path T:I,T:I,...`` (a stage's thumb and index triangle) as ``plan.path``."""
    try:
        return [[int(x) for x in node.split(":")] for node in text.split(",")]
    except ValueError:
        from pregrasp.errors import ManifestError

        raise ManifestError(f"expected THUMB:INDEX triangle pairs joined by commas, e.g. 10:31,10:31, got {text!r}",
                            field="--path") from None


def _plan(args) -> int:
    from plan.planner import plan_scene
    from plan.run_output import write_run
    from plan.scene import load_scene
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    if args.variant:
        params["plan"]["score_variant"] = args.variant
    motion = params["plan"].setdefault("motion", {})
    if args.no_motion:
        motion["enabled"] = False
    if args.motion_order:
        motion["order"] = args.motion_order
    if args.rollout_processes is not None:
        params["plan"]["rollout_processes"] = args.rollout_processes
    if args.path is not None:
        params["plan"]["path"] = parse_path(args.path)
    scene = load_scene(args.scenario, params)  # bad scenario: one-line error before any model loads
    if params["plan"].get("path") is not None:
        from plan.planner import given_path

        given_path(params["plan"]["path"], len(scene.obj.graph_faces))  # a bad path: before the models load
    models = load_models(params, Path(args.models), Path(args.dataset))

    given = params["plan"].get("path") is not None

    def progress(k, o):
        what = "the given path" if given else (f"path {k + 1}/{params['plan']['budget_paths']}: "
                                               f"score {o.path_score:.3f}")
        print(f"  {what}, MPPI cost {o.cost:.3f}, "
              f"final mode {o.final_mode}, r_suc {o.r_suc:.2f} ({o.wall_s:.1f} s)"
              + (f"; rejected: {o.rejected}" if o.rejected else "")
              + (f"; exploded: {o.exploded}" if o.exploded else "")
              + (f"; chosen of {len(o.verified)} rollouts by their completions "
                 "(" + ", ".join(f"{v['r_select']:.2f}" for v in o.verified) + ")" if o.verified else ""),
              flush=True)

    r = plan_scene(scene, models, params, int(args.seed), progress)
    m = write_run(Path(args.out), r, params)
    c = m["certification"]
    print(f"plan {m['scenario']} seed {m['seed']}: success {m['success']}, r_suc {m['r_suc']}, N_path {m['n_path']}, "
          f"{m['wall_time_s']} s; certified {c.get('certified')} -> {args.out}/metrics.json")
    mo = m.get("motion")
    if mo:
        print(f"  hand motion ({mo['order']}): {mo['frames']} frames, "
              f"max tip error {mo['max_tip_error_m'] * 1e3:.1f} mm, loosened {mo['loosened_frames']}, "
              f"failed {mo['failed_frames']}, {mo['wall_s']} s")
    lf = m.get("lift")
    if lf:
        f = lf["holding_force_N"]
        need = "no forces balance" if f is None else f"needs {f:.1f} N a fingertip"
        how = f"at the {lf['squeeze_rad']:g} rad grip" if lf["held"] else f"at every grip (slip {lf['slip_m']:.3f} m)"
        print(f"  grasp-and-lift: {'held' if lf['held'] else 'dropped'} {how}; the certified grasp {need} "
              "to hold the weight")
    return 0


def _plan_stage(args) -> int:
    from plan.stage import run_plan_stage
    from pregrasp.params import resolve_params

    params = apply_executor_options(resolve_params(args.params, args.profile), args)
    s = run_plan_stage(params, Path(args.out), Path(args.models), Path(args.dataset))
    ok = sum(r["success"] for r in s["runs"])
    print(f"plan stage: {len(s['runs'])} runs, {ok} successful -> {args.out}/summary.json")
    for r in s["runs"]:
        print(f"  {r['scenario']} seed {r['seed']}: success {r['success']}, r_suc {r['r_suc']}, N_path {r['n_path']}, "
              f"{r['wall_time_s']} s, certified {r['certified']}")
    return 0


def _prior(args) -> int:
    from plan.prior_map import prior_map, render_prior_map
    from plan.scene import load_scene
    from pregrasp.io.atomic_write import atomic_dir, write_json
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    names = args.scenario or list(params["plan"]["scenarios"])
    scenes = [load_scene(n, params) for n in names]  # every bad name fails before any work
    from plan.planner import plan_completion_check
    from train.completion import generators_for

    ds, cvae, reach = load_generators_and_reach(params, Path(args.models), Path(args.dataset))
    cvae = generators_for(cvae, plan_completion_check(params))  # the planner's generators (cascade or not)
    rows = []
    with atomic_dir(args.out) as tmp:  # all scenes or nothing
        for scene in scenes:
            pm = prior_map(scene, cvae, int(params["train"]["cloud_points"]), reach, ds.contacts, params,
                           int(args.seed), int(args.queries))
            render_prior_map(pm, scene, tmp / f"{pm.scenario}.png")
            s = pm.summary()
            rows.append(s)
            p = {m: v["pass"] for m, v in s["by_mode"].items()}
            print(f"{pm.scenario}: prior in context {s['prior_context']:.3f}, free {s['prior_free']:.3f}; "
                  f"two-finger completions pass spacing {p['both']['spacing']:.2f}, reach {p['both']['reach']:.2f}, "
                  f"wrench {p['both']['wrench']:.2f}; middle/ring/little from the index "
                  f"{'/'.join(f'{d * 100:.0f}' for d in s['spread_m']['completions'])} cm "
                  f"(dataset {'/'.join(f'{d * 100:.0f}' for d in s['spread_m']['dataset'])} cm); "
                  f"edge pinches pass {s['pinch']['all']:.2f}", flush=True)
        write_json(tmp / "prior.json", {"scenarios": rows})
    print(f"-> {args.out}/prior.json and one picture per scene")
    return 0


def _probe(args) -> int:
    from tqdm import tqdm

    from plan.planner import scene_score
    from plan.pose_probe import ProbePose, probe_pose, render_probe
    from plan.scene import load_scene
    from pregrasp.io.atomic_write import atomic_dir, write_json
    from pregrasp.params import resolve_params

    probes = [ProbePose.parse(t) for t in (args.pose or ["start"])]  # bad poses fail before any work
    labels = [pr.label for pr in probes]
    if len(set(labels)) != len(labels):
        from pregrasp.errors import PregraspError

        raise PregraspError(f"pose labels must differ (they name the pictures), got {labels}", field="--pose")
    if args.dataset_context is not None and args.conditions_from != "dataset":
        from pregrasp.errors import PregraspError

        raise PregraspError("only with --conditions-from dataset", field="--dataset-context")
    params = resolve_params(args.params, args.profile)
    scene = load_scene(args.scenario, params)
    models = load_models(params, Path(args.models), Path(args.dataset))
    sf = scene_score(scene, models, params, int(args.seed))
    pool = None
    if args.conditions_from == "dataset":  # the dataset's own pairs of this object at this scale
        from plan.pose_probe import dataset_grasps_of

        pool = dataset_grasps_of(Path(args.dataset), scene.manifest.object, scene.manifest.scale, args.dataset_context)
    rows = []
    for pr in probes:
        with tqdm(desc=f"{scene.manifest.id} {pr.label}", unit="condition", leave=False) as bar:
            def tick(k, n, bar=bar):
                bar.total = n
                bar.update(1)

            r = probe_pose(scene, models, pr, params, int(args.conditions), int(args.completions), int(args.seed), tick,
                           seed_search=not args.no_seed_search, mode=args.mode, source=args.conditions_from,
                           score=sf, dataset_grasps=pool)
        rows.append(r)
        ex, ms = r["seed_search"], r["mean_score"]
        print(f"{scene.manifest.id} {r['label']} ({args.mode}, {args.conditions_from}): {r['feasible']} of "
              f"{r['completions_checked']} "
              f"completions feasible ({r['conditions']} conditions, "
              f"{r['conditions_with_a_feasible_completion']:.2f} of them with one; best r_suc "
              f"{r['best_condition_r_suc']:.2f}; mean score of those {ms['completing']}, of the rest "
              f"{ms['not_completing']}); object {1e3 * r['environment_overlap_m']:.1f} mm into the "
              f"environment; first failures {r['failures']}"
              + ("" if ex is None else f"; seed search: {ex['found']} certified grasps in {ex['candidates']} tried"),
              flush=True)
    with atomic_dir(args.out) as tmp:  # the JSON and every picture, or nothing
        write_json(tmp / "probe.json", {"scenario": scene.manifest.id, "seed": int(args.seed), "mode": args.mode,
                                        "conditions_from": args.conditions_from,
                                        "completions": int(args.completions), "poses": rows})
        for r in rows:
            render_probe(scene, r, tmp / f"{r['label']}.png")
    print(f"-> {args.out}/probe.json and one picture per pose")
    return 0


def _state_labels(args) -> int:
    from plan.pose_probe import ProbePose
    from plan.state_labels import StateLabelConfig, label_poses_of, run_state_labels
    from pregrasp.errors import PregraspError
    from pregrasp.manifest.label_poses_manifest import load_label_poses
    from pregrasp.params import resolve_params

    params = apply_executor_options(resolve_params(args.params, args.profile), args)
    if bool(args.scenario) != bool(args.pose):
        raise PregraspError("scenario poses need both --scenario and --pose",
                            field="--pose" if args.scenario else "--scenario")
    poses = {sc: [ProbePose.parse(t) for t in args.pose] for sc in args.scenario or ()}
    for ref in args.poses_from or ():
        for sc, ps in label_poses_of(load_label_poses(ref)[1]).items():
            poses[sc] = poses.get(sc, []) + ps
    cfg = StateLabelConfig(per_mode=int(args.per_mode), completions=int(args.completions), seed=int(args.seed),
                           certified=int(args.certified))
    m = run_state_labels(args.runs or [], Path(args.out), params, Path(args.models), Path(args.dataset), cfg,
                         poses=poses)
    t = m["totals"]
    print(f"plan-labels: {t['labels']} labels at {t['cells']} states of {len(m['runs'])} runs and scenes (mean label "
          f"{t['mean_label']:.3f}, {t['positive']} above 0) -> {args.out}/labels.json; fit a score on them with "
          f"`pregrasp train score --labels LABELS {args.out} ...`")
    return 0


def _triangles(args) -> int:
    import json

    from plan.fingertip_world import FingertipConfig
    from plan.scene import load_scene
    from plan.scene_triangles import scene_triangles
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    scene = load_scene(args.scenario, params)
    rows = scene_triangles(scene, FingertipConfig.from_dict(params["plan"].get("fingertip")).radius_m)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{scene.manifest.id}: {len(rows)} triangles of the object's mesh at the start pose (world frame, m)")
    print(f"{'id':>3}  {'centre x, y, z':>24}  {'normal x, y, z':>20}  fingertip")
    for r in rows:
        c, n = ", ".join(f"{x:7.3f}" for x in r["centre_m"]), ", ".join(f"{x:5.2f}" for x in r["normal"])
        print(f"{r['id']:>3}  {c:>24}  {n:>20}  {'clear' if r['clear'] else 'blocked'}")
    return 0


def _lift(args) -> int:
    from plan.dataset_lift import lift_cells
    from pregrasp.errors import PregraspError
    from pregrasp.io.atomic_write import write_json
    from pregrasp.params import resolve_params

    if not args.cell and not args.object:
        raise PregraspError("name the cells to lift: --cell KEY or --object ID (repeat for several)", field="--cell")
    if args.grasps < 1:
        raise PregraspError(f"expected at least 1 grasp per cell, got {args.grasps}", field="--grasps")
    params = resolve_params(args.params, args.profile)
    rows = lift_cells(params, args.dataset, args.cell, args.grasps, args.object)
    grips = " / ".join(rows[0]["held_by_squeeze"]) if rows else ""
    print(f"{'cell':>48}  {'kg':>5}  {'held':>6}  held by grip ({grips} rad)  {'balanced':>8}  "
          "holding force N (min / median / max)")
    for r in rows:
        f = " / ".join(f"{v:.1f}" for v in r["holding_force_N"]) if r["holding_force_N"] else "-"
        by = " / ".join(str(v) for v in r["held_by_squeeze"].values())
        print(f"{r['cell']:>48}  {r['mass_kg']:>5.3f}  {r['held']:>2} / {r['lifted']:<2}  {by:>24}  "
              f"{r['balanced']:>8}  {f}")
    if args.out:
        from plan.dataset_lift import render_lift

        write_json(args.out, {"cells": rows})
        png = render_lift(rows, Path(args.out).with_suffix(".png"))
        print(f"wrote {args.out} and {png}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Adds ``plan``, ``plan-stage``, ``plan-triangles``, ``plan-prior``, ``plan-probe``, ``plan-lift`` and
    ``plan-labels``."""
    q = sub.add_parser("plan-stage", help="the DVC 'plan' stage: every scenario x seed of the profile (resumes)")
    q.add_argument("--out", required=True)
    q.add_argument("--params", default="params.yaml")
    q.add_argument("--profile", default=None)
    q.add_argument("--models", default="data/train")
    q.add_argument("--dataset", default="data/datagen")
    add_executor_options(q)
    q.set_defaults(func=_plan_stage)
    p = sub.add_parser("plan", help="plan a pregrasp for one scenario (contact graph, MPPI, grasp completion)")
    p.add_argument("--scenario", required=True, help="a name in manifests/scenarios or a path to a .yaml")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.add_argument("--params", default="params.yaml")
    p.add_argument("--profile", default=None)
    p.add_argument("--models", default="data/train",
                   help="folder with cvae/, score/ and the label sets that score/metrics.json names")
    p.add_argument("--dataset", default="data/datagen")
    p.add_argument("--variant", default=None, help="score function variant (default: plan.score_variant)")
    p.add_argument("--rollout-processes", type=int, default=None,
                   help="processes simulating MPPI's rollout worlds, this one included (default: "
                        "plan.rollout_processes; the result does not depend on it)")
    p.add_argument("--path", default=None, metavar="T:I,T:I,...",
                   help="try this contact path alone (plan.path): per stage the thumb's and the index finger's "
                        "triangle of the object's decimated mesh; no graph is built")
    p.add_argument("--no-motion", action="store_true", help="skip hand motion synthesis (plan.motion.enabled)")
    p.add_argument("--motion-order", choices=("reverse", "forward"), default=None,
                   help="keyframe solving order of the motion synthesis (default: plan.motion.order)")
    p.set_defaults(func=_plan)
    t = sub.add_parser("plan-triangles", help="the object's mesh triangles in a scene (the ids of plan.path and "
                                              "pregrasp plan --path): where, facing where, blocked or not")
    t.add_argument("--scenario", required=True, help="a name in manifests/scenarios or a path to a .yaml")
    t.add_argument("--json", action="store_true", help="the rows as JSON")
    t.add_argument("--params", default="params.yaml")
    t.add_argument("--profile", default=None)
    t.set_defaults(func=_triangles)
    r = sub.add_parser("plan-prior", help="the closure prior of the generators over each scene's contact graph "
                                          "(can they close a hand-sized grasp there at all?)")
    r.add_argument("--scenario", action="append", default=None,
                   help="a name or .yaml path; repeat for several (default: plan.scenarios)")
    r.add_argument("--out", required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--queries", type=int, default=2000, help="graph queries per mode and scene, at most")
    r.add_argument("--params", default="params.yaml")
    r.add_argument("--profile", default=None)
    r.add_argument("--models", default="data/train", help="folder with cvae/")
    r.add_argument("--dataset", default="data/datagen")
    r.set_defaults(func=_prior)
    b = sub.add_parser("plan-probe", help="put the object at hand-made poses and check whether grasps complete there "
                                          "(is the completion or the search short?)")
    b.add_argument("--scenario", required=True, help="a name in manifests/scenarios or a path to a .yaml")
    b.add_argument("--pose", action="append", default=None,
                   help="LABEL[:dx,dy,dz[:rx,ry,rz[:px,py,pz]]]: move (m, world), turn (deg, roll pitch yaw) about a "
                        "pivot (m, world; default the object's origin); repeat for several (default: start)")
    b.add_argument("--mode", choices=("both", "thumb", "index"), default="both",
                   help="the fingers given: a thumb-index pair (default), or one contact of either")
    b.add_argument("--conditions", type=int, default=30,
                   help="thumb-index pairs (or single contacts) sampled on the exposed surface per pose; with "
                        "--conditions-from certified, the certified grasps sought per pose")
    b.add_argument("--conditions-from", choices=("exposed", "certified", "dataset", "top_scored"), default="exposed",
                   help="exposed: random exposed surface samples; certified: the thumb and/or index of grasps the "
                        "datagen seed search certifies at the pose (pairs known to complete); dataset: those of "
                        "the dataset's grasps of the scene's object at its scale (pairs the generator fitted on); "
                        "top_scored: the exposed ones the score ranks highest of 100 times as many (where the "
                        "planner, maximising the score, would go)")
    b.add_argument("--dataset-context", default=None,
                   help="with --conditions-from dataset: only the grasps of this datagen context (default: all)")
    b.add_argument("--completions", type=int, default=20, help="generator samples per pair (plan.completions)")
    b.add_argument("--no-seed-search", action="store_true",
                   help="skip the datagen seed search for any certified grasp at each pose")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--out", required=True, help="a folder: probe.json and LABEL.png per pose")
    b.add_argument("--params", default="params.yaml")
    b.add_argument("--profile", default=None)
    b.add_argument("--models", default="data/train", help="folder with cvae/, score/ and the label sets")
    b.add_argument("--dataset", default="data/datagen")
    b.set_defaults(func=_probe)
    lf = sub.add_parser("plan-lift", help="the grasp-and-lift test on the dataset's own certified grasps: how far "
                                          "its verdicts can be trusted, and the fingertip force each grasp needs "
                                          "to hold its object's weight")
    lf.add_argument("--cell", action="append", default=None,
                    help="a dataset cell, e.g. 003_cracker_box__table__s1.000-1.000-1.000 (repeat for several)")
    lf.add_argument("--object", action="append", default=None,
                    help="every cell of this object in the dataset, e.g. after adding it (repeat for several)")
    lf.add_argument("--grasps", type=int, default=10, help="grasps per cell, evenly spread over its shard")
    lf.add_argument("--out", default=None, help="a .json with the figures and one row per grasp, and a .png beside it")
    lf.add_argument("--params", default="params.yaml")
    lf.add_argument("--profile", default=None)
    lf.add_argument("--dataset", default="data/datagen")
    lf.set_defaults(func=_lift)
    sl = sub.add_parser("plan-labels", help="score labels at the states plan runs reached (the planner's own "
                                            "search: where the score over-estimates), for `train score --labels`")
    sl.add_argument("--runs", nargs="+", default=None,
                    help="plan run folders or folders of them (an `eval run` experiment's); label training scenes "
                         "only, or the scores learn the scenes a table reports")
    sl.add_argument("--scenario", action="append", default=None,
                    help="a scene (name or path) to label at the --pose poses, no finger on (repeat for several)")
    sl.add_argument("--pose", action="append", default=None,
                    help="LABEL[:dx,dy,dz[:rx,ry,rz[:px,py,pz]]] as plan-probe's: the start pose moved (m, world) "
                         "and turned (deg) where the object rests; each --scenario at each (repeat for several)")
    sl.add_argument("--poses-from", action="append", default=None,
                    help="a label-pose manifest (a name in manifests/label_poses or a path): its scenes at its poses")
    sl.add_argument("--certified", type=int, default=0,
                    help="per state, the thumb-index pair and each finger of up to this many grasps the datagen "
                         "seed search certifies there (positives the score's own picks miss); default none")
    sl.add_argument("--out", required=True, help="a label folder (shards/, labels.json); resumes")
    sl.add_argument("--per-mode", type=int, default=2,
                    help="per state and mode, the exposed conditions the score ranks highest, beside the path's own")
    sl.add_argument("--completions", type=int, default=20, help="generator samples per condition (P)")
    sl.add_argument("--seed", type=int, default=0)
    sl.add_argument("--params", default="params.yaml")
    sl.add_argument("--profile", default=None)
    sl.add_argument("--models", default="data/train", help="folder with cvae/, score/ and the label sets")
    sl.add_argument("--dataset", default="data/datagen")
    add_executor_options(sl)
    sl.set_defaults(func=_state_labels)


__all__ = ["register"]
