"""Print the score variants' held-out metrics before and after a retrain, side by side.

``python -m train.compare_metrics PREVIOUS.json CURRENT.json`` (a missing previous file prints
the current metrics alone)."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def table(prev: dict | None, cur: dict) -> str:
    rows = ["variant      | metric   | previous | current", "-------------|----------|----------|--------"]
    for v, m in cur.get("variants", {}).items():
        for k in ("mse", "spearman", "roc_auc"):
            old = (prev or {}).get("variants", {}).get(v, {}).get(k, "-")
            rows.append(f"{v:<12} | {k:<8} | {old!s:>8} | {m.get(k)!s:>7}")
    return "\n".join(rows)


def main(argv: list[str]) -> int:
    prev_p, cur_p = Path(argv[0]), Path(argv[1])
    prev = json.loads(prev_p.read_text()) if prev_p.is_file() else None
    print(table(prev, json.loads(cur_p.read_text())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
