"""The ``datagen`` pipeline stage: plan cells, generate the missing ones in parallel, write shards.

A cell is one (object, context, scale) of ``params['datagen']``: objects x contexts x scales.
Each cell gets its own seed, a hash of the root seed and the cell key, so its grasps do not
depend on the order of the cells or on the executor backend. Contexts run one after the other in
``SEED_ORDER``; a cell first tries, as seeds, the grasps of the same object and scale from the
contexts already done (and searches its own only when none passes), so it depends on exactly
those shards, whose array hashes its record names. The table cells of the seed-library objects
(``datagen.seed_library``) go before all others: a cell that finds no seed in its own object's
earlier contexts tries their grasps, turned and stretched onto its object
(:mod:`datagen.seed_library`), before its own search; its record names those shards too.

Resume: a cell whose shard is on disk, reads back valid, and was made with the same params hash,
seed, object manifest and seed sources is not recomputed. Each worker writes its shard as soon as its cell is
done, so an interrupted run keeps every finished cell. A failing cell does not stop the others;
the stage writes ``dataset.json`` for the cells it has and then raises StageError naming the
failed ones.

The params hash covers everything that changes a cell's content: the ``datagen`` section without
its lists of objects, contexts and scales (those choose cells, they do not change one), the
``processing`` section, the shard format version, and ``GENERATOR_VERSION`` of the generator's
module if it defines one. It does not depend on the profile's name.
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.dataset import MANIFEST_NAME, SHARDS_DIR, dataset_manifest, write_dataset_manifest
from datagen.grasp_batch import GraspBatch
from datagen.shard_io import FORMAT_VERSION, cell_key, read_shard, shard_paths, write_shard
from pregrasp.errors import ManifestError, StageError, UnknownNameError
from pregrasp.executor import Failure, make_executor
from pregrasp.io.content_hash import file_sha256, params_hash
from pregrasp.manifest.object_registry import ObjectRegistry

CELL_LISTS = ("objects", "contexts", "scales")
"""``datagen`` keys that choose cells and so are left out of the params hash."""


@dataclass(frozen=True)
class Cell:
    """One planned (object, context, scale) cell and its derived seed."""

    key: str
    object_id: str
    context_id: str
    scale: tuple[float, float, float]
    seed: int
    manifest_sha256: str  # of the object's manifest file


def cell_seed(root_seed: int, key: str) -> int:
    """A 63-bit seed from the root seed and the cell key alone."""
    digest = hashlib.sha256(f"pregrasp-datagen/{int(root_seed)}/{key}".encode()).digest()
    return int.from_bytes(digest[:8], "little") & (2**63 - 1)


def datagen_params_hash(params: dict, generator_version: str | None = None) -> str:
    """Hash of everything in ``params`` that changes a cell's content (see the module docstring)."""
    dg = {k: v for k, v in (params.get("datagen") or {}).items() if k not in CELL_LISTS}
    return params_hash({"format_version": FORMAT_VERSION, "datagen": dg, "processing": params.get("processing"),
                        "generator_version": generator_version})


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_datagen(dg, path) -> None:
    def bad(field: str, msg: str) -> ManifestError:
        return ManifestError(msg, path=path, field=f"datagen.{field}")

    if not isinstance(dg, dict):
        raise ManifestError("expected a 'datagen' mapping", path=path, field="datagen")
    if not _is_int(dg.get("seed")):
        raise bad("seed", f"expected an integer, got {dg.get('seed')!r}")
    for k in ("mu", "f_min_N"):
        if not _is_num(dg.get(k)) or dg[k] <= 0:
            raise bad(k, f"expected a positive number, got {dg.get(k)!r}")
    for k in ("grasps_per_cell", "max_attempts_per_cell"):
        if not _is_int(dg.get(k)) or dg[k] <= 0:
            raise bad(k, f"expected a positive integer, got {dg.get(k)!r}")
    ctx = dg.get("contexts")
    if not isinstance(ctx, list) or not ctx or not all(isinstance(c, str) for c in ctx):
        raise bad("contexts", f"expected a non-empty list of context names, got {ctx!r}")
    scales = dg.get("scales")
    if not isinstance(scales, list) or not scales:
        raise bad("scales", f"expected a non-empty list of [sx, sy, sz], got {scales!r}")
    for i, s in enumerate(scales):
        if not isinstance(s, list) or len(s) != 3 or not all(_is_num(v) and v > 0 for v in s):
            raise bad(f"scales[{i}]", f"expected three positive numbers, got {s!r}")
    objs = dg.get("objects", "all")
    if objs != "all" and (not isinstance(objs, list) or not objs or not all(isinstance(o, str) for o in objs)):
        raise bad("objects", f"expected 'all' or a non-empty list of object ids, got {objs!r}")
    from datagen.cell import CONTACT_RULES

    if dg.get("contact_rule", "distance") not in CONTACT_RULES:
        raise bad("contact_rule", f"expected one of {', '.join(CONTACT_RULES)}, got {dg.get('contact_rule')!r}")
    lib = dg.get("seed_library")
    if lib is not None:
        if not isinstance(lib, dict):
            raise bad("seed_library", f"expected a mapping with 'objects' and 'context', got {lib!r}")
        lo = lib.get("objects", [])
        if not isinstance(lo, list) or not all(isinstance(o, str) for o in lo):
            raise bad("seed_library.objects", f"expected a list of object ids, got {lo!r}")
        if not isinstance(lib.get("context", "table"), str):
            raise bad("seed_library.context", f"expected a context name, got {lib.get('context')!r}")
        if not _is_int(lib.get("seeds", 3)) or lib.get("seeds", 3) < 1:
            raise bad("seed_library.seeds", f"expected a positive integer, got {lib.get('seeds')!r}")


