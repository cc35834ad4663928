"""Paper Table 3 beside ours: score-function variant x scene."""

from __future__ import annotations

from eval.aggregate import group
from eval.paper_numbers import TABLE3
from eval.wide_table import wide_table

VARIANT_LABELS = {"full": "Ours (full)", "no_sdf": "No SDF", "no_shape": "No shape", "no_pretrain": "No pretrain"}


def ablation_table(runs: list[dict]) -> str:
    """Markdown; variants and scenes in the order the runs first show them."""
    cells = group(runs, lambda m: (m.get("score_variant", "full"), m["scenario"]))
    rows = list(dict.fromkeys(v for v, _ in cells))
    scenes = list(dict.fromkeys(c for _, c in cells))
    return wide_table("score variant", rows, lambda v: VARIANT_LABELS.get(v, v), scenes,
                      lambda v, c: cells.get((v, c), []),
                      lambda v, c: (TABLE3.get((c, v)), (c, v) in TABLE3, False))
