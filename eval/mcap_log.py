"""One MCAP file per experiment: per-run metrics (JSON schema), the tables, and every run's
trajectory with Foxglove schema names, so the file opens in Foxglove.

Topics (all JSON-encoded):

- ``/metrics``: one message per run, the run's ``metrics.json`` (schema ``pregrasp.RunMetrics``);
- ``/tables``: one message per table, ``{"name", "markdown"}`` (schema ``pregrasp.Table``);
- ``/<run>/seed<S>/object``: ``foxglove.FrameTransforms``, world -> object per step;
- ``/<run>/seed<S>/fingertips``: ``foxglove.SceneUpdate``, thumb and index as spheres;
- ``/<run>/seed<S>/hand_joints``: ``pregrasp.HandJoints``, one message per animation frame of the
  run's ``motion.npz`` where it has one: ``frame`` (index), ``step`` (physics step), ``time``
  (simulation seconds, step x dt), ``keyframe``, ``tolerance_level`` (accepted rung of the
  loosening ladder), ``joint_names`` and ``positions`` (nq, the hand URDF's joint order; metres
  for the wrist translation, radians otherwise).

``<run>`` is the experiment cell (``metrics['cell']``) where the run has one, else the scenario.
Log times are simulation times (step x dt) plus one hour per run, so runs do not overlap.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pregrasp.errors import MissingExtraError, StageError
from pregrasp.io.atomic_write import atomic_path

RUN_OFFSET_NS = 3600 * 10**9
_OBJ = {"type": "object"}
SCHEMAS = {
    "pregrasp.RunMetrics": {"type": "object", "properties": {"scenario": {"type": "string"},
                                                            "seed": {"type": "integer"},
                                                            "success": {"type": "boolean"},
                                                            "r_suc": {"type": "number"},
                                                            "n_path": {"type": "integer"}}},
    "pregrasp.Table": {"type": "object", "properties": {"name": {"type": "string"}, "markdown": {"type": "string"}}},
    "pregrasp.HandJoints": {"type": "object", "properties": {
        "frame": {"type": "integer"}, "step": {"type": "integer"}, "time": {"type": "number"},
        "keyframe": {"type": "boolean"}, "tolerance_level": {"type": "integer"},
        "joint_names": {"type": "array", "items": {"type": "string"}},
        "positions": {"type": "array", "items": {"type": "number"}}}},
    "foxglove.FrameTransforms": {"type": "object", "properties": {"transforms": {"type": "array", "items": _OBJ}}},
    "foxglove.SceneUpdate": {"type": "object", "properties": {"deletions": {"type": "array"},
                                                             "entities": {"type": "array", "items": _OBJ}}},
}


def _mcap():
    try:
        from mcap.reader import make_reader
        from mcap.writer import Writer
    except ImportError:
        raise MissingExtraError("mcap", "io") from None
    return Writer, make_reader


def _time(ns: int) -> dict:
    return {"sec": int(ns // 10**9), "nsec": int(ns % 10**9)}


def _pose(T: np.ndarray) -> tuple[dict, dict]:
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    p = T[:3, 3]
    return ({"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            {"x": float(x), "y": float(y), "z": float(z), "w": float(w)})


def run_prefix(m: dict) -> str:
    """The topic prefix of a run's trajectory topics: ``/<cell or scenario>/seed<S>``."""
    return f"/{m.get('cell', m['scenario'])}/seed{m['seed']}"


