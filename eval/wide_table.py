"""The layout of the paper's Tables 2 and 3: one row per setting, and per scene a group of
columns r_suc and N_path, ours beside the paper's and their difference (ours minus paper,
means), plus our successes / runs. Ours is mean (std) over the successful runs
(:func:`eval.aggregate.aggregate`), ``*`` when some but not all runs failed within budget (the
paper's mark), ``NA`` when every run failed."""

from __future__ import annotations

from collections.abc import Callable

from eval.aggregate import DIFF_NOTE, aggregate, fmt, fmt_diff

PaperCell = tuple[tuple[float, float], tuple[float, float]] | None


def ours(runs: list[dict]) -> tuple[str, str, str]:
    """(r_suc, N_path, successes/runs) of one cell's runs as table text; ``-`` for no runs."""
    if not runs:
        return "-", "-", "0/0"
    a = aggregate(runs)
    star = "*" if 0 < a["successes"] < a["runs"] else ""
    return fmt(a["r_suc"]) + star, fmt(a["n_path"]) + star, f"{a['successes']}/{a['runs']}"


def paper_text(entry: PaperCell, known: bool, star: bool = False) -> tuple[str, str]:
    """The paper's (r_suc, N_path): ``-`` where it reports nothing, ``NA`` where it reports failure."""
    if not known:
        return "-", "-"
    if entry is None:
        return "NA", "NA"
    s = "*" if star else ""
    return fmt(entry[0]) + s, fmt(entry[1]) + s


def diffs(runs: list[dict], entry: PaperCell, known: bool) -> tuple[str, str]:
    """(r_suc, N_path) differences, ours minus the paper (:func:`eval.aggregate.fmt_diff`)."""
    a = aggregate(runs) if runs else {"r_suc": None, "n_path": None}
    return tuple(fmt_diff(a[k], entry and entry[i], have_ours=bool(runs), have_paper=known)
                 for i, k in enumerate(("r_suc", "n_path")))


def wide_table(first: str, rows: list, row_label: Callable, columns: list[str], cell_runs: Callable,
               paper: Callable) -> str:
    """Markdown: ``first`` heads the row labels; ``cell_runs(row, col)`` gives the runs of a cell,
    ``paper(row, col)`` its paper entry as ``(PaperCell, known, star)`` (``known`` False: the
    paper reports nothing there; ``star``: the paper's occasional-failure mark)."""
    head = [first]
    for c in columns:
        head += [f"{c} r_suc (ours)", f"{c} r_suc (paper)", f"{c} r_suc diff", f"{c} N_path (ours)",
                 f"{c} N_path (paper)", f"{c} N_path diff", f"{c} ok/runs"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [row_label(r)]
        for c in columns:
            runs = cell_runs(r, c)
            r_suc, n_path, ok = ours(runs)
            entry, known, star = paper(r, c)
            pr, pn = paper_text(entry, known, star)
            dr, dn = diffs(runs, entry, known)
            cells += [r_suc, pr, dr, n_path, pn, dn, ok]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" + DIFF_NOTE