def plan_cells(params: dict, manifests_root: Path | None = None, params_path: str | Path | None = None
               ) -> list[Cell]:
    """The cells of ``params['datagen']`` in plan order (objects, then contexts, then scales).

    Raises ManifestError / UnknownNameError (naming ``params_path`` and the field) for bad values,
    unknown objects or contexts, and duplicate cells.
    """
    from datagen.contexts import CONTEXTS

    dg = params.get("datagen")
    _check_datagen(dg, params_path)
    reg = ObjectRegistry(manifests_root)
    objs = dg.get("objects", "all")
    ids = reg.ids() if objs == "all" else list(objs)
    for oid in ids:
        if oid not in reg.ids():
            raise UnknownNameError("object", oid, reg.ids(), path=params_path, field="datagen.objects")
    for c in dg["contexts"]:
        if c not in CONTEXTS:
            raise UnknownNameError("context", c, CONTEXTS, path=params_path, field="datagen.contexts")
    # a library object must exist; one the plan leaves out (a run of a few objects) is simply not
    # in the library, and each cell's record names the library shards it was given
    lib = dg.get("seed_library") or {}
    for oid in lib.get("objects", []):
        if oid not in reg.ids():
            raise UnknownNameError("seed-library object", oid, reg.ids(), path=params_path,
                                   field="datagen.seed_library.objects")
    if lib.get("objects") and lib.get("context", "table") not in CONTEXTS:
        raise UnknownNameError("seed-library context", lib["context"], CONTEXTS, path=params_path,
                               field="datagen.seed_library.context")
    cells: list[Cell] = []
    seen: set[str] = set()
    for oid in ids:
        sha = file_sha256(reg.path(oid))
        for ctx in dg["contexts"]:
            for s in dg["scales"]:
                key = cell_key(oid, ctx, s)
                if key in seen:
                    raise ManifestError(f"duplicate cell '{key}' (repeated object, context or scale)",
                                        path=params_path, field="datagen")
                seen.add(key)
                cells.append(Cell(key, oid, ctx, tuple(float(v) for v in s), cell_seed(dg["seed"], key), sha))
    return cells


SEED_ORDER = ("table", "edge", "shelf", "wall", "slot", "lying_edge", "lying")
"""Contexts in the order the stage computes them: a cell takes its seeds from the cells of the
same object and scale in the contexts before its own (see :mod:`datagen.generation`); the table
goes first, then the most confined upright contexts, then the lying ones (last, so that adding
them leaves every upright cell as it was). Contexts not listed come after all of these."""