def write_experiment(path: str | Path, runs: list[dict], tables: dict[str, str],
                     trajectories: list[dict | None] | None = None, dt: float = 1.0 / 250.0,
                     motions: list[dict | None] | None = None, joint_names: list[str] | None = None) -> Path:
    """Write the MCAP atomically. ``trajectories[i]``: the arrays of run i's ``trajectory.npz``
    (``object_pose`` (T, 4, 4), ``tips`` (T, 2, 3)), or None; ``motions[i]``: the arrays of its
    ``motion.npz`` (``hand_frames`` (F,), ``hand_q`` (F, nq), ``tolerance_level`` (F,),
    ``keyframe`` (F,) optional), or None; ``joint_names``: the nq names of ``hand_q``'s columns
    (default ``q0`` ... ``q<nq-1>``)."""
    Writer, _ = _mcap()
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="pregrasp")
        sid = {n: w.register_schema(name=n, encoding="jsonschema", data=json.dumps(s).encode())
               for n, s in SCHEMAS.items()}
        ch_m = w.register_channel(topic="/metrics", message_encoding="json", schema_id=sid["pregrasp.RunMetrics"])
        ch_t = w.register_channel(topic="/tables", message_encoding="json", schema_id=sid["pregrasp.Table"])
        for i, m in enumerate(runs):
            w.add_message(channel_id=ch_m, log_time=i * RUN_OFFSET_NS, publish_time=i * RUN_OFFSET_NS,
                          data=json.dumps(m, sort_keys=True).encode())
        for name, md in tables.items():
            w.add_message(channel_id=ch_t, log_time=0, publish_time=0,
                          data=json.dumps({"name": name, "markdown": md}).encode())
        for i, (m, mo) in enumerate(zip(runs, motions or [])):
            if mo is not None:
                _hand_joints(w, sid["pregrasp.HandJoints"], run_prefix(m), mo, i * RUN_OFFSET_NS, dt, joint_names)
        for i, (m, tr) in enumerate(zip(runs, trajectories or [])):
            if tr is None:
                continue
            base = run_prefix(m)
            ch_o = w.register_channel(topic=f"{base}/object", message_encoding="json",
                                      schema_id=sid["foxglove.FrameTransforms"])
            ch_f = w.register_channel(topic=f"{base}/fingertips", message_encoding="json",
                                      schema_id=sid["foxglove.SceneUpdate"])
            for k, (T, tips) in enumerate(zip(tr["object_pose"], tr["tips"])):
                t = i * RUN_OFFSET_NS + int(round(k * dt * 1e9))
                p, q = _pose(np.asarray(T))
                msg = {"transforms": [{"timestamp": _time(t), "parent_frame_id": "world", "child_frame_id": "object",
                                       "translation": p, "rotation": q}]}
                w.add_message(channel_id=ch_o, log_time=t, publish_time=t, data=json.dumps(msg).encode())
                spheres = [{"pose": {"position": {"x": float(a), "y": float(b), "z": float(c)},
                                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                            "size": {"x": 0.02, "y": 0.02, "z": 0.02},
                            "color": {"r": 1.0 - j, "g": 0.3, "b": float(j), "a": 1.0}}
                           for j, (a, b, c) in enumerate(np.asarray(tips)) if np.isfinite([a, b, c]).all()]
                ent = {"timestamp": _time(t), "frame_id": "world", "id": "fingertips", "lifetime": _time(0),
                       "frame_locked": False, "metadata": [], "arrows": [], "cubes": [], "spheres": spheres,
                       "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": []}
                w.add_message(channel_id=ch_f, log_time=t, publish_time=t,
                              data=json.dumps({"deletions": [], "entities": [ent]}).encode())
        w.finish()
    return path


def _hand_joints(w, schema_id: int, prefix: str, motion: dict, offset_ns: int, dt: float,
                 joint_names: list[str] | None) -> None:
    """The ``<prefix>/hand_joints`` messages of one run's motion arrays (module doc)."""
    q = np.asarray(motion["hand_q"], float)
    steps = np.asarray(motion["hand_frames"]).astype(int)
    levels = np.asarray(motion.get("tolerance_level", np.zeros(len(q), int))).astype(int)
    keys = np.asarray(motion.get("keyframe", np.zeros(len(q), bool))).astype(bool)
    names = list(joint_names) if joint_names is not None else [f"q{j}" for j in range(q.shape[1])]
    if q.ndim != 2 or len(names) != q.shape[1] or not len(steps) == len(levels) == len(keys) == len(q):
        raise StageError(f"motion of {prefix}: hand_q {q.shape} does not match hand_frames ({len(steps)},), "
                         f"tolerance_level ({len(levels)},), keyframe ({len(keys)},) and {len(names)} joint names")
    ch = w.register_channel(topic=f"{prefix}/hand_joints", message_encoding="json", schema_id=schema_id)
    for k in range(len(q)):
        t = offset_ns + int(round(steps[k] * dt * 1e9))
        msg = {"frame": k, "step": int(steps[k]), "time": float(steps[k] * dt), "keyframe": bool(keys[k]),
               "tolerance_level": int(levels[k]), "joint_names": names, "positions": q[k].tolist()}
        w.add_message(channel_id=ch, log_time=t, publish_time=t, data=json.dumps(msg).encode())


def read_metrics(path: str | Path) -> list[dict]:
    """The per-run metrics of an experiment MCAP, in the order they were written."""
    _, make_reader = _mcap()
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return [json.loads(msg.data) for _, _, msg in make_reader(f).iter_messages(topics=["/metrics"])]
    except FileNotFoundError:
        raise StageError("MCAP file not found", path=path) from None


def read_hand_trajectories(path: str | Path) -> dict[str, np.ndarray]:
    """Run topic prefix (``/<run>/seed<S>``) -> its hand joint trajectory (F, nq) float64 from
    the ``pregrasp.HandJoints`` topics, frames in order."""
    _, make_reader = _mcap()
    frames: dict[str, dict[int, list[float]]] = {}
    try:
        with open(path, "rb") as f:
            for schema, channel, msg in make_reader(f).iter_messages():
                if schema is None or schema.name != "pregrasp.HandJoints":
                    continue
                d = json.loads(msg.data)
                frames.setdefault(channel.topic.removesuffix("/hand_joints"), {})[d["frame"]] = d["positions"]
    except FileNotFoundError:
        raise StageError("MCAP file not found", path=path) from None
    return {p: np.asarray([fr[k] for k in sorted(fr)], float) for p, fr in frames.items()}


def read_tables(path: str | Path) -> dict[str, str]:
    """Table name -> its Markdown, from the ``/tables`` topic."""
    _, make_reader = _mcap()
    with open(path, "rb") as f:
        out = {}
        for _, _, msg in make_reader(f).iter_messages(topics=["/tables"]):
            d = json.loads(msg.data)
            out[d["name"]] = d["markdown"]
        return out
