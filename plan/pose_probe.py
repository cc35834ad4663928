"""``pregrasp plan-probe``: could the grasp be completed if the object were already moved?

The planner's last step completes a grasp from the final thumb and index contacts. When a scene
never succeeds, the question is whether the search (MPPI, the score) or the completion is short.
The probe answers the second half without any search: the object is put by hand at given poses
(a translation, and a rotation about a pivot), conditions are sampled on the surface left exposed
there (thumb-index pairs, or single thumb or index contacts), and each condition's completions go
through the planner's own completion check (:func:`plan.planner.complete_at`). A pose where no
condition completes is no target for any search.

Beside it, the datagen seed search (:func:`datagen.seed_search.find_seeds`, contact-first
sampling and the full certification) looks for any certified five-finger grasp of the object at
the pose, with no thumb or index given: where it finds one and the completions find none, the
generator is short; where neither finds one, the hand (or the pose) is.

A random exposed pair is seldom part of any grasp, so few completions from random pairs does not
yet say the generator is short. ``conditions="certified"`` takes the conditions from the grasps
the seed search certifies at the pose instead (their thumb and index, or one of them): pairs known
to complete. There a generator that completes nothing is short; one that completes them says the
pose is a target and the search must find the pair. Each condition is also scored by the
planner's score function in context at the pose, so one can see whether the score ranks the
conditions that complete above those that do not.

A probe pose says nothing about whether the fingertips could bring the object there; its overlap
with the environment (how deep the moved object sits in a box) is reported beside it, so that a
pose inside the shelf is not mistaken for an option.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.cell import CONTACT_CLEARANCE_M, MIN_CONTACT_SPACING_M, clear_of_boxes
from pregrasp.errors import PregraspError
from pregrasp.manifest.scenario_manifest import rpy_matrix
from train.cvae import INVALID_TOKEN

PROBE_MODES = ("both", "thumb", "index")
"""Which fingers a probe gives the generator: a thumb-index pair, or one contact of either."""
CONDITION_SOURCES = ("exposed", "certified", "dataset", "top_scored")
"""Where a probe's conditions come from: random exposed surface samples, the thumb and index of
grasps the seed search certifies at the pose, those of the dataset's own grasps of the object
at the scene's scale (:func:`dataset_grasps_of`: pairs the generator was fitted on), or the
exposed conditions the score function ranks highest among :data:`TOP_SCORED_POOL` times as
many random ones: where the planner, which maximises the score, would go. Whether those
complete says whether the score can be trusted as an objective at the pose."""
SOURCE_TITLES = {"exposed": "", "certified": ", from certified grasps", "dataset": ", from dataset grasps",
                 "top_scored": ", the score's top picks"}
"""What a probe picture's title says of where its conditions came from."""
TOP_SCORED_POOL = 100
"""``top_scored`` ranks this many random exposed conditions per condition it keeps."""
MODE_ACTIVE = {"both": (True, True), "thumb": (True, False), "index": (False, True)}

OPPOSED_DOT = -0.3
"""Thumb and index normals whose dot product is at most this face each other enough to pinch."""
FALLBACK_REACH_M = 0.12
"""Thumb-index reach (m) when the models carry no dataset reach: about the widest thumb-index
spacing of the paper dataset's grasps (11 cm), widened by the planner's 10 % reach margin."""