def _context_rank(context_id: str) -> int:
    return SEED_ORDER.index(context_id) if context_id in SEED_ORDER else len(SEED_ORDER)


def is_library_cell(cell: Cell, dg: dict) -> bool:
    """Whether ``cell`` is one of the seed library's (its object listed, in the library's context)."""
    lib = dg.get("seed_library") or {}
    return cell.object_id in lib.get("objects", []) and cell.context_id == lib.get("context", "table")


def _rank(cell: Cell, dg: dict) -> int:
    """The pass a cell runs in: library cells first, then the contexts in ``SEED_ORDER``."""
    return -1 if is_library_cell(cell, dg) else _context_rank(cell.context_id)


def seed_source_keys(cell: Cell, plan: list[Cell], dg: dict | None = None) -> list[str]:
    """Keys of the planned cells ``cell`` takes seeds from (same object and scale, earlier pass)."""
    dg = dg or {}
    r = _rank(cell, dg)
    return [c.key for c in plan if c.object_id == cell.object_id and c.scale == cell.scale
            and _rank(c, dg) < r]


def library_source_keys(cell: Cell, plan: list[Cell], dg: dict) -> list[str]:
    """Keys of the seed library's cells that ``cell`` may map grasps from (none for a library cell)."""
    if is_library_cell(cell, dg):
        return []
    return [c.key for c in plan if is_library_cell(c, dg)]


def _seed_source(keys: list[str], have: dict) -> list[dict] | None:
    """What a dependent cell records of its sources: each source cell holding grasps and the
    sha256 of its arrays (a regenerated source makes the dependent stale), or None."""
    src = [{"cell": k, "npz_sha256": have[k]["npz_sha256"]} for k in keys if k in have and have[k]["n_grasps"] > 0]
    return src or None


class SeedGrasps:
    """Grasps of several shards concatenated: object-frame ``contacts`` (n, 5, 3), ``hand_q``
    (n, nq) and per-grasp ``object_pose`` (n, 4, 4)."""

    def __init__(self, batches):
        self.contacts = np.concatenate([b.contacts for b in batches])
        self.hand_q = np.concatenate([b.hand_q for b in batches])
        self.object_pose = np.concatenate([np.broadcast_to(b.object_pose, (len(b.contacts), 4, 4))
                                           for b in batches])


def _accepts(fn: Callable, name: str) -> bool:
    """Whether a generator takes the keyword ``name`` (a user's own generator need not)."""
    import inspect

    ps = inspect.signature(fn).parameters
    return name in ps or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in ps.values())


def _read_sources(shards_dir: str, refs: list[dict], who: str = "a cell") -> list:
    """The batches of the source shards ``refs`` (read for ``who``); StageError when one no
    longer has its recorded hash."""
    batches = []
    for ref in refs:
        src = read_shard(Path(shards_dir) / ref["cell"])
        if src.meta["npz_sha256"] != ref["npz_sha256"]:
            raise StageError(f"{who}: its seed source {src.key} changed while the stage ran")
        batches.append(src.batch)
    return batches


@functools.lru_cache(maxsize=2)
def _library(refs: tuple, shards_dir: str, manifests_root: str, processing: str):
    """The seed library of the library shards ``refs`` ((cell key, npz sha256) pairs), their
    objects' bounding boxes from the processed meshes. Every non-library cell of a run gets the
    same library, so a worker process builds it once (0.1 s per build on the paper profile's 27
    library shards: 46 CPU-seconds over its 460 other cells, 10 s of the stage's 9 min); the key
    holds the shards' hashes, so a changed shard is read afresh."""
    from datagen.seed_library import SeedLibrary, bounding_box
    from pregrasp.geometry.processed_object import ProcessingConfig, process_object

    batches = _read_sources(shards_dir, [{"cell": k, "npz_sha256": h} for k, h in refs], "the seed library")
    batches = [b for b in batches if len(b)]
    if not batches:
        return None
    reg = ObjectRegistry(Path(manifests_root) if manifests_root else None)
    cfg = ProcessingConfig.from_dict(json.loads(processing))
    boxes = [bounding_box(process_object(reg.get(b.object_id), b.scale, cfg,
                                         manifest_path=reg.path(b.object_id)).vertices) for b in batches]
    return SeedLibrary(np.concatenate([b.contacts for b in batches]), np.concatenate([b.normals for b in batches]),
                       np.concatenate([b.hand_q for b in batches]),
                       np.concatenate([np.broadcast_to(b.object_pose, (len(b), 4, 4)) for b in batches]),
                       np.concatenate([np.tile(c, (len(b), 1)) for b, (c, _) in zip(batches, boxes)]),
                       np.concatenate([np.tile(e, (len(b), 1)) for b, (_, e) in zip(batches, boxes)]))


