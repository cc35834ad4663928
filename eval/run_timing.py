"""Where and how long the experiments ran: the hardware, and per experiment the wall time split
by planning stage.

``OUT/<experiment>/run_summary.json`` is what ``pregrasp eval run`` records of each invocation
(:func:`run_record`): ``started`` / ``finished`` (ISO 8601, UTC), ``elapsed_s`` (real time of
the invocation, seconds), ``computed`` / ``resumed`` / ``failed`` run counts, the executor's
``backend`` and ``workers``, and the ``hardware`` it ran on. A resumed experiment keeps the
earlier invocations under ``invocations`` (oldest first, this one last) and their sum as
``elapsed_s_total``: the experiment's real wall time over every invocation that finished (an
interrupted invocation writes nothing, so its time is not counted).

The report's timing table gives per experiment the sum of the runs' ``wall_time_s`` and of each
``timings_s`` key (graph, mppi, completion, replay, motion, ... whatever the runs carry; seconds), and
the runner's ``elapsed_s_total`` where recorded. The whole run's wall time is the sum over
experiments of the elapsed time, or of the runs' wall time where no elapsed time is recorded.
"""

from __future__ import annotations

import json
import os
import platform
from datetime import datetime, timezone
from pathlib import Path

STAGE_ORDER = ["graph", "mppi", "completion", "replay", "lift", "motion"]  # known timings_s keys first, then the rest
RUN_SUMMARY = "run_summary.json"


def _cpu_model() -> str:
    """The processor's name: ``platform.processor()``, else Linux's ``model name``, else ''."""
    name = platform.processor()
    if name and name != platform.machine():
        return name
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return name or ""


def hardware() -> dict:
    """This machine: ``machine`` (architecture), ``processor``, ``cpu_count`` (``os.cpu_count()``,
    logical CPUs), ``system`` and ``python``."""
    return {"machine": platform.machine(), "processor": _cpu_model(), "cpu_count": os.cpu_count(),
            "system": f"{platform.system()} {platform.release()}", "python": platform.python_version()}


