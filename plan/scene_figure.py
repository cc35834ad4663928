"""Shared pieces of the planner's 3D scene pictures (the prior map, the pose probe): the scene's
boxes as outlines, cubic axis limits around what is drawn, a 0-1 colour bar, and the PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

_CORNERS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if np.abs(_CORNERS[a] - _CORNERS[b]).sum() == 2]


def draw_boxes(ax, boxes) -> None:
    """The boxes (world frame) as grey outlines on a 3D axis."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    for b in boxes:
        w = (_CORNERS * b.half_extents_m) @ b.pose[:3, :3].T + b.pose[:3, 3]
        ax.add_collection3d(Line3DCollection([w[[a, c]] for a, c in _EDGES], colors="0.5", linewidths=0.6))


def cube_limits(ax, points: np.ndarray, margin: float) -> None:
    """Equal x, y, z ranges around points (M, 3), half the largest extent plus ``margin`` of it."""
    lo, hi = points.min(0), points.max(0)
    ctr, half = (lo + hi) / 2, (0.5 + margin) * float((hi - lo).max())
    ax.set(xlim=(ctr[0] - half, ctr[0] + half), ylim=(ctr[1] - half, ctr[1] + half),
           zlim=(ctr[2] - half, ctr[2] + half), xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")


def save_with_colourbar(fig, ax, cmap, label: str, path) -> Path:
    """A 0-1 colour bar for ``cmap`` beside ``ax``; ``fig`` written to ``path`` (PNG) and closed."""
    import matplotlib.pyplot as plt

    fig.colorbar(plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1)), ax=ax, shrink=0.6, label=label)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["cube_limits", "draw_boxes", "save_with_colourbar"]
