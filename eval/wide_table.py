"""The layout of the paper's Tables 2 and 3: one row per setting, and per scene a group of
columns r_suc and N_path, ours beside the paper's, plus our successes / runs. Ours is
mean (std) over the successful runs (:func:`eval.aggregate.aggregate`), ``*`` when some but not
all runs failed within budget (the paper's mark), ``NA`` when every run failed."""

from __future__ import annotations

from collections.abc import Callable

from eval.aggregate import aggregate, fmt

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


def wide_table(first: str, rows: list, row_label: Callable, columns: list[str], cell_runs: Callable,
               paper: Callable) -> str:
    """Markdown: ``first`` heads the row labels; ``cell_runs(row, col)`` gives the runs of a cell,
    ``paper(row, col)`` its (r_suc, N_path) text from the paper."""
    head = [first]
    for c in columns:
        head += [f"{c} r_suc (ours)", f"{c} r_suc (paper)", f"{c} N_path (ours)", f"{c} N_path (paper)",
                 f"{c} ok/runs"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [row_label(r)]
        for c in columns:
            r_suc, n_path, ok = ours(cell_runs(r, c))
            pr, pn = paper(r, c)
            cells += [r_suc, pr, n_path, pn, ok]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
