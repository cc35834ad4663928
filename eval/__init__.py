"""Evaluation: per-scenario metrics aggregated over runs, and the paper's tables beside ours."""
