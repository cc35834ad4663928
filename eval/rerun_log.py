"""One Rerun recording (``.rrd``) per plan run: the scene, the object posed per step, the
fingertips and their targets with their paths, contact flags and forces, stage boundaries, and
the hand where the run recorded it.

Everything is in the world frame (z up, metres) on the ``step`` timeline (index into the
trajectory). Entity paths:

- ``world/boxes``: the scenario's static boxes (static);
- ``world/object``: world <- object transform per step; ``world/object/mesh`` (or
  ``world/object/points``) the object's geometry in its own frame (static);
  ``world/object/final_contacts``: the final thumb/index contacts, object frame (static);
- ``world/tips``, ``world/targets``: thumb and index fingertip centres and their targets per
  step (a target only while attached); ``world/tip_paths``, ``world/target_paths``: their whole
  paths (static); ``world/forces``: contact forces as arrows from the tips, while active;
- ``world/stage_starts``: object position at the first step of each stage (static);
- ``world/hand/joints``, ``world/hand/links``, ``world/hand/tips``: the hand as joint origins,
  parent-child links and five fingertips, at each recorded hand step;
- ``plots/active/{thumb,index}``, ``plots/force_N/{thumb,index}``, ``plots/stage``: scalars per
  step; ``events``: a text line at each stage boundary.

The hand comes from ``hand_q`` (H, nq) with ``hand_frames`` (H,) step indices, in
``trajectory.npz`` or a sibling ``motion.npz``; a single ``hand_q`` (nq,) (the first feasible
grasp completion, world frame at the final pose) is drawn at the last step. rerun-sdk is the
``viz`` extra; a recording opens in a viewer of the same minor version.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pregrasp.errors import MissingExtraError, PregraspError, StageError
from pregrasp.io.atomic_write import atomic_path

TIMELINE = "step"
FINGERS = ("thumb", "index")
TIP_COLORS = np.array([[230, 60, 60], [40, 110, 230]], np.uint8)
FORCE_SCALE_M_PER_N = 0.01  # arrow length per newton
TOKEN_LIMIT_M = 10.0  # object-frame contacts beyond this are the planner's "detached" token


def _rerun():
    try:
        import rerun as rr
    except ImportError:
        raise MissingExtraError("rerun-sdk", "viz") from None
    return rr


@dataclass
class SceneGeometry:
    """What of a scenario the recording draws. Boxes in the world frame; object in its frame."""

    box_poses: np.ndarray  # (B, 4, 4) world <- box
    box_half_extents: np.ndarray  # (B, 3) metres
    box_names: list[str]
    vertices: np.ndarray | None = None  # (V, 3) object mesh, object frame
    faces: np.ndarray | None = None  # (F, 3) int
    points: np.ndarray | None = None  # (N, 3) surface points, object frame (used without a mesh)


def scene_geometry(scenario: str | Path, params_path: str | Path = "params.yaml",
                   profile: str | None = None) -> SceneGeometry:
    """The scenario's boxes and processed object (cached by object processing)."""
    from plan.scene import load_scene
    from pregrasp.params import resolve_params

    scene = load_scene(scenario, resolve_params(params_path, profile))
    return SceneGeometry(box_poses=scene.box_poses, box_half_extents=scene.box_half_extents,
                         box_names=[b.name for b in scene.manifest.boxes], vertices=scene.obj.vertices,
                         faces=scene.obj.faces, points=scene.obj.points)


