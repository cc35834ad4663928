"""Settings of the fingertip IK and the kinematic-feasibility check (``params.yaml: datagen.ik``)."""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class IKConfig:
    restarts: int = 16
    """Initial guesses solved in parallel per grasp."""
    iterations: int = 120
    """Damped least-squares iterations."""
    tip_tolerance_m: float = 0.005
    """Every fingertip within this distance of its contact point."""
    pad_angle_deg: float = 60.0
    """Angle between each pad's outward normal and the surface's inward normal, at most."""
    penetration_tolerance_m: float = 0.002
    """Hand links may sink at most this deep into the object (pads press on the surface)."""
    env_clearance_m: float = 0.0
    """Hand links keep at least this distance from environment boxes."""
    damping: float = 0.02
    """Levenberg-Marquardt damping of the least-squares step."""
    orientation_weight_m: float = 0.005
    """Weight of the pad-direction residual (metres of position error per unit of direction)."""
    max_step_rad: float = 0.25
    """Largest change of any joint in one iteration (rad, or m for the wrist translation)."""
    stage_iterations: int = 20
    """Certification checks a row after every this many iterations and retires it once decided
    (:func:`~pregrasp.feasibility.hand_ik.solve_ik_staged`); 0: only after all ``iterations``."""
    settled_tip_m: float = 0.001
    settled_pad_angle_deg: float = 10.0
    """Before the last stage a row is checked only once it has settled: every fingertip this
    close to its contact and every pad this close to the inward normal. Accepting at the check's
    own tolerances (5 mm, 60 degrees) after 20 iterations certified grasps with pads tilted by up
    to 26 degrees, and none of 6 such grasps of the foam brick held in the grasp-and-lift test
    (5 of 6 after the full 120 iterations, pads within 10 degrees)."""
    hopeless_after: int = 40
    """From this many iterations on, a row still farther than ``hopeless_tip_factor`` times the
    tip tolerance from a contact, or touching an obstacle (at the first such stage), is given up
    (:func:`~pregrasp.feasibility.kinematic_check.beyond_hope` says what was measured)."""
    hopeless_tip_factor: float = 2.0
    hopeless_penetration_after: int = 40
    hopeless_penetration_factor: float = 2.5
    walk_penetration_factor: float = 1.5
    """At the stage that ends this many iterations in, a row whose links outside the pads sink
    deeper into the object than this many ``penetration_tolerance_m`` is given up as well (the
    hand's obstacle test runs once, at the first stage from ``hopeless_after`` on; see
    :func:`~pregrasp.feasibility.kinematic_check.beyond_hope`). The perturbation walk, whose
    candidates are many and cheap, uses ``walk_penetration_factor``: of its rows 3-5 mm in the
    object after 40 iterations 4 of 906 passed later (of 656 accepted), against 1 of 95 seed
    candidates, and the rows the walk keeps pressing into the object took a third of its time."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "IKConfig":
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in (d or {}).items() if k in names})
