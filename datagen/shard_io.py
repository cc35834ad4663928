"""One cell's grasps on disk: a shard of three files in ``<out>/shards/``.

- ``<cell_key>.npz``: the arrays of the :class:`~datagen.grasp_batch.GraspBatch`, all float64
  (shapes below), written by ``np.savez`` (uncompressed; numpy writes every zip member with
  the fixed 1980-01-01 timestamp, so equal arrays give equal bytes).
- ``<cell_key>.json``: deterministic facts of the cell (ids, scale, seed, counts, acceptance
  rate, rejection stats, params hash, format version, and the sha256 of the ``.npz``, which ties
  the two files together: a half-written or replaced shard never reads back as valid).
- ``<cell_key>.timing.json``: wall times of this run; outside any byte-identity promise.

``.npz`` members (n grasps, K environment boxes)::

    scale (3,)                      per-axis object scale
    object_pose (4, 4)              object -> world
    env_box_poses (K, 4, 4)         box -> world
    env_box_half_extents (K, 3)     metres
    contacts (n, 5, 3)              object frame, metres; thumb, index, middle, ring, little
    normals (n, 5, 3)               object frame, outward unit normals
    hand_q (n, 28)                  hand URDF joint order
    wrench_residual (n,)            net wrench / f_min of the certifying forces
    margin (n,)                     dimensionless wrench margin in [0, 1]
    tip_error_m (n,)                largest fingertip-to-contact distance, metres

Written in that order: ``.npz``, then ``.json``, then ``.timing.json``, each atomically.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from datagen.grasp_batch import GraspBatch
from pregrasp.errors import StageError
from pregrasp.io.atomic_write import atomic_path, write_json
from pregrasp.io.content_hash import file_sha256

FORMAT_VERSION = 1
"""Bump when the shard layout or meaning changes; part of every params hash."""

N_FINGERS = 5
NQ = 28
ARRAYS = ("scale", "object_pose", "env_box_poses", "env_box_half_extents", "contacts", "normals", "hand_q",
          "wrench_residual", "margin", "tip_error_m")
PER_GRASP = {"contacts": (N_FINGERS, 3), "normals": (N_FINGERS, 3), "hand_q": (NQ,), "wrench_residual": (),
             "margin": (), "tip_error_m": ()}
"""Per-grasp arrays and their trailing shapes (leading axis: n)."""

UNIT_TOL = 1e-4  # |normal| - 1
POSE_TOL = 1e-6  # last row of a pose
RANGE_TOL = 1e-9  # margin in [0, 1]


def cell_key(object_id: str, context_id: str, scale) -> str:
    """The name of a cell, e.g. ``013_apple__table__s1.000-1.000-1.000`` (scale to 1 mm in 1 m)."""
    s = np.asarray(scale, float).reshape(-1)
    if s.shape != (3,):
        raise StageError(f"a scale has 3 components, got {len(s)}", field="datagen.scales")
    return f"{object_id}__{context_id}__s" + "-".join(f"{v:.3f}" for v in s)


def shard_paths(shards_dir: str | Path, key: str) -> tuple[Path, Path, Path]:
    """(npz, json, timing json) paths of the shard of cell ``key``."""
    d = Path(shards_dir)
    return d / f"{key}.npz", d / f"{key}.json", d / f"{key}.timing.json"


@dataclass(frozen=True)
class Shard:
    """A shard read back: the batch (timings not included) and its ``.json`` record."""

    key: str
    batch: GraspBatch
    meta: dict
    path: Path  # the .npz


def _json_safe(x: Any) -> Any:
    """Plain JSON values from numpy scalars/arrays inside dicts and lists."""
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def _arrays(batch: GraspBatch) -> dict[str, np.ndarray]:
    return {name: np.ascontiguousarray(np.asarray(getattr(batch, name), dtype=np.float64)) for name in ARRAYS}


def validate_arrays(arrays: dict[str, np.ndarray], where: str | Path | None = None) -> int:
    """Check shapes, finiteness and frames; returns n. Raises StageError naming ``where``."""
    def bad(field: str, msg: str):
        return StageError(msg, path=where, field=field)

    for name in ARRAYS:
        if name not in arrays:
            raise bad(name, "missing array")
    expect = {"scale": (3,), "object_pose": (4, 4)}
    for name, shape in expect.items():
        if arrays[name].shape != shape:
            raise bad(name, f"expected shape {shape}, got {arrays[name].shape}")
    k = arrays["env_box_poses"].shape[0] if arrays["env_box_poses"].ndim == 3 else -1
    if arrays["env_box_poses"].shape != (k, 4, 4):
        raise bad("env_box_poses", f"expected shape (K, 4, 4), got {arrays['env_box_poses'].shape}")
    if arrays["env_box_half_extents"].shape != (k, 3):
        raise bad("env_box_half_extents", f"expected shape ({k}, 3), got {arrays['env_box_half_extents'].shape}")
    n = arrays["contacts"].shape[0] if arrays["contacts"].ndim else -1
    for name, tail in PER_GRASP.items():
        if arrays[name].shape != (n, *tail):
            raise bad(name, f"expected shape {(n, *tail)} (n={n} grasps), got {arrays[name].shape}")
    for name in ARRAYS:
        if not np.all(np.isfinite(arrays[name])):
            raise bad(name, "contains NaN or inf")
    for name, T in (("object_pose", arrays["object_pose"][None]), ("env_box_poses", arrays["env_box_poses"])):
        if len(T) and not np.allclose(T[:, 3], [0.0, 0.0, 0.0, 1.0], atol=POSE_TOL):
            raise bad(name, "last row of a pose is not [0, 0, 0, 1]")
        R = T[:, :3, :3]
        if len(T) and not np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-5):
            raise bad(name, "rotation part of a pose is not orthonormal")
    if np.any(arrays["scale"] <= 0):
        raise bad("scale", f"scale components must be positive, got {arrays['scale'].tolist()}")
    if np.any(arrays["env_box_half_extents"] < 0):
        raise bad("env_box_half_extents", "negative half extent")
    if n and not np.allclose(np.linalg.norm(arrays["normals"], axis=-1), 1.0, atol=UNIT_TOL):
        raise bad("normals", "normals are not unit vectors")
    if n and (arrays["margin"].min() < -RANGE_TOL or arrays["margin"].max() > 1 + RANGE_TOL):
        raise bad("margin", "margin outside [0, 1]")
    if n and (arrays["tip_error_m"].min() < 0 or arrays["wrench_residual"].min() < 0):
        raise bad("tip_error_m" if arrays["tip_error_m"].min() < 0 else "wrench_residual", "negative value")
    return n


def _counts(batch: GraspBatch, n: int, where: Path) -> dict:
    c = {}
    for name in ("attempted", "accepted", "seeds_found"):
        v = getattr(batch, name)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise StageError(f"expected a non-negative int, got {v!r}", path=where, field=name)
        c[name] = int(v)
    if c["accepted"] != n:
        raise StageError(f"accepted={c['accepted']} but the batch holds {n} grasps", path=where, field="accepted")
    if c["attempted"] < c["accepted"]:
        raise StageError(f"attempted={c['attempted']} < accepted={c['accepted']}", path=where, field="attempted")
    return c


def write_shard(shards_dir: str | Path, batch: GraspBatch, *, seed: int, params_hash: str,
                extra: dict | None = None) -> dict:
    """Validate ``batch`` and write its shard; returns the ``.json`` record.

    ``extra``: further deterministic facts for the record (e.g. n_target). Raises StageError
    (naming the shard and the field) if the batch is malformed; nothing is written then.
    """
    key = cell_key(batch.object_id, batch.context_id, batch.scale)
    npz, meta_path, timing_path = shard_paths(shards_dir, key)
    arrays = _arrays(batch)
    n = validate_arrays(arrays, npz)
    counts = _counts(batch, n, npz)
    with atomic_path(npz) as tmp:
        with open(tmp, "wb") as f:  # a file object, so np.savez does not append ".npz" to the temp name
            np.savez(f, **arrays)
    meta = {
        "format_version": FORMAT_VERSION,
        "cell_key": key,
        "object_id": str(batch.object_id),
        "context_id": str(batch.context_id),
        "scale": [float(v) for v in arrays["scale"]],
        "seed": int(seed),
        "params_hash": str(params_hash),
        "n_grasps": n,
        "n_env_boxes": int(arrays["env_box_poses"].shape[0]),
        **counts,
        "acceptance_rate": round(counts["accepted"] / counts["attempted"], 6) if counts["attempted"] else 0.0,
        "stats": _json_safe(dict(batch.stats or {})),
        "npz_sha256": file_sha256(npz),
        **_json_safe(dict(extra or {})),
    }
    write_json(meta_path, meta)
    write_json(timing_path, {"cell_key": key, "timings_s": _json_safe(dict(batch.timings_s or {}))})
    return meta


def _split(path: Path) -> tuple[Path, str]:
    name = path.name
    for suffix in (".timing.json", ".npz", ".json"):
        if name.endswith(suffix):
            return path.parent, name[: -len(suffix)]
    return path.parent, name


def read_json_record(path: Path, need: dict[str, type | tuple], what: str = "",
                     format_version: int | None = FORMAT_VERSION) -> dict:
    """A JSON object from ``path`` holding at least the fields of ``need`` (name -> type; a bool
    never passes for a number) in ``format_version`` (default this module's :data:`FORMAT_VERSION`;
    None: not checked); StageError naming the file and field otherwise. ``what`` prefixes the
    messages ("shard record ")."""
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StageError(f"{what}not valid JSON ({type(exc).__name__})", path=path) from None
    if not isinstance(rec, dict):
        raise StageError(f"{what}expected a JSON object", path=path)
    for field, typ in need.items():
        value = rec.get(field)
        if not isinstance(value, typ) or (isinstance(value, bool) and typ is not bool):
            raise StageError("missing or of the wrong type", path=path, field=field)
    if format_version is not None and rec.get("format_version") != format_version:
        raise StageError(f"format version {rec.get('format_version')}, this code reads {format_version}",
                         path=path, field="format_version")
    return rec


def read_shard_meta(path: str | Path) -> dict:
    """The ``.json`` record of a shard (given its .npz, .json or key path), parsed and checked."""
    folder, key = _split(Path(path))
    npz, meta_path, _ = shard_paths(folder, key)
    if not meta_path.is_file():
        raise StageError("shard record missing (incomplete shard)", path=meta_path)
    meta = read_json_record(meta_path, {
        "format_version": int, "cell_key": str, "object_id": str, "context_id": str, "scale": list, "seed": int,
        "params_hash": str, "n_grasps": int, "attempted": int, "accepted": int, "seeds_found": int,
        "npz_sha256": str, "stats": dict}, what="shard record ")
    if meta["cell_key"] != key:
        raise StageError(f"record is of cell '{meta['cell_key']}', not '{key}'", path=meta_path, field="cell_key")
    return meta


def read_shard(path: str | Path) -> Shard:
    """Read and validate a shard (``path``: its .npz, its .json, or ``shards/<cell_key>``).

    Raises StageError naming the file if the shard is incomplete, corrupt, or inconsistent.
    """
    folder, key = _split(Path(path))
    npz, meta_path, _ = shard_paths(folder, key)
    meta = read_shard_meta(meta_path)
    if not npz.is_file():
        raise StageError("shard arrays missing (incomplete shard)", path=npz)
    if file_sha256(npz) != meta["npz_sha256"]:
        raise StageError(f"content does not match its record {meta_path.name} (corrupt or partly written)",
                         path=npz)
    try:
        with np.load(npz, allow_pickle=False) as z:
            arrays = {name: np.asarray(z[name]) for name in z.files}
    except Exception as exc:  # any unreadable zip/npy is one error for the user
        raise StageError(f"not a readable .npz ({type(exc).__name__}: {exc})", path=npz) from None
    for name, a in arrays.items():
        if a.dtype != np.float64:
            raise StageError(f"expected float64, got {a.dtype}", path=npz, field=name)
    n = validate_arrays(arrays, npz)
    if n != meta["n_grasps"] or meta["accepted"] != n:
        raise StageError(f"holds {n} grasps but its record says {meta['n_grasps']}", path=npz, field="n_grasps")
    if cell_key(meta["object_id"], meta["context_id"], arrays["scale"]) != key:
        raise StageError("arrays and record disagree on the cell", path=npz, field="scale")
    batch = GraspBatch(object_id=meta["object_id"], context_id=meta["context_id"],
                       **{name: arrays[name] for name in ARRAYS},
                       attempted=meta["attempted"], accepted=meta["accepted"], seeds_found=meta["seeds_found"],
                       stats=meta["stats"])
    return Shard(key=key, batch=batch, meta=meta, path=npz)
