"""Grasp completion with a trained CVAE, certified by the datagen check in the grasp's context.

For a condition (thumb and/or index fingertip, object frame) the matching generator samples P
completions; each is projected onto the object surface and checked (see
:mod:`datagen.grasp_check`): the contacting fingers (thumb-only: thumb, middle, ring, little;
index-only: index, middle, ring, little; both: all five) must be in wrench closure and reachable
by the hand without collision in the context.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from datagen.cell import PreparedCell
from datagen.grasp_check import CheckResult, check_grasps
from datagen.grasp_refine import RefineConfig, refine_grasps
from datagen.surface_projection import PROJECTIONS
from pregrasp.config_dict import config_from_dict
from pregrasp.errors import ManifestError
from train.cvae import given_fingers as given_of
from train.hand_fk import hand_starts


@dataclass(frozen=True)
class CompletionCheck:
    """``params.yaml: train.completion_check``: how generated completions are certified, the same
    for the generator's metrics, the score labels and the planner. The defaults are the plain
    datagen check; they only change how hard the check searches for a certificate (and where a
    fingertip is projected), never what it certifies; ``cascade`` says which generators make the
    completions (:func:`generators_for`)."""

    candidates: int = 3
    """IK restarts, closest first, that get the collision checks."""
    exposed: bool = False
    """Project fingertips onto the surface clear of obstacles (:func:`datagen.surface_projection.project_to_mesh`)."""
    projection: str = "mesh"
    """Onto the closest point of the mesh, or the nearest random surface sample
    (:data:`datagen.surface_projection.PROJECTIONS`)."""
    refine: bool = False
    """Slide the predicted fingers to where the hand reaches first (:mod:`datagen.grasp_refine`)."""
    refine_rounds: int = 4
    refine_max_slide_m: float = 0.03
    cascade: bool = False
    """Complete a single-finger condition with the pair generator, from the second finger the
    single-finger generator places (:mod:`train.cascade`). Unlike the settings above it changes
    how completions are made, not how they are checked."""
    cascade_second: str = "generator"
    """With ``cascade``: where the second finger comes from, the single-finger generator's
    prediction or (``opposite``) a cloud point across the object from the given finger
    (:func:`train.cascade.opposite_points`). Measured on the paper profile (the Status table's
    generators and draw): ``opposite`` completes 0.114 / 0.030 (thumb, seen / unseen) and 0.136 /
    0.116 (index) against 0.523 / 0.165 and 0.610 / 0.303 without the cascade: the pair generator
    was trained on the dataset's pairs, which do not oppose through the object; off."""
    latent_scale: float = 1.0
    """The spread of the latent samples, z ~ N(0, latent_scale^2 I) (:mod:`train.latent_scale`;
    1: the prior the generators were trained against). Like ``cascade`` it changes how
    completions are made."""
    hand_start: bool = True
    """With generators that decode a hand (``train.cvae.hand_decoder``): the decoded hand is one
    of the check's IK starts (in place of one opposition guess). It changes where the search
    starts, not what it certifies."""
    max_holding_force_N: float = 0.0
    """Above 0, a stricter certificate than Section 3's (the one setting here that changes what
    is certified): a completion passes only if its contacting fingers can also hold the object's
    weight with at most this force per fingertip (friction and minimum normal force of the
    wrench test; :func:`pregrasp.feasibility.holding_forces.holding_force_needed`); reason
    ``holding`` otherwise. 0: the paper's check."""

    @classmethod
    def from_dict(cls, d: dict | None, section: str = "train.completion_check") -> "CompletionCheck":
        c = config_from_dict(cls, d, section)
        if c.projection not in PROJECTIONS:
            raise ManifestError(f"expected one of {', '.join(PROJECTIONS)}, got {c.projection!r}",
                                field=f"{section}.projection")
        from train.cascade import SECONDS

        if c.cascade_second not in SECONDS:
            raise ManifestError(f"expected one of {', '.join(SECONDS)}, got {c.cascade_second!r}",
                                field=f"{section}.cascade_second")
        if not c.max_holding_force_N >= 0.0:
            raise ManifestError(f"expected a force in newtons, at least 0 (0: off), got {c.max_holding_force_N!r}",
                                field=f"{section}.max_holding_force_N")
        if not c.latent_scale >= 0.0:
            raise ManifestError(f"expected a number at least 0, got {c.latent_scale!r}",
                                field=f"{section}.latent_scale")
        return c


def certify_completions(cell: PreparedCell, tips: np.ndarray, active: np.ndarray, fixed: np.ndarray,
                        restarts: int, seed: int, library=None, check: CompletionCheck = CompletionCheck(),
                        closure: str = "all", hands: np.ndarray | None = None) -> CheckResult:
    """The check of K completions (K, 5, 3) object frame; ``active`` (K, 5) contacting fingers,
    ``fixed`` (K, 5) the given (conditioning) ones, which refinement never moves; ``hands``
    (K, J + 12) the generator's decoded hands in the object frame, or None (see
    :attr:`CompletionCheck.hand_start`)."""
    q0 = hand_starts(hands, cell.T) if hands is not None and check.hand_start else None
    if check.refine:
        r = refine_grasps(cell, tips, active, fixed, RefineConfig(rounds=check.refine_rounds,
                                                                  max_slide_m=check.refine_max_slide_m),
                          restarts=restarts, seed=seed, library=library, projection=check.projection)
        tips, q0 = r.tips, r.q
    res = check_grasps(cell, tips, active, restarts=restarts, seed=seed, library=library, closure=closure,
                       q_init=q0, candidates=check.candidates, exposed=check.exposed, projection=check.projection)
    if check.max_holding_force_N > 0:
        holding_gate(cell, res, np.asarray(active, bool), check.max_holding_force_N)
    return res


