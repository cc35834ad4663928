"""Held-out metrics of a score function: MSE, Spearman rank correlation, ROC-AUC for label > 0.5."""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata, spearmanr


def roc_auc(positive: np.ndarray, score: np.ndarray) -> float | None:
    """Area under the ROC curve (Mann-Whitney form, ties count half); None with one class only."""
    positive = np.asarray(positive, bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    r = rankdata(score)
    return float((r[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def score_metrics(label: np.ndarray, pred: np.ndarray) -> dict:
    label, pred = np.asarray(label, float), np.asarray(pred, float)
    rho = spearmanr(label, pred).statistic if len(label) > 2 and np.ptp(label) > 0 and np.ptp(pred) > 0 else None
    auc = roc_auc(label > 0.5, pred)
    return {"mse": round(float(((label - pred) ** 2).mean()), 6), "spearman": None if rho is None else
            round(float(rho), 4), "roc_auc": None if auc is None else round(auc, 4), "n": int(len(label))}
