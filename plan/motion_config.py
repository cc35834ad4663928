"""Settings of hand motion synthesis (``params.yaml: plan.motion``)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields


@dataclass(frozen=True)
class ToleranceLevel:
    """One rung of the loosening ladder: a frame is accepted at the first rung it meets."""

    tip_m: float
    """Every contacting fingertip within this distance of its contact point."""
    object_penetration_m: float
    """Hand links (pads of contacting fingers excluded) at most this deep in the object."""
    environment_penetration_m: float
    """Hand links at most this deep in an obstacle."""
    self_collision: bool = False
    """Whether overlapping hand links are tolerated at this rung."""


DEFAULT_LADDER = (
    ToleranceLevel(0.002, 0.002, 0.0),
    ToleranceLevel(0.005, 0.004, 0.002),
    ToleranceLevel(0.010, 0.008, 0.005),
    ToleranceLevel(0.020, 0.015, 0.010, self_collision=True),
)
"""The issue's tolerances first (contacting fingers within 2 mm, no collision), then steps of
roughly doubling size, as the paper loosens "collision and contact" tolerances when IK fails."""


@dataclass(frozen=True)
class MotionConfig:
    enabled: bool = True
    order: str = "reverse"
    """``reverse`` (paper 4.4: last keyframe first, each initialised from the next one) or
    ``forward`` (chronological, each from the previous one; the comparison of paper Figure 7)."""
    frame_stride: int = 5
    """Animation frames every this many physics steps (plus every keyframe)."""
    attempts: int = 6
    """IK attempts per frame before a tolerance is loosened: the initial guess, then perturbed ones."""
    fallback_guesses: int = 4
    """Fresh palm placements added to the attempts of a keyframe started from its neighbour, for
    when the neighbour itself failed."""
    iterations: int = 80
    """Damped least-squares iterations per attempt."""
    prior_weight: float = 0.05
    """Pull of each in-between frame towards the keyframe interpolation (smoothness), per unit
    joint error, relative to the fingertip residuals in metres."""
    keyframe_prior_weight: float = 0.002
    """A weak pull of a keyframe towards its initial guess (the neighbouring keyframe), which is
    what makes the solving order matter."""
    clearance_m: float = 0.01
    """A finger not in contact whose pad comes closer than this to the object surface is pushed
    back out to this distance on the retry attempts."""
    perturb_rad: float = 0.15
    """Joint noise of the perturbed attempts (finger joints rad; wrist translation this x 0.1 m)."""
    ladder: tuple[ToleranceLevel, ...] = field(default=DEFAULT_LADDER)
    seed: int = 0

    def __post_init__(self):
        if self.order not in ("reverse", "forward"):
            from pregrasp.errors import ManifestError

            raise ManifestError(f"order must be 'reverse' or 'forward', got '{self.order}'",
                                field="plan.motion.order")

    @classmethod
    def from_dict(cls, d: dict | None) -> "MotionConfig":
        d = dict(d or {})
        names = {f.name for f in fields(cls)}
        if "ladder" in d:
            d["ladder"] = tuple(ToleranceLevel(**lv) for lv in d["ladder"])
        return cls(**{k: v for k, v in d.items() if k in names})


__all__ = ["DEFAULT_LADDER", "MotionConfig", "ToleranceLevel"]