def holding_gate(cell: PreparedCell, res: CheckResult, active: np.ndarray, max_force_N: float) -> None:
    """Fail, in place (reason ``holding``), the feasible grasps of ``res`` whose ``active``
    (K, 5) fingers cannot hold the object's weight at the cell's pose with at most
    ``max_force_N`` a fingertip, at the wrench test's friction and minimum normal force."""
    from pregrasp.feasibility.holding_forces import holding_force_needed

    reason = res.reason.astype(object)  # the check's reasons are a fixed-width str array
    for k in np.flatnonzero(res.feasible):
        a = active[k]
        need, ok = holding_force_needed(res.contacts[k, a], res.normals[k, a], cell.obj, cell.T, cell.wcfg.mu,
                                        cell.wcfg.f_min_N)
        if not ok or need > max_force_N:
            res.feasible[k] = False
            reason[k] = "holding"
            res.hand_q[k] = 0.0
    res.reason = reason.astype(str)


def generators_for(models: dict, check: CompletionCheck) -> dict:
    """The generators by mode that make completions under ``check``: ``models`` as they are, or
    with ``cascade`` the single-finger ones cascaded into the pair one, and with a
    ``latent_scale`` other than 1 their latent samples scaled."""
    from train.latent_scale import scaled

    if check.cascade:
        from train.cascade import cascaded

        models = cascaded(models, check.cascade_second)
    return scaled(models, check.latent_scale)


def given_fingers(mode: str) -> np.ndarray:
    """(5,) bool: the fingers a generator of ``mode`` is conditioned on (:func:`train.cvae.given_fingers`)."""
    return np.isin(np.arange(5), given_of(mode))

ACTIVE = {"thumb": np.array([1, 0, 1, 1, 1], bool), "index": np.array([0, 1, 1, 1, 1], bool),
          "both": np.ones(5, bool)}
"""The contacting fingers of a completed grasp, per generator mode, for generators that do not
predict the absent finger (``train.cvae.predict_absent: false``); else all five
(:func:`contact_mask`)."""


def contact_mask(model) -> np.ndarray:
    """(5,) bool: the contacting fingers of ``model``'s completions (a LitCvae)."""
    return model.contacts.numpy() if hasattr(model, "fingers") else ACTIVE[model.mode]


def complete(model, cloud: np.ndarray, thumb: np.ndarray, index: np.ndarray, n: int, seed: int) -> np.ndarray:
    """(B, n, 5, 3) completions from ``model`` (a LitCvae) for conditions thumb, index (B, 3)."""
    return complete_with_hands(model, cloud, thumb, index, n, seed)[0]


def complete_with_hands(model, cloud: np.ndarray, thumb: np.ndarray, index: np.ndarray, n: int,
                        seed: int) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`complete`, and the decoded hands (B, n, J + 12) object frame where ``model`` decodes
    them (``decodes_hands``), else None; the completions are the same either way."""
    g = torch.Generator().manual_seed(int(seed))
    args = (torch.as_tensor(cloud), torch.as_tensor(thumb), torch.as_tensor(index), n, g)
    if not getattr(model, "decodes_hands", False):
        return model.complete(*args).double().numpy(), None
    out, hands = model.complete(*args, with_hand=True)
    return out.double().numpy(), hands.double().numpy()


def checked_completions(model, cell: PreparedCell, cloud: np.ndarray, thumb: np.ndarray, index: np.ndarray,
                        n: int, seed: int, library=None, restarts: int = 8, check: CompletionCheck = CompletionCheck(),
                        closure: str = "all") -> tuple[np.ndarray, np.ndarray]:
    """``n`` sampled completions per condition checked in ``cell`` (``closure``: see
    :func:`datagen.grasp_check.check_grasps`): (B, n) bool feasible, (B, n) str the first failed
    criterion ('' where feasible)."""
    tips, hands = complete_with_hands(model, cloud, thumb, index, n, seed)
    B = len(tips)
    active = np.broadcast_to(contact_mask(model), (B * n, 5))
    tips = tips.reshape(B * n, 5, 3).copy()
    tips[~active] = 0.0  # the token of an absent finger is no position
    fixed = np.broadcast_to(given_fingers(model.mode), (B * n, 5))
    res = certify_completions(cell, tips, active, fixed, restarts, seed, library, check, closure,
                              None if hands is None else hands.reshape(B * n, -1))
    return res.feasible.reshape(B, n), res.reason.reshape(B, n)


def feasible_completions(*args, **kwargs) -> np.ndarray:
    """(B, n) bool: which of the sampled completions pass (:func:`checked_completions`)."""
    return checked_completions(*args, **kwargs)[0]


def dataset_cell(ds_manifest: dict, cell_key: str, params: dict, manifests_root=None) -> PreparedCell:
    """The datagen cell ``cell_key`` rebuilt with its own seed (so its surface samples, and hence
    the projection of fingertips, are the ones its grasps were certified on)."""
    row = next((r for r in ds_manifest["cells"] if r["cell_key"] == cell_key), None)
    if row is None:
        raise KeyError(cell_key)
    return PreparedCell(row["object_id"], row["context_id"], row["scale"], row["seed"], params, manifests_root)