@dataclass(frozen=True)
class _CellJob:
    cell: Cell
    params: dict
    params_hash: str
    shards_dir: str
    manifests_root: str
    generate: Callable
    seed_source: list[dict] | None = None
    library_source: list[dict] | None = None


def _run_cell(job: _CellJob) -> dict:
    """Worker: generate one cell and write its shard; returns the shard's record."""
    c, dg = job.cell, job.params["datagen"]
    t = time.perf_counter()
    kw = {}
    if job.seed_source is not None:
        kw["seed_grasps"] = SeedGrasps(_read_sources(job.shards_dir, job.seed_source, f"cell {c.key}"))
    if job.library_source is not None:
        refs = tuple((r["cell"], r["npz_sha256"]) for r in job.library_source)
        kw["library"] = _library(refs, job.shards_dir, job.manifests_root,
                                 json.dumps(job.params.get("processing"), sort_keys=True))
    batch = job.generate(c.object_id, c.context_id, c.scale, dg["grasps_per_cell"], dg["max_attempts_per_cell"],
                         c.seed, job.params, job.manifests_root, **kw)
    if not isinstance(batch, GraspBatch):
        raise StageError(f"cell {c.key}: the generator returned {type(batch).__name__}, not a GraspBatch")
    got = (batch.object_id, batch.context_id)
    if got != (c.object_id, c.context_id) or cell_key(*got, batch.scale) != c.key:
        raise StageError(f"cell {c.key}: the generator returned a batch of cell {cell_key(*got, batch.scale)}")
    batch.timings_s = {**dict(batch.timings_s or {}), "cell_wall_s": round(time.perf_counter() - t, 6)}
    return write_shard(job.shards_dir, batch, seed=c.seed, params_hash=job.params_hash,
                       extra={"n_target": dg["grasps_per_cell"], "max_attempts": dg["max_attempts_per_cell"],
                              "object_manifest_sha256": c.manifest_sha256, "seed_source": job.seed_source,
                              "library_source": job.library_source})


def _current_shard(shards_dir: Path, cell: Cell, phash: str, seed_source: list[dict] | None = None,
                   library_source: list[dict] | None = None) -> dict | None:
    """The record of ``cell``'s shard if it is on disk, valid, and made with these inputs
    (including the same seed and library sources, see :func:`_seed_source`)."""
    npz, meta, _ = shard_paths(shards_dir, cell.key)
    if not meta.exists():
        return None
    try:
        s = read_shard(npz)
    except StageError:
        return None
    m = s.meta
    if (m["params_hash"], m["seed"], m.get("object_manifest_sha256")) != (phash, cell.seed, cell.manifest_sha256):
        return None
    if m.get("seed_source") != seed_source or m.get("library_source") != library_source:
        return None
    return m


def _default_generate() -> Callable:
    try:
        from datagen.generation import generate_cell
    except ImportError as exc:
        raise StageError(f"cannot import the grasp generator datagen.generation.generate_cell: {exc}") from None
    return generate_cell


def _generator_version(fn: Callable) -> str | None:
    v = getattr(sys.modules.get(getattr(fn, "__module__", "") or ""), "GENERATOR_VERSION", None)
    return None if v is None else str(v)


