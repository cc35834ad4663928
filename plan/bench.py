"""``pregrasp bench plan``: planning wall time per scene, and MPPI rollout throughput as a ratio
to raw SAPIEN stepping of the same scene in the same run."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def rollout_ratio(scene, params: dict, n_rollouts: int = 20) -> dict:
    """Physics steps per second inside MPPI rollouts (controls, teleports, projections, restore)
    against bare PhysX steps of the same world with the fingertips on the object.

    The bare steps start from the end of a rollout, both fingertips on the object. Left alone,
    PhysX puts the object and the tips to sleep within a few steps, and a step of a sleeping scene
    costs about 5 us (measured: 207k steps/s on the spice rack against 57k with the bodies awake),
    while a rollout pushes its bodies every step and never lets them sleep. So ``ratio`` compares
    with bare steps of the bodies kept awake (sleep threshold 0), the rollout's own state;
    ``ratio_vs_sleeping`` keeps the comparison with the scene left to sleep.

    ``physx_share``: the fraction of a rollout's time spent in PhysX's step (timed inside a second
    run of the same rollouts), and ``rollout_physx_us`` that step's mean cost. It is not the bare
    step's: while the fingers slide and push, PhysX does more per step than with them resting
    on the object (measured on the food container: about 50 us inside rollouts against 25 us
    for the bare steps), so the ratio stays below the share even with no Python at all."""
    from plan.fingertip_world import FingertipConfig, FingertipWorld
    from plan.rollout import Controls, PathSimulator

    pc = params["plan"]
    world = FingertipWorld(scene, FingertipConfig.from_dict(pc.get("fingertip")))
    tri = scene.triangles
    steps = int(pc["steps_per_stage"])
    sim = PathSimulator(world, tri, np.array([[0, 1], [0, 1]]), steps)
    K = int(pc["knots"])
    rng = np.random.default_rng(0)
    ctrls = [Controls(modes=np.array([2, 2]), bary=np.full((2, 2, 3), 1 / 3),
                      knots=0.03 * rng.normal(size=(2, 2, K, 3))) for _ in range(n_rollouts)]
    t = time.perf_counter()
    for c in ctrls:
        sim.run(c)
    t_roll = time.perf_counter() - t
    n_steps = n_rollouts * 2 * steps

    bare = world.sim.scene.physx_system.step  # what a rollout step calls (FingertipWorld.step)

    def bare_steps() -> float:
        sim.run(ctrls[0])
        t = time.perf_counter()
        for _ in range(n_steps):
            bare()
        return time.perf_counter() - t

    # the same rollouts again, PhysX's step timed inside them: what the step costs in a rollout,
    # where the fingers move over the object, against the bare steps below, where they rest on it
    physx, spent = world._physx_step, [0.0]

    def timed_step():
        t = time.perf_counter()
        physx()
        spent[0] += time.perf_counter() - t

    world._physx_step = timed_step
    t = time.perf_counter()
    for c in ctrls:
        sim.run(c)
    t_timed = time.perf_counter() - t
    world._physx_step = physx

    t_sleeping = bare_steps()
    bodies = [world.obj_body, *world.bodies]
    thresholds = [b.get_sleep_threshold() for b in bodies]
    for b in bodies:
        b.set_sleep_threshold(0.0)
        b.wake_up()
    t_awake = bare_steps()
    for b, th in zip(bodies, thresholds):
        b.set_sleep_threshold(th)
    roll = n_steps / t_roll
    return {"rollout_steps_per_s": roll, "raw_steps_per_s": n_steps / t_awake,
            "raw_sleeping_steps_per_s": n_steps / t_sleeping, "ratio": roll / (n_steps / t_awake),
            "ratio_vs_sleeping": roll / (n_steps / t_sleeping),
            "physx_share": spent[0] / t_timed, "rollout_physx_us": 1e6 * spent[0] / n_steps}


def _bench(args) -> int:
    from plan.bench_figure import plan_time_figure
    from plan.cli import load_models
    from plan.planner import plan_scene
    from plan.rollout_worlds import rollout_processes
    from plan.scene import load_scene
    from pregrasp.cli.bench import report, report_path
    from pregrasp.params import resolve_params

    params = resolve_params(args.params, args.profile)
    if args.rollout_processes is not None:
        params["plan"]["rollout_processes"] = args.rollout_processes
    worlds = int(params["plan"].get("rollout_worlds", 1))
    names = args.scenarios or params["plan"]["scenarios"]
    models = None if args.rollouts_only else load_models(params, Path(args.models), Path(args.dataset))
    rows = []
    for n in names:
        scene = load_scene(n, params)
        row = {"scenario": n, **rollout_ratio(scene, params)}
        if models is not None:
            r = plan_scene(scene, models, params, 0)
            row.update({"plan_wall_s": round(r.wall_time_s, 3), "success": r.success, "n_path": r.n_path,
                        "timings_s": r.timings_s})
        rows.append(row)
        print(f"{n:16s} rollout/raw stepping {row['ratio']:.2f} ({row['rollout_steps_per_s']:.0f} vs "
              f"{row['raw_steps_per_s']:.0f} steps/s awake; {row['ratio_vs_sleeping']:.2f} against "
              f"{row['raw_sleeping_steps_per_s']:.0f} left to sleep; PhysX {row['physx_share']:.2f} of a rollout, "
              f"{row['rollout_physx_us']:.0f} us a step)"
              + (f", plan {row['plan_wall_s']:.1f} s" if models else ""))
    walls = [r["plan_wall_s"] for r in rows if "plan_wall_s" in r]
    res = {"scenes": rows, "median_plan_wall_s": float(np.median(walls)) if walls else None,
           "median_rollout_ratio": float(np.median([r["ratio"] for r in rows])),
           "median_rollout_ratio_vs_sleeping": float(np.median([r["ratio_vs_sleeping"] for r in rows])),
           "median_physx_share": float(np.median([r["physx_share"] for r in rows])),
           "profile": params.get("profile"), "rollout_worlds": worlds,
           "rollout_processes": rollout_processes(params["plan"].get("rollout_processes", 1), worlds)}
    rc = report("plan", res, args.out)
    png = plan_time_figure(rows, report_path("plan", args.out).with_suffix(".png"))
    if png is not None:
        print(f"wrote {png}")
    return rc


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="planning time per scene and MPPI rollout throughput vs raw stepping")
    p.add_argument("scenarios", nargs="*", default=None)
    p.add_argument("--rollouts-only", action="store_true", help="skip the planning runs (no models needed)")
    p.add_argument("--models", default="data/train")
    p.add_argument("--dataset", default="data/datagen")
    p.add_argument("--params", default="params.yaml")
    p.add_argument("--profile", default=None)
    p.add_argument("--rollout-processes", type=int, default=None,
                   help="processes simulating MPPI's rollout worlds in the planning runs (default: "
                        "plan.rollout_processes)")
    p.add_argument("--out")
    p.set_defaults(func=_bench)
    from plan.motion_bench import register as register_motion

    register_motion(sub)