@dataclass(frozen=True)
class ProbePose:
    """A hand-made object pose: the scene's start pose turned by ``rotation_deg`` (roll, pitch,
    yaw about the world axes, as a scenario's ``rpy_deg``) about ``pivot_m`` (world, metres;
    None: the object's origin), then moved by ``translation_m`` (world, metres)."""

    label: str
    translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pivot_m: tuple[float, float, float] | None = None

    @classmethod
    def parse(cls, text: str) -> "ProbePose":
        """``LABEL[:dx,dy,dz[:rx,ry,rz[:px,py,pz]]]`` (metres, degrees, metres), e.g.
        ``tipped:0,0,0:30,0,0:0,-0.041,0``."""
        parts = str(text).split(":")
        if not parts[0] or len(parts) > 4:
            raise PregraspError(f"{text!r}: expected LABEL[:dx,dy,dz[:rx,ry,rz[:px,py,pz]]]", field="--pose")
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", parts[0]):
            raise PregraspError(f"{text!r}: the label names a picture; use letters, digits, '_', '.' or '-'",
                                field="--pose")
        vecs = []
        for name, part in zip(("translation", "rotation", "pivot"), parts[1:]):
            try:
                v = tuple(float(x) for x in part.split(","))
            except ValueError:
                v = ()
            if len(v) != 3 or not np.isfinite(v).all():
                raise PregraspError(f"{text!r}: the {name} must be three numbers, got {part!r}", field="--pose")
            vecs.append(v)
        kw = dict(zip(("translation_m", "rotation_deg", "pivot_m"), vecs))
        return cls(label=parts[0], **kw)

    def pose(self, start: np.ndarray) -> np.ndarray:
        """(4, 4) object -> world: ``start`` (4, 4) turned about the pivot, then moved."""
        R = rpy_matrix(self.rotation_deg)
        pivot = start[:3, 3] if self.pivot_m is None else np.asarray(self.pivot_m, float)
        T = np.eye(4)
        T[:3, :3] = R @ start[:3, :3]
        T[:3, 3] = R @ (start[:3, 3] - pivot) + pivot + np.asarray(self.translation_m, float)
        return T


def environment_overlap_m(scene, pose: np.ndarray) -> float:
    """How deep (m, >= 0) the object at ``pose`` sits inside the scene's deepest box."""
    from plan.scene import box_overlaps

    return float(box_overlaps(scene.obj, pose, scene.boxes).max(initial=0.0))


def _exposed(points: np.ndarray, pose: np.ndarray, boxes) -> np.ndarray:
    """Indices of the object-frame surface samples (M, 3) clear of ``boxes`` with the object at
    ``pose`` (the datagen rule, :func:`datagen.cell.clear_of_boxes`)."""
    return np.flatnonzero(clear_of_boxes(points @ pose[:3, :3].T + pose[:3, 3], boxes, CONTACT_CLEARANCE_M))