def run_datagen(params: dict, out: Path, generate: Callable | None = None, manifests_root: Path | None = None, *,
                cells: list[str] | None = None, params_path: str | Path | None = None) -> dict:
    """Run the stage into ``out``; returns a summary.

    ``generate``: a module-level (picklable) callable with the signature of
    ``datagen.generation.generate_cell``, used instead of it. ``cells``: compute only these
    cell keys (the others are left as they are). ``params_path``: named in error messages.

    Summary keys: ``done``, ``skipped`` (resumed), ``failed`` ({key: one-line error}),
    ``not_selected`` (lists of cell keys), ``cells_planned``, ``grasps`` (in dataset.json),
    ``manifest`` (its path), ``params_hash``, ``wall_s``. Raises StageError after writing
    dataset.json if any cell failed; nothing is written if the params are bad.
    """
    from pregrasp.hand.hand_model import hand_paths

    t0 = time.perf_counter()
    out = Path(out)
    plan = plan_cells(params, manifests_root, params_path)
    keys = [c.key for c in plan]
    if cells is not None:
        for k in cells:
            if k not in keys:
                raise UnknownNameError("cell", k, keys, field="--cells")
    selected = set(keys if cells is None else cells)
    gen = generate or _default_generate()
    phash = datagen_params_hash(params, _generator_version(gen))
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / SHARDS_DIR).mkdir(exist_ok=True)
    except OSError as exc:
        raise StageError(f"cannot create the output folder ({exc.strerror or exc})", path=out) from None
    shards_dir = out / SHARDS_DIR
    root = str(ObjectRegistry(manifests_root).folder.parent)
    # the library's cells, then one pass per context in SEED_ORDER: each cell may take seeds from
    # the passes before its own
    dg = params["datagen"]
    use_sources = _accepts(gen, "seed_grasps")  # a user's own generator may not take seeds
    use_library = _accepts(gen, "library")
    sources = {c.key: seed_source_keys(c, plan, dg) if use_sources else [] for c in plan}
    lib_sources = {c.key: library_source_keys(c, plan, dg) if use_library else [] for c in plan}
    have: dict[str, dict] = {}
    failed: dict[str, str] = {}
    todo: list[Cell] = []
    executor = make_executor(params.get("executor"))
    for rank in sorted({_rank(c, dg) for c in plan}):
        cells_now = [c for c in plan if _rank(c, dg) == rank]
        src = {c.key: _seed_source(sources[c.key], have) for c in cells_now}
        lib = {c.key: _seed_source(lib_sources[c.key], have) for c in cells_now}
        for c in cells_now:
            if (m := _current_shard(shards_dir, c, phash, src[c.key], lib[c.key])) is not None:
                have[c.key] = m
        now = [c for c in cells_now if c.key in selected and c.key not in have]
        todo += now
        jobs = [_CellJob(c, params, phash, str(shards_dir), root, gen, src[c.key], lib[c.key]) for c in now]
        if jobs:
            (out / MANIFEST_NAME).unlink(missing_ok=True)  # no manifest describes a run that is not finished
        ctx = "seed library" if rank < 0 else "/".join(sorted({c.context_id for c in now}))
        for job, r in zip(jobs, executor.map(_run_cell, jobs, desc=f"datagen cells ({ctx})")):
            if isinstance(r, Failure):
                failed[job.cell.key] = r.error
            else:
                have[job.cell.key] = r
    metas = [have[k] for k in keys if k in have]
    manifest = dataset_manifest(metas, planned=keys, failed=failed, params=params, params_hash=phash,
                                hand_urdf=str(hand_paths()[0]))
    path = write_dataset_manifest(out, manifest)
    summary = {
        "profile": params.get("profile"),
        "out": str(out),
        "cells_planned": len(plan),
        "done": [k for k in keys if k in {c.key for c in todo} and k not in failed],  # plan order
        "skipped": [k for k in keys if k in selected and k in have and k not in {c.key for c in todo}],
        "failed": failed,
        "not_selected": [k for k in keys if k not in selected],
        "grasps": manifest["totals"]["grasps"],
        "manifest": str(path),
        "params_hash": phash,
        "wall_s": round(time.perf_counter() - t0, 3),
    }
    if failed:
        lines = "; ".join(f"{k}: {e}" for k, e in failed.items())
        raise StageError(f"{len(failed)} of {len(todo)} cells failed: {lines} (the other cells' shards and "
                         f"{path} were written)")
    return summary


__all__ = ["Cell", "cell_seed", "datagen_params_hash", "plan_cells", "run_datagen"]
