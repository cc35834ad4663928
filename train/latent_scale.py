"""A generator whose latent samples are drawn with a narrower (or wider) prior.

The CVAE is trained against z ~ N(0, I) and samples from it (the paper's 20 latent samples).
Latent vectors far out in that prior decode to the grasps the decoder saw least of; drawing
z ~ N(0, s^2 I) with s < 1 (a lowered sampling temperature) keeps the completions nearer the
decoder's typical output, at the cost of their spread. ``train.completion_check.latent_scale``
sets s for the completion metrics, the score labels and the planner (``plan.completion_check``),
the same way for each; s = 1 is the trained prior.

Measured on the paper profile's generators (``pregrasp train cvae-eval --latent-scale 0.5``, the
same draw): completion feasibility 0.611 / 0.381 (seen / unseen objects) against 0.595 / 0.375
at 1, the failure shares within 0.02: the misses are the decoder's answer, not the spread, so the
default stays 1 (docs/history.md).
"""

from __future__ import annotations

import torch


class ScaledPrior:
    """``model`` (a :class:`train.lit_cvae.LitCvae` or :class:`train.cascade.CascadeGenerator`)
    with its latent samples scaled by ``scale``; the same completion interface
    (:meth:`complete`, ``mode``, ``fingers``, ``contacts``)."""

    def __init__(self, model, scale: float):
        if not scale >= 0.0:
            raise ValueError(f"a latent scale is at least 0, got {scale!r}")
        self.model, self.scale = model, float(scale)
        self.mode, self.fingers, self.contacts = model.mode, model.fingers, model.contacts

    @property
    def decodes_hands(self) -> bool:
        return bool(getattr(self.model, "decodes_hands", False))

    def eval(self) -> "ScaledPrior":
        self.model.eval()
        return self

    @torch.no_grad()
    def complete(self, cloud: torch.Tensor, thumb: torch.Tensor, index: torch.Tensor, n: int,
                 generator: torch.Generator | None = None, with_hand: bool = False):
        """The wrapped generator's completions (B, n, 5, 3), object frame, metres, with z scaled
        (and with ``with_hand`` its decoded hands, :meth:`train.lit_cvae.LitCvae.complete`)."""
        return self.model.complete(cloud, thumb, index, n, generator, latent_scale=self.scale, with_hand=with_hand)


def scaled(models: dict, scale: float) -> dict:
    """Generators by mode with their latent samples scaled by ``scale`` (as they are at 1)."""
    return models if scale == 1.0 else {m: ScaledPrior(g, scale) for m, g in models.items()}


__all__ = ["ScaledPrior", "scaled"]