def exposed_pairs(points: np.ndarray, normals: np.ndarray, pose: np.ndarray, boxes, n: int, reach_m: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Up to ``n`` thumb-index pairs (n', 2, 3), object frame, on surface samples (M, 3) with
    outward normals (M, 3) that are clear of ``boxes`` with the object at ``pose`` (the datagen
    rule, :func:`datagen.cell.clear_of_boxes`): the thumb anywhere exposed, the index on an exposed
    point facing it (normals' dot <= :data:`OPPOSED_DOT`) between the contact spacing and
    ``reach_m`` away."""
    idx = _exposed(points, pose, boxes)
    out = []
    if len(idx) == 0:
        return np.zeros((0, 2, 3))
    for i in rng.choice(idx, size=n):
        d = np.linalg.norm(points[idx] - points[i], axis=1)
        cand = idx[(d > MIN_CONTACT_SPACING_M) & (d <= reach_m) & (normals[idx] @ normals[i] <= OPPOSED_DOT)]
        if len(cand):
            out.append(np.stack([points[i], points[rng.choice(cand)]]))
    return np.stack(out) if out else np.zeros((0, 2, 3))


def exposed_contacts(points: np.ndarray, normals: np.ndarray, pose: np.ndarray, boxes, n: int, reach_m: float,
                     rng: np.random.Generator, mode: str = "both") -> np.ndarray:
    """Up to ``n`` conditions (n', 2, 3), object frame, thumb then index, the invalid token for an
    absent finger: :func:`exposed_pairs` for ``both``, else one exposed surface sample each."""
    if mode not in PROBE_MODES:
        raise PregraspError(f"expected one of {', '.join(PROBE_MODES)}, got {mode!r}", field="--mode")
    if mode == "both":
        return exposed_pairs(points, normals, pose, boxes, n, reach_m, rng)
    idx = _exposed(points, pose, boxes)
    if len(idx) == 0:
        return np.zeros((0, 2, 3))
    out = np.full((n, 2, 3), INVALID_TOKEN, dtype=float)
    out[:, 0 if mode == "thumb" else 1] = points[rng.choice(idx, size=n)]
    return out


def grasps_exist(cell, params: dict, n_seeds: int = 3, min_angle_deg: float = 30.0) -> tuple[dict, np.ndarray]:
    """The datagen seed search for up to ``n_seeds`` certified grasps in ``cell`` (the scene's
    object at a pose among its boxes, :func:`plan.planner.scene_cell`), distinct by at least
    ``min_angle_deg`` of palm approach: ({"found", "candidates", "stats"} (the search's reject
    counts), their contacts (found, 5, 3) object frame, thumb..little)."""
    from datagen.seed_search import find_seeds

    dg = params.get("datagen", {})
    found, tried = find_seeds(cell, n_seeds, max_rounds=int(dg.get("seed_rounds", 90)),
                              min_seed_angle_deg=min_angle_deg)
    contacts = np.stack([cell.pts[np.asarray(acc[0])] for acc in found]) if found else np.zeros((0, 5, 3))
    return ({"found": len(found), "candidates": int(tried),
             "stats": {k: int(v) for k, v in sorted(cell.stats.items())}}, contacts)


def dataset_grasps_of(folder, object_id: str, scale, context: str | None = None) -> np.ndarray:
    """Contacts (n, 5, 3), object frame, thumb..little, of every grasp in the datagen folder of
    ``object_id`` at the per-axis ``scale`` (3,) (and in ``context`` if given): where the scene
    holds a training object at a training scale, these are conditions the generator was fitted
    on, known to complete in their own contexts. PregraspError naming the folder if none."""
    from datagen.dataset import load_dataset

    ds = load_dataset(folder)
    keep = (ds.object_id == object_id) & np.all(np.abs(ds.scale - np.asarray(scale, float)) < 1e-6, axis=1)
    if context is not None:
        keep &= ds.context_id == context
    if not keep.any():
        at = f"{object_id} at scale {list(map(float, scale))}" + ("" if context is None else f" in {context}")
        raise PregraspError(f"the dataset holds no grasp of {at}", path=folder, field="--conditions-from")
    return ds.contacts[keep]


CERTIFIED_MIN_ANGLE_DEG = 15.0
"""Palm approaches of the certified grasps a probe takes conditions from differ by at least this:
half the seed search's 30 degrees, since at a tight pose it finds few grasps, and the conditions
are there to test the generator, not to seed a walk."""


def certified_contacts(grasps: np.ndarray, mode: str) -> np.ndarray:
    """Conditions (n, 2, 3), object frame, thumb then index, from certified grasps (n, 5, 3): the
    invalid token for the finger ``mode`` does not give."""
    out = np.array(grasps[:, :2], float)
    active = np.array(MODE_ACTIVE[mode])
    out[:, ~active] = INVALID_TOKEN
    return out


def condition_scores(scene, sf, conds: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(n,) the planner's score (``sf``, a :class:`plan.score_function.ScoreFunction` with its
    prior) of conditions (n, 2, 3) in context with the object at ``pose`` (4, 4), or NaN
    without a score function."""
    if sf is None or len(conds) == 0:
        return np.full(len(conds), np.nan)
    feat = sf.features(sf.cloud(scene.obj.points, pose, scene.box_poses, scene.box_half_extents)[None])[0]
    return sf.scores(feat, np.asarray(conds, float).reshape(len(conds), 6), poses=pose)


def probe_pose(scene, models, probe: ProbePose, params: dict, conditions: int, completions: int, seed: int,
               progress=None, seed_search: bool = True, mode: str = "both", source: str = "exposed",
               score=None, dataset_grasps: np.ndarray | None = None) -> dict:
    """One probe pose's figures: the conditions (thumb-index pairs, or single contacts of the
    finger ``mode`` gives; ``source`` :data:`CONDITION_SOURCES`: ``conditions`` sampled on the
    exposed surface, or the given fingers of up to ``conditions`` grasps the seed search
    certifies at the pose, or of up to ``conditions`` of ``dataset_grasps`` (n, 5, 3) object frame,
    drawn without replacement: :func:`dataset_grasps_of`, or the ``conditions`` exposed ones
    ``score`` ranks highest of :data:`TOP_SCORED_POOL` times as many), completions checked and
    feasible, the share of conditions with at least one feasible completion, the best
    condition's r_suc, the first failed test per infeasible completion, the moved object's
    overlap with the environment, and (with
    ``seed_search``, always with ``certified``) what :func:`grasps_exist` finds there;
    ``per_condition`` lists each condition's contacts (object frame, m), r_suc and its ``score``
    (``score``, a :class:`plan.score_function.ScoreFunction`, in context at the pose; None
    without one)."""
    from plan.planner import complete_at, scene_cell

    if source not in CONDITION_SOURCES:
        raise PregraspError(f"expected one of {', '.join(CONDITION_SOURCES)}, got {source!r}",
                            field="--conditions-from")
    if mode not in PROBE_MODES:
        raise PregraspError(f"expected one of {', '.join(PROBE_MODES)}, got {mode!r}", field="--mode")

    T = probe.pose(scene.object_pose)
    # one cell (surface samples, collision scene) for every condition at this pose and for the
    # seed search: the check's surface samples come from its seed, and a contact on an edge can
    # land on the neighbouring face under another sample set, so all conditions see one surface
    cell = scene_cell(scene, T, seed, params)
    pts, nrm = cell.pts, cell.nrm
    reach = float(models.reach[0, 1]) if models.reach is not None else FALLBACK_REACH_M
    rng = np.random.default_rng(seed)
    exist, s_in = None, None
    if source == "certified":
        exist, grasps = grasps_exist(cell, params, conditions, CERTIFIED_MIN_ANGLE_DEG)
        P = certified_contacts(grasps, mode)
    elif source == "top_scored":
        if score is None:
            raise PregraspError("conditions the score ranks highest need a score function", field="--conditions-from")
        pool = exposed_contacts(pts, nrm, T, scene.boxes, int(conditions) * TOP_SCORED_POOL, reach, rng, mode)
        s_pool = condition_scores(scene, score, pool, T)
        top = np.argsort(-s_pool, kind="stable")[:int(conditions)]
        P, s_in = pool[top], s_pool[top]
    elif source == "dataset":
        if dataset_grasps is None or len(dataset_grasps) == 0:
            raise PregraspError("no dataset grasps given for conditions from the dataset", field="--conditions-from")
        pick = rng.choice(len(dataset_grasps), size=min(int(conditions), len(dataset_grasps)), replace=False)
        P = certified_contacts(np.asarray(dataset_grasps, float)[np.sort(pick)], mode)
    else:
        P = exposed_contacts(pts, nrm, T, scene.boxes, conditions, reach, rng, mode)
    if s_in is None:
        s_in = condition_scores(scene, score, P, T)
    active = np.array(MODE_ACTIVE[mode])
    fails: Counter = Counter()
    rates = []
    restarts = int(params["plan"]["check_restarts"])
    for k, c in enumerate(P):
        _, _, feas, _, why = complete_at(scene, models, c, active, T, completions, seed, params, restarts, cell)
        rates.append(float(feas.mean()))
        fails.update(why)
        if progress:
            progress(k, len(P))
    rates = np.asarray(rates)
    if exist is None and seed_search:
        exist = grasps_exist(cell, params)[0]
    return {"label": probe.label, "mode": mode, "conditions_from": source, "translation_m": list(probe.translation_m),
            "rotation_deg": list(probe.rotation_deg), "pivot_m": None if probe.pivot_m is None else list(probe.pivot_m),
            "environment_overlap_m": round(environment_overlap_m(scene, T), 5), "conditions": int(len(P)),
            "completions_checked": int(len(P) * completions), "feasible": int(round(rates.sum() * completions)),
            "feasible_rate": float(rates.mean()) if len(rates) else 0.0,
            "conditions_with_a_feasible_completion": float((rates > 0).mean()) if len(rates) else 0.0,
            "best_condition_r_suc": float(rates.max()) if len(rates) else 0.0, "failures": dict(sorted(fails.items())),
            "mean_score": {"completing": _mean_or_none(s_in[rates > 0]),
                           "not_completing": _mean_or_none(s_in[rates == 0])},
            "seed_search": exist,
            "per_condition": [{"thumb_obj_m": [round(float(v), 5) for v in c[0]] if active[0] else None,
                               "index_obj_m": [round(float(v), 5) for v in c[1]] if active[1] else None,
                               "r_suc": float(r), "score": None if np.isnan(v) else round(float(v), 4)}
                              for c, r, v in zip(P, rates, s_in)]}


def _mean_or_none(v: np.ndarray) -> float | None:
    v = v[~np.isnan(v)]
    return round(float(v.mean()), 4) if len(v) else None


def render_probe(scene, row: dict, path) -> Path:
    """A picture of one probe pose (a row of :func:`probe_pose`): the object's graph mesh at the
    probe pose (and its start pose as a faint outline), the scene's boxes, and each condition's
    contacts coloured by its r_suc (0 dark, 1 yellow; a pair joined by a line); PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from plan.scene_figure import cube_limits, draw_boxes, save_with_colourbar

    probe = ProbePose(row["label"], tuple(row["translation_m"]), tuple(row["rotation_deg"]),
                      None if row["pivot_m"] is None else tuple(row["pivot_m"]))
    T0 = scene.object_pose
    T = probe.pose(T0)
    faces = scene.triangles
    tri, tri0 = faces @ T[:3, :3].T + T[:3, 3], faces @ T0[:3, :3].T + T0[:3, 3]
    fig = plt.figure(figsize=(6.4, 5.2))
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(tri, facecolors=(0.75, 0.75, 0.8, 0.35), edgecolors="0.4", linewidths=0.2))
    ax.add_collection3d(Line3DCollection([t[[0, 1, 2, 0]] for t in tri0], colors=(0.6, 0.6, 0.6, 0.25),
                                         linewidths=0.3))
    draw_boxes(ax, scene.boxes)
    cmap = plt.get_cmap("viridis")
    for cond in row["per_condition"]:
        pts = [np.asarray(cond[k]) @ T[:3, :3].T + T[:3, 3] for k in ("thumb_obj_m", "index_obj_m") if cond[k]]
        colour = cmap(float(cond["r_suc"]))
        ax.scatter(*np.array(pts).T, color=colour, s=18, depthshade=False)
        if len(pts) == 2:
            ax.plot(*np.array(pts).T, color=colour, linewidth=0.8)
    cube_limits(ax, np.concatenate([tri.reshape(-1, 3), tri0.reshape(-1, 3)]), 0.1)
    src = SOURCE_TITLES[row.get("conditions_from", "exposed")]
    ax.set_title(f"{scene.manifest.id} {row['label']} ({row['mode']}{src}): {row['feasible']} of "
                 f"{row['completions_checked']} completions feasible\n"
                 "contacts coloured by their r_suc; faint: the start pose", fontsize=9)
    return save_with_colourbar(fig, ax, cmap, "r_suc", path)


__all__ = ["CONDITION_SOURCES", "PROBE_MODES", "TOP_SCORED_POOL", "ProbePose", "certified_contacts",
           "condition_scores", "dataset_grasps_of", "environment_overlap_m", "exposed_contacts", "exposed_pairs",
           "grasps_exist", "probe_pose", "render_probe"]