def hardware_text(hw: dict) -> str:
    """One line, e.g. ``x86_64, Intel(R) Xeon(R) ..., 2 CPUs, Linux 6.1, Python 3.11.9``."""
    return (f"{hw.get('machine') or '?'}, {hw.get('processor') or 'unknown processor'}, "
            f"{hw.get('cpu_count') or '?'} CPUs, {hw.get('system') or '?'}, Python {hw.get('python') or '?'}")


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def read_run_summary(exp_dir: str | Path) -> dict | None:
    """``exp_dir/run_summary.json``, or None when absent or unreadable."""
    try:
        d = json.loads((Path(exp_dir) / RUN_SUMMARY).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return d if isinstance(d, dict) else None


def run_record(experiment: str, started: str, elapsed_s: float, computed: int, resumed: int, failed: int,
               backend: str, workers: int | None, previous: dict | None, reused: int = 0) -> dict:
    """The ``run_summary.json`` of an invocation (module doc); ``previous``: the file's earlier
    content, whose invocations are kept."""
    this = {"started": started, "finished": now_iso(), "elapsed_s": round(float(elapsed_s), 3), "computed": computed,
            "reused": reused, "resumed": resumed, "failed": failed, "backend": backend, "workers": workers,
            "hardware": hardware()}
    before = list((previous or {}).get("invocations") or [])
    invocations = before + [this]
    return {"experiment": experiment, **this, "invocations": invocations,
            "elapsed_s_total": round(sum(float(i.get("elapsed_s") or 0.0) for i in invocations), 3)}


def stage_keys(runs: list[dict]) -> list[str]:
    """The ``timings_s`` keys the runs carry: the known stages in pipeline order, then the rest."""
    keys = {k for r in runs for k in (r.get("timings_s") or {})}
    return [k for k in STAGE_ORDER if k in keys] + sorted(keys - set(STAGE_ORDER))


def experiment_timing(runs: list[dict], summary: dict | None) -> dict:
    """``runs``, ``wall_s`` (sum of the runs' wall time), ``stages_s`` (key -> sum over runs),
    ``elapsed_s`` (the runner's total, None when not recorded), ``workers``, ``hardware``."""
    stages = {k: sum(float((r.get("timings_s") or {}).get(k) or 0.0) for r in runs) for k in stage_keys(runs)}
    s = summary or {}
    elapsed = s.get("elapsed_s_total", s.get("elapsed_s"))
    inv = [i for i in (s.get("invocations") or [s]) if "computed" in i]
    made = sum(int(i["computed"]) + int(i.get("reused") or 0) for i in inv)
    if elapsed is not None and inv and made < len(runs):
        elapsed = None  # some runs were made by invocations that left no record: the elapsed time is partial
    return {"runs": len(runs), "wall_s": sum(float(r.get("wall_time_s") or 0.0) for r in runs), "stages_s": stages,
            "elapsed_s": None if elapsed is None else float(elapsed), "workers": s.get("workers"),
            "hardware": s.get("hardware")}


def timing_markdown(runs: dict[str, list[dict]], summaries: dict[str, dict | None]) -> str:
    """The report's hardware lines and timing table (module doc), experiments in ``runs`` order."""
    t = {n: experiment_timing(rs, summaries.get(n)) for n, rs in runs.items()}
    keys = stage_keys([r for rs in runs.values() for r in rs])
    here = hardware_text(hardware())
    ran_on: dict[str, list[str]] = {}
    for n, x in t.items():
        if x["hardware"]:
            ran_on.setdefault(hardware_text(x["hardware"]), []).append(n)
    lines = [f"- report rendered on: {here}"]
    for hw, names in ran_on.items():
        lines.append(f"- runs of {', '.join(f'`{n}`' for n in names)} computed on: {hw}")
    measured = all(x["elapsed_s"] is not None for x in t.values())
    if measured:
        whole = sum(x["elapsed_s"] for x in t.values())
        lines.append(f"- whole run: **{whole:.1f} s** ({whole / 3600:.2f} h) of wall time, the runner's elapsed time")
    else:  # a sum of overlapping (and reused) runs' times is no wall time: say what is known
        missing = [n for n, x in t.items() if x["elapsed_s"] is None]
        known = sum(x["elapsed_s"] for x in t.values() if x["elapsed_s"] is not None)
        whole = known
        lines.append(f"- whole run: not recorded in full: the runner timed {known:.1f} s; "
                     f"{', '.join(f'`{n}`' for n in missing)} ran (at least partly) without a record of their "
                     "elapsed time, see the sum of their runs' wall time below (worker time, overlapping)")
    head = ["experiment", "runs", "workers", "elapsed s (runner)", "sum of runs' wall s"] + [f"{k} s" for k in keys]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n, x in t.items():
        el = "-" if x["elapsed_s"] is None else f"{x['elapsed_s']:.1f}"
        st = [f"{x['stages_s'][k]:.1f}" if k in x["stages_s"] else "-" for k in keys]
        rows.append("| " + " | ".join([n, str(x["runs"]), str(x["workers"] or "-"), el, f"{x['wall_s']:.1f}"] + st)
                    + " |")
    tot = [sum(x["stages_s"].get(k, 0.0) for x in t.values()) for k in keys]
    rows.append("| " + " | ".join(["**all**", str(sum(x["runs"] for x in t.values())), "-",
                                   f"{whole:.1f}" if measured else "-",  # a partial sum would mislead
                                   f"{sum(x['wall_s'] for x in t.values()):.1f}"] + [f"{v:.1f}" for v in tot]) + " |")
    note = ("Stage columns: the sum over runs of each run's `timings_s`; a run's wall time also holds what no "
            "stage timer covers. With several workers the runs overlap, so their sum exceeds the elapsed time.")
    return "\n".join(lines) + "\n\n" + "\n".join(rows) + "\n\n" + note + "\n"


__all__ = ["experiment_timing", "hardware", "hardware_text", "read_run_summary", "run_record", "timing_markdown"]
