"""Cascaded completion for one given finger: the single-finger generator places the other of
thumb and index, the two-finger generator completes the grasp from the pair.

Why: of the three generators the two-finger one generalises best to objects it never saw (on the
paper profile's held-out objects it completes about 0.6 of its conditions, the thumb-only one
about 0.14), and a single-finger completion is a choice of the second contact followed by a
two-finger completion. With ``train.completion_check.cascade`` the single-finger generator's own
middle, ring and little fingertips are dropped; its predicted thumb or index (moved to the nearest cloud point,
since the pair generator was trained on contacts on the surface) becomes the second condition of
the pair generator, which samples one grasp per first-stage sample. The result is a five-finger
grasp with the given finger where it was, as the single-finger generator's own completions are.
"""

from __future__ import annotations

import math

import torch

from train.contact_frame import inward_normals

SECONDS = ("generator", "opposite")
"""Where the cascade's second finger comes from: the single-finger generator's own prediction,
or (``opposite``) a cloud point across the object from the given finger (:func:`opposite_points`)."""


def opposite_points(cloud: torch.Tensor, given: torch.Tensor, n: int, cone_deg: float = 25.0,
                    min_gap_m: float = 0.02, generator: torch.Generator | None = None) -> torch.Tensor:
    """(B, n, 3) cloud points drawn uniformly among those seen from each given contact (B, 3)
    within ``cone_deg`` of the inward surface normal there and at least ``min_gap_m`` away, the
    side of the object that opposes the given finger (where no point qualifies: the point most
    nearly along the normal). Object frame, metres; ``cloud`` (N, 3)."""
    pts = cloud[:, :3].to(given.dtype)
    B = len(given)
    n_in = inward_normals(pts.expand(B, -1, -1), given)
    d = pts[None] - given[:, None]  # (B, N, 3)
    dist = d.norm(dim=-1).clamp(min=1e-9)
    cos = (d * n_in[:, None]).sum(-1) / dist
    ok = (cos >= math.cos(math.radians(cone_deg))) & (dist >= min_gap_m)
    u = torch.rand(B, n, len(pts), generator=generator, dtype=given.dtype)
    pick = torch.where(ok[:, None], u, torch.full_like(u, -1.0)).argmax(-1)  # uniform among the qualifying
    pick = torch.where(ok.any(-1, keepdim=True), pick, cos.argmax(-1, keepdim=True).expand(B, n))
    return pts[pick]


class CascadeGenerator:
    """A single-finger generator (``thumb`` or ``index`` mode) cascaded into the two-finger one;
    the completion interface of :class:`train.lit_cvae.LitCvae` (:meth:`complete`, ``mode``,
    ``fingers``, ``contacts``)."""

    def __init__(self, single, pair, second: str = "generator"):
        if single.mode not in ("thumb", "index") or pair.mode != "both":
            raise ValueError(f"a cascade takes a thumb or index generator and a pair one, got {single.mode!r} "
                             f"and {pair.mode!r}")
        if 1 - (single.mode == "index") not in single.fingers:
            raise ValueError("the single-finger generator does not predict the absent finger "
                             "(train.cvae.predict_absent)")
        if second not in SECONDS:
            raise ValueError(f"unknown second-finger source {second!r}; expected one of {', '.join(SECONDS)}")
        self.single, self.pair, self.second = single, pair, second
        self.mode = single.mode
        self.fingers = single.fingers
        self.contacts = single.contacts

    @property
    def decodes_hands(self) -> bool:
        return bool(getattr(self.pair, "decodes_hands", False))

    def eval(self) -> "CascadeGenerator":
        self.single.eval(), self.pair.eval()
        return self

    @torch.no_grad()
    def complete(self, cloud: torch.Tensor, thumb: torch.Tensor, index: torch.Tensor, n: int,
                 generator: torch.Generator | None = None, latent_scale: float = 1.0, with_hand: bool = False):
        """``n`` five-finger completions (B, n, 5, 3) for B conditions (thumb, index (B, 3), the
        absent one any value) on one cloud (N, 3), object frame, metres; ``latent_scale`` applies
        to both generators' samples. ``with_hand``: also the pair generator's decoded hands
        (:meth:`train.lit_cvae.LitCvae.complete`)."""
        B = len(thumb)
        if B == 0:
            first = self.single.complete(cloud, thumb, index, n, generator, latent_scale)
            return (first, None) if with_hand else first
        one = (thumb if self.mode == "thumb" else index).float()
        if self.second == "opposite":
            guess = opposite_points(cloud.float(), one, n, generator=generator).reshape(-1, 3)
        else:
            first = self.single.complete(cloud, thumb, index, n, generator, latent_scale)  # (B, n, 5, 3)
            guess = first[:, :, 1 if self.mode == "thumb" else 0].reshape(-1, 3)
            pts = cloud[:, :3].to(guess.dtype)
            guess = pts[torch.cdist(guess, pts).argmin(-1)]  # onto the surface the cloud samples
        given = one.to(guess.dtype).repeat_interleave(n, 0)
        t, i = (given, guess) if self.mode == "thumb" else (guess, given)
        out, hands = self.pair.complete(cloud, t, i, 1, generator, latent_scale, with_hand=True)  # (B n, 1, ...)
        out = out[:, 0].reshape(B, n, 5, 3)
        if not with_hand:
            return out
        return out, None if hands is None else hands[:, 0].reshape(B, n, -1)


def cascaded(models: dict, second: str = "generator") -> dict:
    """Generators by mode with the single-finger ones cascaded into the pair one, the second
    finger from ``second`` (:data:`SECONDS`)."""
    return {m: (g if m == "both" else CascadeGenerator(g, models["both"], second)) for m, g in models.items()}


__all__ = ["SECONDS", "CascadeGenerator", "cascaded", "opposite_points"]