def hand_motion(traj: dict, run_dir: Path | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """(q (H, nq), steps (H,)) of the hand, or None when the run recorded none. Prefers a
    trajectory over time (``hand_q`` (H, nq) with ``hand_frames``) from ``trajectory.npz``, then
    a sibling ``motion.npz``; else a finite single ``hand_q`` (nq,) at the last step."""
    sources = [traj]
    if run_dir is not None and (Path(run_dir) / "motion.npz").is_file():
        with np.load(Path(run_dir) / "motion.npz") as z:
            sources.append(dict(z))
    for src in sources:
        q = src.get("hand_q")
        if q is not None and np.ndim(q) == 2 and "hand_frames" in src:
            q, f = np.asarray(q, float), np.asarray(src["hand_frames"], int)
            if len(q) != len(f):
                raise StageError(f"hand_q has {len(q)} rows but hand_frames {len(f)}", field="hand_frames")
            keep = np.isfinite(q).all(axis=1)
            return (q[keep], f[keep]) if keep.any() else None
    q = traj.get("hand_q")
    if q is not None and np.ndim(q) == 1 and np.isfinite(q).all():
        return np.asarray(q, float)[None], np.array([len(traj["object_pose"]) - 1])
    return None


def _strips(path: np.ndarray) -> list[np.ndarray]:
    """Split a (T, 3) path at NaN rows into the finite runs of at least two points."""
    ok = np.isfinite(path).all(axis=1)
    out, start = [], None
    for k, good in enumerate([*ok, False]):
        if good and start is None:
            start = k
        elif not good and start is not None:
            if k - start >= 2:
                out.append(path[start:k])
            start = None
    return out


def log_run(rec, metrics: dict, traj: dict, geom: SceneGeometry | None = None,
            hand: tuple[np.ndarray, np.ndarray] | None = None, kinematics=None) -> None:
    """Log one run into the Rerun recording stream ``rec``. ``traj``: the arrays of
    ``trajectory.npz`` (``object_pose`` (T, 4, 4), ``tips`` / ``targets`` / ``forces`` (T, 2, 3),
    ``active`` (T, 2), ``stage`` (T,), ``stage_boundaries`` (N,)). ``hand``: see
    :func:`hand_motion`; ``kinematics``: a ``FingertipKinematics`` to draw it (skipped if None)."""
    rr = _rerun()
    poses = np.asarray(traj["object_pose"], float)
    tips = np.asarray(traj["tips"], float)
    T = len(poses)
    targets = np.asarray(traj.get("targets", np.full_like(tips, np.nan)), float)
    forces = np.asarray(traj.get("forces", np.zeros_like(tips)), float)
    active = np.asarray(traj.get("active", np.ones((T, 2), bool)), bool)
    stage = np.asarray(traj.get("stage", np.zeros(T, int)), int)
    bounds = [int(b) for b in np.asarray(traj.get("stage_boundaries", [0])).ravel()]

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    title = (f"{metrics.get('scenario')} seed {metrics.get('seed')}: success {metrics.get('success')}, "
             f"r_suc {metrics.get('r_suc')}, N_path {metrics.get('n_path')}")
    rec.log("summary", rr.TextDocument(title), static=True)
    if geom is not None:
        from scipy.spatial.transform import Rotation

        quats = Rotation.from_matrix(geom.box_poses[:, :3, :3]).as_quat()  # x, y, z, w as rerun wants
        rec.log("world/boxes", rr.Boxes3D(centers=geom.box_poses[:, :3, 3], half_sizes=geom.box_half_extents,
                                          quaternions=quats, labels=geom.box_names,
                                          colors=[[150, 150, 150]] * len(geom.box_names)), static=True)
        if geom.vertices is not None and geom.faces is not None:
            import trimesh

            normals = trimesh.Trimesh(geom.vertices, geom.faces, process=False).vertex_normals
            rec.log("world/object/mesh", rr.Mesh3D(vertex_positions=geom.vertices, triangle_indices=geom.faces,
                                                   vertex_normals=normals, albedo_factor=[230, 180, 60]),
                    static=True)
        elif geom.points is not None:
            rec.log("world/object/points", rr.Points3D(geom.points, radii=0.002, colors=[230, 180, 60]), static=True)
    fc = np.asarray(traj.get("final_contacts", np.full((2, 3), np.nan)), float)
    ok = np.isfinite(fc).all(axis=1) & (np.abs(fc).max(axis=1) < TOKEN_LIMIT_M)
    if ok.any():
        rec.log("world/object/final_contacts", rr.Points3D(fc[ok], radii=0.006, colors=TIP_COLORS[ok],
                                                           labels=[FINGERS[i] for i in np.flatnonzero(ok)]),
                static=True)
    rec.log("world/tip_paths", rr.LineStrips3D([tips[:, j] for j in range(2)], radii=0.0015, colors=TIP_COLORS,
                                               labels=list(FINGERS)), static=True)
    tstrips = [(s, j) for j in range(2) for s in _strips(targets[:, j])]
    if tstrips:
        rec.log("world/target_paths", rr.LineStrips3D([s for s, _ in tstrips], radii=0.001,
                                                      colors=[TIP_COLORS[j] // 2 + 100 for _, j in tstrips]),
                static=True)
    bk = [b for b in bounds if 0 <= b < T]
    if bk:
        rec.log("world/stage_starts", rr.Points3D(poses[bk, :3, 3], radii=0.005, colors=[[40, 170, 80]] * len(bk),
                                                  labels=[f"stage {i}" for i in range(len(bk))]), static=True)
    rec.log("world/object_path", rr.LineStrips3D([poses[:, :3, 3]], radii=0.001, colors=[[230, 180, 60]]),
            static=True)
    for j, name in enumerate(FINGERS):
        rec.log(f"plots/active/{name}", rr.SeriesLines(colors=[TIP_COLORS[j]], names=[name]), static=True)
        rec.log(f"plots/force_N/{name}", rr.SeriesLines(colors=[TIP_COLORS[j]], names=[name]), static=True)

    hand_at = {}
    if hand is not None and kinematics is not None:
        q, steps = hand
        frames = kinematics.joint_frames(q)  # (H, nj, 4, 4)
        hand_tips, _ = kinematics.forward(q)  # (H, 5, 3)
        parents = [jt.parent for jt in kinematics.joints]
        for h, k in enumerate(steps):
            hand_at.setdefault(int(np.clip(k, 0, T - 1)), []).append(h)
    for k in range(T):
        rec.set_time(TIMELINE, sequence=k)
        R, p = poses[k, :3, :3], poses[k, :3, 3]
        rec.log("world/object", rr.Transform3D(translation=p, mat3x3=R))
        rec.log("world/tips", rr.Points3D(tips[k], radii=0.008, colors=TIP_COLORS, labels=list(FINGERS)))
        tk = np.isfinite(targets[k]).all(axis=1)
        rec.log("world/targets", rr.Points3D(targets[k][tk], radii=0.004, colors=TIP_COLORS[tk] // 2 + 100))
        on = active[k] & np.isfinite(forces[k]).all(axis=1)
        rec.log("world/forces", rr.Arrows3D(origins=tips[k][on], vectors=forces[k][on] * FORCE_SCALE_M_PER_N,
                                            colors=TIP_COLORS[on]))
        for j, name in enumerate(FINGERS):
            rec.log(f"plots/active/{name}", rr.Scalars(float(active[k, j])))
            rec.log(f"plots/force_N/{name}", rr.Scalars(float(np.linalg.norm(forces[k, j]) if on[j] else 0.0)))
        rec.log("plots/stage", rr.Scalars(float(stage[k])))
        if k in bk:
            i = bk.index(k)
            nodes = np.asarray(traj.get("path_nodes", np.zeros((0, 2), int)))
            what = f" contact nodes {tuple(int(v) for v in nodes[i])}" if i < len(nodes) else ""
            rec.log("events", rr.TextLog(f"stage {i} starts at step {k};{what}", level="INFO"))
        for h in hand_at.get(k, []):
            o = frames[h, :, :3, 3]
            links = [np.stack([o[c], o[pa]]) for c, pa in enumerate(parents) if pa >= 0]
            rec.log("world/hand/joints", rr.Points3D(o, radii=0.004, colors=[[90, 90, 90]]))
            rec.log("world/hand/links", rr.LineStrips3D(links, radii=0.003, colors=[[120, 120, 120]]))
            rec.log("world/hand/tips", rr.Points3D(hand_tips[h], radii=0.006, colors=[[60, 60, 60]]))


def _load_hand_kinematics():
    """The hand's batched kinematics, or None when the hand asset is not fetched."""
    try:
        from pregrasp.hand.hand_model import load_hand

        return load_hand().kinematics
    except PregraspError:
        return None


def write_run_recording(run_dir: str | Path, save: str | Path | None = None, spawn: bool = False,
                        params_path: str | Path = "params.yaml", scenario: str | Path | None = None,
                        geom: SceneGeometry | None = None) -> Path | None:
    """Build the recording of the plan run in ``run_dir`` and save it (default
    ``run_dir/run.rrd``; returns the path) or, with ``spawn``, stream it to a new viewer
    (returns None). ``geom`` overrides loading the scenario named in ``metrics.json`` (or
    ``scenario``) with the run's profile."""
    rr = _rerun()
    run_dir = Path(run_dir)
    tp, mp = run_dir / "trajectory.npz", run_dir / "metrics.json"
    if not tp.is_file():
        raise StageError("no trajectory.npz in the run folder (a plan run that recorded no path?)", path=run_dir)
    metrics = json.loads(mp.read_text()) if mp.is_file() else {}
    with np.load(tp) as z:
        traj = dict(z)
    if geom is None:
        name = scenario or metrics.get("scenario")
        if name is None:
            raise StageError("no scenario: metrics.json is missing; pass --scenario", path=run_dir)
        geom = scene_geometry(name, params_path, metrics.get("profile"))
    hand = hand_motion(traj, run_dir)
    kin = _load_hand_kinematics() if hand is not None else None
    rec = rr.RecordingStream("pregrasp", recording_id=f"{metrics.get('scenario', 'run')}-seed{metrics.get('seed')}")
    if spawn:
        rec.spawn()
        log_run(rec, metrics, traj, geom, hand, kin)
        rec.flush(blocking=True)
        return None
    dest = Path(save) if save is not None else run_dir / "run.rrd"
    with atomic_path(dest) as tmp:
        rec.save(tmp)
        log_run(rec, metrics, traj, geom, hand, kin)
        rec.flush(blocking=True)
        rec.disconnect()
    return dest


__all__ = ["SceneGeometry", "hand_motion", "log_run", "scene_geometry", "write_run_recording"]
