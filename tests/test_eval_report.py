"""The evaluation report and the run viewer on hand-made plan runs: report.md with its PNGs, a
self-contained report.html (balanced tags, the table rows, embedded decodable PNGs, nothing
external), plots that cope with NA, and a Rerun recording holding the expected entities; the
experiments report (every experiment's table with the difference to the paper, its plots, the
hardware and wall-time section) and the MCAP hand joint trajectories against motion.npz."""

from __future__ import annotations

import base64
import json
import os
import struct
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from pregrasp.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
PNG_SIG = b"\x89PNG\r\n\x1a\n"
VOID = {"meta", "img", "br", "hr", "link", "input", "source", "col", "area", "base", "wbr"}
T_STEPS = 24


def _trajectory(n: int = T_STEPS) -> dict:
    """A two-stage rollout: the object slides 5 cm along x while the index pushes it."""
    pose = np.tile(np.eye(4), (n, 1, 1))
    pose[:, 0, 3] = np.linspace(0.0, 0.05, n)
    pose[:, 2, 3] = 0.05
    tips = np.stack([pose[:, :3, 3] + [-0.12, 0.0, 0.02], pose[:, :3, 3] + [0.12, 0.0, 0.02]], axis=1)
    targets = tips.copy()
    targets[: n // 2, 0] = np.nan  # thumb detached in the first stage
    active = np.ones((n, 2), bool)
    active[: n // 2, 0] = False
    forces = np.where(active[..., None], [0.0, 0.0, 1.5], 0.0)
    stage = (np.arange(n) >= n // 2).astype(np.int64)
    return {"object_pose": pose, "tips": tips, "targets": targets, "active": active, "forces": forces,
            "stage": stage, "stage_boundaries": np.array([0, n // 2]), "path_nodes": np.array([[3, 7], [3, 9]]),
            "final_contacts": np.array([[0.1, 0.0, 0.0], [100.0, 100.0, 100.0]]), "hand_q": np.full(28, np.nan)}


def _metrics(scene: str, seed: int, success: bool, r_suc: float, n_path: int, wall: float) -> dict:
    return {"scenario": scene, "seed": seed, "success": success, "r_suc": r_suc, "n_path": n_path,
            "wall_time_s": wall, "profile": "smoke", "lift": None,
            "certification": {"certified": success, "max_penetration_fingertip_object_m": 0.0,
                              "max_penetration_object_environment_m": 0.0}}


@pytest.fixture
def runs(tmp_path) -> Path:
    """plate: two successful runs; ruler: one failed run (NA); food_container: failed, no trajectory."""
    root = tmp_path / "plan"
    for m, traj in [(_metrics("plate", 0, True, 0.8, 1, 40.0), True), (_metrics("plate", 1, True, 0.6, 3, 60.0), True),
                    (_metrics("ruler", 0, False, 0.0, 10, 90.0), True),
                    (_metrics("food_container", 0, False, 0.0, 10, 30.0), False)]:
        d = root / m["scenario"] / f"seed{m['seed']}"
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps(m))
        if traj:
            np.savez(d / "trajectory.npz", **_trajectory())
    return root


class _Checker(HTMLParser):
    """Collects tags, checks that every non-void tag closes in order, counts table rows."""

    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.imgs, self.tables, self.rows, self.th = [], [], [], 0, [], 0
        self.refs, self.text = [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.refs += [v for k, v in attrs if k in ("src", "href") and v]
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag in ("script", "link", "iframe"):
            self.errors.append(f"external-capable tag <{tag}>")
        if tag == "table":
            self.tables += 1
            self.rows.append(0)
        if tag == "tr" and "tbody" in self.stack:
            self.rows[-1] += 1
        if tag == "th":
            self.th += 1
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data.startswith(PNG_SIG) and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_report_writes_html_with_embedded_plots(runs, tmp_path):
    out = tmp_path / "report"
    assert main(["eval", "report", "--runs", str(runs), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    for name in ("r_suc", "n_path", "runtime"):
        assert f"![{name}]({name}.png)" in md
        w, h = _png_size((out / f"{name}.png").read_bytes())
        assert 400 < w < 3000 and 200 < h < 2000
    doc = (out / "report.html").read_text()
    p = _Checker()
    p.feed(doc)
    p.close()
    assert not p.errors and p.stack == [], (p.errors, p.stack)
    assert p.tables == 1 and p.rows == [3] and p.th == 13  # food_container, plate, ruler
    assert len(p.imgs) == 3
    for src in p.imgs:
        head, b64 = src.split(",", 1)
        assert head == "data:image/png;base64"
        data = base64.b64decode(b64, validate=True)
        assert data.startswith(PNG_SIG) and len(data) > 5_000
    assert not [r for r in p.refs if not r.startswith("data:")]
    assert "http://" not in doc and "https://" not in doc
    text = " ".join(p.text)
    assert "planning wall time 220.0 s in all" in text and "machine:" in text
    assert "0.700 (0.141)" in text  # plate r_suc over its two runs


def test_markdown_converter_escapes_and_keeps_rows(tmp_path):
    from eval.report_html import markdown_to_html, write_html
    from pregrasp.errors import StageError

    md = "## a < b\n\nsome `x<y` and **bold**\n\n| k | v |\n|---|---|\n| 1 | <2> |\n| 3 |\n\n- one\n- two"
    html = markdown_to_html(md)
    assert "<h2>a &lt; b</h2>" in html and "<code>x&lt;y</code>" in html and "<strong>bold</strong>" in html
    assert html.count("<tr>") == 3 and "<td>&lt;2&gt;</td>" in html and "<td>3</td><td></td>" in html
    assert html.count("<li>") == 2
    with pytest.raises(StageError, match="not found"):
        write_html(tmp_path, "t", [{"title": "s", "markdown": "", "images": ["missing.png"]}])
    # a remote image stays alt text: nothing external sneaks in through the Markdown
    assert "http" not in markdown_to_html("![logo](https://example.org/x.png)", tmp_path)


def test_plots_cope_with_na(tmp_path):
    from eval.plots import grouped_bars, grouped_bars_figure, main_plots, pyplot

    series = {"ours": [None, (0.5, 0.1), None], "paper": [0.4, None, 0.9]}
    fig = grouped_bars_figure(["a", "b", "c"], series, title="t", ylabel="y", ylim=(0.0, 1.0))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.texts] == ["NA", "NA", "NA"]  # one label per NA cell, none elsewhere
    hatched = [b for b in ax.patches if b.get_hatch()]
    solid = [b for b in ax.patches if not b.get_hatch()]
    assert len(hatched) == 3 and all(0 < b.get_height() < 0.1 for b in hatched)  # a stub, not a value
    assert sorted(round(b.get_height(), 6) for b in solid) == [0.4, 0.5, 0.9]
    pyplot().close(fig)
    fig = grouped_bars_figure(["in paper", "not in paper"], {"paper": [0.3, float("nan")]}, title="t", ylabel="y")
    assert not fig.axes[0].texts and len(fig.axes[0].patches) == 1  # a cell the reference lacks: nothing
    pyplot().close(fig)
    p = grouped_bars(tmp_path / "na.png", ["a", "b", "c"], {"ours": [None, (0.5, 0.1), None], "paper": [0.4, None, 0.9],
                                                             "all_na": [None, None, None]}, title="t", ylabel="y")
    assert _png_size(p.read_bytes())[0] > 400
    p = grouped_bars(tmp_path / "empty.png", ["a"], {"ours": [None]}, title="t", ylabel="y")
    assert p.read_bytes().startswith(PNG_SIG)
    failed = {"plate": [_metrics("plate", s, False, 0.0, 10, 50.0) for s in range(3)]}
    assert [q.name for q in main_plots(failed, tmp_path)] == ["r_suc.png", "n_path.png", "runtime.png"]
    with pytest.raises(ValueError, match="2 values for 3 groups"):
        grouped_bars(tmp_path / "bad.png", ["a", "b", "c"], {"ours": [1.0, 2.0]}, title="t", ylabel="y")


def test_report_without_matplotlib_is_one_line(runs, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main(["eval", "report", "--runs", str(runs), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'.[report]'" in err
    assert not (tmp_path / "r").exists()


def _entities(path: Path) -> dict[str, int]:
    """Entity path -> rows on the step timeline (0 for static-only entities) of an .rrd file."""
    import warnings

    import rerun as rr

    rec = rr.dataframe.load_recording(str(path))
    paths = sorted({c.entity_path for c in rec.schema().component_columns()})
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # static-only entities have no rows on the timeline
        for e in paths:
            out[e] = rec.view(index="step", contents=e).select().read_all().num_rows
    return out


def test_view_writes_recording_with_scene_and_paths(runs):
    pytest.importorskip("rerun")
    run = runs / "plate" / "seed0"
    assert main(["view", str(run), "--params", str(ROOT / "params.yaml")]) == 0
    rrd = run / "run.rrd"
    assert rrd.stat().st_size > 10_000
    ents = _entities(rrd)
    for static in ("/world/boxes", "/world/object/mesh", "/world/tip_paths", "/world/target_paths",
                   "/world/stage_starts", "/world/object/final_contacts"):
        assert static in ents, static
    for e in ("/world/object", "/world/tips", "/world/targets", "/world/forces", "/plots/active/thumb",
              "/plots/stage"):
        assert ents[e] == T_STEPS, (e, ents.get(e))
    assert ents["/events"] == 2  # one line per stage boundary
    assert not any(e.startswith("/world/hand") for e in ents)  # no feasible completion: no hand


def test_view_draws_hand_from_motion_file(runs, hand, tmp_path):
    pytest.importorskip("rerun")
    import rerun as rr

    from eval.rerun_log import SceneGeometry, hand_motion, log_run

    run = runs / "ruler" / "seed0"
    q = np.tile(hand.meta.lower_np * 0.5 + hand.meta.upper_np * 0.5, (4, 1))
    np.savez(run / "motion.npz", hand_q=q, hand_frames=np.array([0, 5, 10, 23]))
    with np.load(run / "trajectory.npz") as z:
        traj = dict(z)
    motion = hand_motion(traj, run)
    assert motion is not None and motion[0].shape == (4, 28)
    geom = SceneGeometry(box_poses=np.eye(4)[None], box_half_extents=np.array([[0.5, 0.5, 0.05]]), box_names=["table"],
                         points=np.random.default_rng(0).normal(size=(50, 3)) * 0.05)
    out = tmp_path / "hand.rrd"
    rec = rr.RecordingStream("pregrasp-test")
    rec.save(out)
    log_run(rec, {"scenario": "ruler", "seed": 0}, traj, geom, motion, hand.kinematics)
    rec.flush(blocking=True)
    rec.disconnect()
    ents = _entities(out)
    assert ents["/world/hand/joints"] == 4 and ents["/world/hand/tips"] == 4 and "/world/object/points" in ents


def test_view_without_trajectory_is_one_line(runs, capsys):
    assert main(["view", str(runs / "food_container" / "seed0")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no trajectory.npz" in err


# --- the experiments report (pregrasp eval tables) ------------------------------------------------

TIMINGS = {"graph": 1.0, "mppi": 10.0, "completion": 0.5, "motion": 2.0}
MOTION = {"order": "reverse", "frames": 6, "max_palm_angle_change_deg": 12.0, "joint_velocity_rms": 0.25,
          "failed_frames": 1, "max_tip_error_m": 0.002}


def _exp_run(root: Path, exp: str, cell: str, scene: str, seed: int, success: bool, r_suc: float, n_path: int,
             **kw) -> dict:
    m = _metrics(scene, seed, success, r_suc, n_path, 20.0) | {
        "experiment": exp, "cell": cell, "timings_s": TIMINGS, "profile": "paper", "overrides": {}} | kw
    d = root / exp / cell / f"seed{seed}"
    d.mkdir(parents=True)
    (d / "metrics.json").write_text(json.dumps(m))
    return m


def _hand_motion(F: int = 6, seed: int = 0) -> dict:
    """motion.npz arrays as the motion module writes them (F frames, 28 joints)."""
    g = np.random.default_rng(seed)
    return {"hand_frames": np.array([0, 4, 5, 9, 15, 23][:F]), "hand_q": g.normal(size=(F, 28)),
            "tolerance_level": np.array([0, 0, 1, 2, 0, 4][:F]), "keyframe": np.array([1, 0, 1, 0, 0, 1][:F], bool),
            "tip_error": g.random((F, 5)) * 1e-3}


def build_experiments(root: Path) -> Path:
    """Hand-made runs of all five experiments under ``root``; NA cells in each, two runs with a
    motion.npz, and a run_summary.json for ``main`` only (elapsed 123.4 s)."""
    for s, r in enumerate([0.5, 0.6, 0.4]):
        _exp_run(root, "main", "bookshelf", "bookshelf", s, True, r, s + 1)
    for s in range(2):
        _exp_run(root, "main", "ruler", "ruler", s, False, 0.0, 10)
    np.savez(root / "main" / "bookshelf" / "seed0" / "motion.npz", **_hand_motion(6, 0))
    np.savez(root / "main" / "bookshelf" / "seed0" / "trajectory.npz", **_trajectory())
    np.savez(root / "main" / "ruler" / "seed1" / "motion.npz", **_hand_motion(4, 1))
    (root / "main" / "run_summary.json").write_text(json.dumps({"elapsed_s_total": 123.4, "workers": 2}))
    half = {"overrides": {"object_scale": [1.0, 0.5, 1.0]}}
    _exp_run(root, "scale", "bookshelf-1x1x1", "bookshelf", 0, True, 0.5, 2)
    _exp_run(root, "scale", "bookshelf-1x0.5x1", "bookshelf", 0, False, 0.0, 10, **half)
    _exp_run(root, "scale", "keyboard-1x0.5x1", "keyboard", 0, True, 0.9, 1, **half)
    _exp_run(root, "ablation", "plate-full", "plate", 0, True, 0.8, 1)
    _exp_run(root, "ablation", "plate-no_shape", "plate", 0, True, 0.3, 4, score_variant="no_shape")
    _exp_run(root, "ablation", "food_container-no_pretrain", "food_container", 0, False, 0.0, 10,
             score_variant="no_pretrain")
    _exp_run(root, "ik_order", "bookshelf-reverse", "bookshelf", 0, True, 0.5, 1, motion=MOTION)
    _exp_run(root, "ik_order", "bookshelf-reverse", "bookshelf", 1, True, 0.5, 1,
             motion=MOTION | {"max_palm_angle_change_deg": 16.0})
    _exp_run(root, "ik_order", "bookshelf-forward", "bookshelf", 0, True, 0.5, 1,
             motion=MOTION | {"order": "forward", "max_palm_angle_change_deg": 90.0})
    _exp_run(root, "ik_order", "ruler-reverse", "ruler", 0, False, 0.0, 10,  # no motion figures: NA
             overrides={"motion": {"order": "reverse", "enabled": True}})
    _exp_run(root, "baseline", "bookshelf", "bookshelf", 0, False, 0.0, 1)
    _exp_run(root, "baseline", "plate", "plate", 0, True, 0.2, 1)
    return root


def test_tables_report_html_plots_timing_and_hand_joints(tmp_path):
    pytest.importorskip("mcap")
    from eval.mcap_log import read_hand_trajectories, read_metrics

    exp = build_experiments(tmp_path / "exp")
    out = tmp_path / "report"
    assert main(["eval", "tables", "--experiments-dir", str(exp), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    pngs = {"main": ["r_suc", "n_path", "runtime"], "scale": ["r_suc", "n_path"], "ablation": ["r_suc"],
            "ik_order": ["palm_angle", "joint_velocity", "failed_frames"], "baseline": ["r_suc"]}
    for e, stems in pngs.items():
        stems = stems + ["path_ends"]  # every experiment
        for s in stems:
            assert f"![{s}]({e}/{s}.png)" in md
            assert _png_size((out / e / f"{s}.png").read_bytes())[0] > 400
    secs = json.loads((out / "sections.json").read_text())
    assert [s["title"] for s in secs][0] == "Hardware and wall time"
    assert sum(len(s["images"]) for s in secs) == 15
    doc = (out / "report.html").read_text()
    p = _Checker()
    p.feed(doc)
    p.close()
    assert not p.errors and p.stack == [], (p.errors, p.stack)
    assert p.tables == 11 and len(p.imgs) == 15  # timing; per experiment its table and where the paths end
    for src in p.imgs:
        head, b64 = src.split(",", 1)
        assert head == "data:image/png;base64" and base64.b64decode(b64, validate=True).startswith(PNG_SIG)
    assert not [r for r in p.refs if not r.startswith("data:")] and "http://" not in doc and "https://" not in doc
    text = " ".join(p.text)
    # the main table: bookshelf ours 0.5 vs paper 0.917; N_path 2 vs 1.667; ruler failed every run
    assert ("| bookshelf | 3 | 3 | 0.500 (0.100) | 0.917 (0.058) | -0.417 | 2.000 (1.000) | 1.667 (1.155) | "
            "+0.333 |") in md
    assert "| ruler | 2 | 0 | NA | 0.817 (0.144) | NA | NA |" in md
    # timing: main from its run summary, the others without one; stages summed over runs
    hw = f"{os.cpu_count()} CPUs"
    assert hw in text and "Python 3." in text
    assert "| main | 5 | 2 | 123.4 | 100.0 | 5.0 | 50.0 | 2.5 | 10.0 |" in md
    assert "| scale | 3 | - | - | 60.0 | 3.0 | 30.0 | 1.5 | 6.0 |" in md
    # no whole-run figure from overlapping runs' times: only what the runner timed, and who is missing
    assert "whole run: not recorded in full: the runner timed 123.4 s; `ablation`, `baseline`" in md
    assert "| **all** | 17 | - | - | 340.0 |" in md
    # the hand joints: one message per frame, exactly the motion.npz rows, the metrics untouched
    hands = read_hand_trajectories(out / "main.mcap")
    assert sorted(hands) == ["/bookshelf/seed0", "/ruler/seed1"]
    for prefix, seed, F in (("/bookshelf/seed0", 0, 6), ("/ruler/seed1", 1, 4)):
        q = hands[prefix]
        assert q.shape == (F, 28) and q.dtype == np.float64 and np.array_equal(q, _hand_motion(F, seed)["hand_q"])
    assert len(read_metrics(out / "main.mcap")) == 5 and read_hand_trajectories(out / "scale.mcap") == {}


def test_mcap_hand_joint_messages(tmp_path):
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    from eval.mcap_log import read_hand_trajectories, write_experiment
    from pregrasp.errors import StageError

    mo = _hand_motion()
    np.savez(tmp_path / "motion.npz", **mo)
    with np.load(tmp_path / "motion.npz") as z:
        motion = dict(z)
    runs = [_metrics("plate", 3, True, 0.5, 1, 1.0) | {"cell": "plate-full"}, _metrics("ruler", 0, False, 0, 1, 1.0)]
    names = [f"j{k}" for k in range(28)]
    p = write_experiment(tmp_path / "x.mcap", runs, {}, [None, None], dt=0.01, motions=[motion, None],
                         joint_names=names)
    assert np.array_equal(read_hand_trajectories(p)["/plate-full/seed3"], mo["hand_q"])
    with open(p, "rb") as f:
        msgs = [(s.name, c.topic, m.log_time, json.loads(m.data)) for s, c, m in make_reader(f).iter_messages()
                if c.topic.endswith("hand_joints")]
    assert {(s, t) for s, t, _, _ in msgs} == {("pregrasp.HandJoints", "/plate-full/seed3/hand_joints")}
    d = msgs[3][3]
    assert (d["frame"], d["step"], d["tolerance_level"], d["keyframe"]) == (3, 9, 2, False)
    assert d["time"] == pytest.approx(0.09) and msgs[3][2] == 90_000_000 and d["joint_names"] == names
    with pytest.raises(StageError, match="27 joint names"):
        write_experiment(tmp_path / "y.mcap", runs[:1], {}, motions=[motion], joint_names=names[:27])


def test_experiment_plots_values_and_na(tmp_path, monkeypatch):
    """What each experiment's plots draw: ours and the paper's per cell, None (the hatched NA stub)
    where every run failed or the paper reports failure, NaN (no bar) where the paper has nothing;
    experiments whose every run failed still plot."""
    import eval.experiment_plots as ep
    from eval.aggregate import load_experiment_runs

    drawn = {}
    real = ep.grouped_bars

    def spy(path, groups, series, **kw):
        drawn[f"{Path(path).parent.name}/{Path(path).stem}"] = series
        return real(path, groups, series, **kw)

    monkeypatch.setattr(ep, "grouped_bars", spy)
    exp = build_experiments(tmp_path / "exp")
    runs = {e: load_experiment_runs(exp / e) for e in ("main", "scale", "ablation", "ik_order", "baseline")}
    for e in ("scale", "ablation", "ik_order", "baseline"):
        assert all(p.is_file() for p in ep.experiment_plots(e, runs[e], runs, tmp_path / e))
    s = drawn["scale/r_suc"]  # bookshelf [1,0.5,1], bookshelf [1,1,1], keyboard [1,0.5,1] (cell-name order)
    assert s["ours"] == [None, (0.5, 0.0), (0.9, 0.0)] and s["paper"] == [None, (0.917, 0.058), (0.816, 0.104)]
    a = drawn["ablation/r_suc"]  # food_container no_pretrain, plate full, plate no_shape
    assert a["ours"] == [None, (0.8, 0.0), (0.3, 0.0)] and a["paper"][:2] == [None, (0.8, 0.05)]
    assert np.isnan(a["paper"][2])
    ik = drawn["ik_order/palm_angle"]
    assert list(ik) == ["reverse", "forward"] and ik["reverse"][1] is None and ik["forward"][0] == (90.0, 0.0)
    assert ik["reverse"][0] == pytest.approx((14.0, 2.828427), abs=1e-6)
    b = drawn["baseline/r_suc"]  # bookshelf, plate
    assert b["baseline (ours)"] == [None, (0.2, 0.0)] and b["pregrasp (ours, main)"][0] == (0.5, pytest.approx(0.1))
    assert np.isnan(b["pregrasp (ours, main)"][1])
    for e in ("scale", "ablation", "ik_order", "baseline"):  # every run failed, no motion figures
        rs = [r | {"success": False, "motion": None} for r in runs[e]]
        pngs = ep.experiment_plots(e, rs, {}, tmp_path / "na" / e)
        assert pngs and all(p.read_bytes().startswith(PNG_SIG) for p in pngs)
        assert all(v is None for k, series in drawn.items() if k.startswith(e) for n, vals in series.items()
                   if "paper" not in n and "main" not in n for v in vals)
