"""MPPI (Williams et al. 2017) over one contact path: Gaussian noise on the control knots and on
the barycentric logits, a categorical distribution over each stage's contact mode, weights
exp(-temperature (J - J_min)) over the rollouts of an iteration. With ``normalize`` the costs are
first divided by their spread in that iteration (median - min: robust to the penalties of invalid
or lost rollouts, which are an order of magnitude above the score differences): the score's outputs differ by a
few hundredths between rollouts, and exp(-5 x 0.03) weighs the worst rollout almost like the best,
so the unnormalised update hardly moves the sampling distribution.

Exploration noise has two parts. White noise (``noise_m``) on every knot jitters the target
around the mean; interpolated over a stage it averages out, so it barely drags an object: a
finger ends the stage about ``noise_m`` from where the mean sends it. A drag (``drag_m``) is one
random offset per stage and finger that grows linearly over the knots (0 at the stage's start,
all of it at the last knot), a consistent push or pull in one direction, like the low-frequency
(coloured) noise of iCEM (Pinneri et al. 2020). Measured on the spice rack: the bottle tips only
when the index finger's target ends about 10 cm forward and 8 cm down from its contact on the top
(the pad then drags the top out, 25-30 degrees within one 50-step stage), three white-noise
standard deviations from the mean.

Objective (paper Eq. 3, a cost to minimise): minus the mean score over the stages, each scored by
f_theta at the object pose at the start of the stage (environment distance and occlusion
recomputed there), plus the score of the final contacts at the final pose (our addition: the
paper's sum never looks at the state the last stage produces, which is where the grasp is
completed), plus ``lost_penalty`` per stage in which an active finger lost contact, plus
``speed_penalty`` times the object's speed (m/s) at the end: the grasp is completed there and the
certification wants the object at rest (our addition too).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plan.rollout import MODE_ACTIVE, Controls, PathSimulator, repair_modes, run_or_none
from pregrasp.config_dict import config_from_dict


@dataclass(frozen=True)
class MppiConfig:
    samples: int = 64
    iterations: int = 5
    temperature: float = 5.0
    noise_m: float = 0.03
    bary_noise: float = 0.7
    press_m: float = 0.04
    drag_m: float = 0.0
    """Standard deviation (m, per axis, world frame) of the ramped drag added to each stage's
    knots per finger (module docstring); 0: white knot noise only."""
    lost_penalty: float = 0.5
    speed_penalty: float = 0.0  # per m/s of final object speed
    mode_learning_rate: float = 0.5
    normalize: bool = False
    restarts: int = 1
    """Independent MPPI runs per path, each from the initial sampling distribution (``iterations``
    each); the path keeps the cheapest rollout of all. The public implementation ran 3."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "MppiConfig":
        return config_from_dict(cls, d, "plan.mppi")


def _softmax(x: np.ndarray, axis=-1) -> np.ndarray:
    e = np.exp(x - x.max(axis=axis, keepdims=True))
    return e / e.sum(axis=axis, keepdims=True)


def rollout_costs(rollouts, score_fn, scene, cfg: MppiConfig) -> np.ndarray:
    """Cost per rollout (see the module docstring); the clouds of every stage start and end of
    every rollout are encoded in one batch, each distinct object pose once (the encoding depends
    on the pose only; the first stage of every rollout starts at the scene's initial pose)."""
    obj = scene.obj
    bp, bh = scene.box_poses, scene.box_half_extents
    distinct, which, conds, poses, owner = [], [], [], [], []
    seen: dict[bytes, int] = {}  # pose -> its cloud: every rollout starts its first stage at the same pose
    for r_i, r in enumerate(rollouts):
        for T, c in [*zip(r.stage_poses, r.stage_contacts), (r.final_pose, r.final_contacts)]:
            key = np.ascontiguousarray(T, dtype=np.float64).tobytes()
            if key not in seen:
                seen[key] = len(distinct)
                distinct.append(T)
            which.append(seen[key])
            conds.append(c.reshape(6))
            poses.append(T)
            owner.append(r_i)
    feat = score_fn.features(score_fn.clouds(obj.points, np.stack(distinct), bp, bh))[np.asarray(which)]
    s = score_fn.scores(feat, np.stack(conds), poses=np.stack(poses))
    owner = np.asarray(owner)
    mean = np.array([s[owner == i].mean() for i in range(len(rollouts))])
    lost = np.array([r.lost for r in rollouts], float)
    speed = np.array([r.final_speed for r in rollouts], float)
    return -mean + cfg.lost_penalty * lost + cfg.speed_penalty * speed


def rollout_weights(J: np.ndarray, cfg: MppiConfig) -> np.ndarray:
    """MPPI weights (S,) summing to 1 for the costs J (S,) of one iteration (module docstring)."""
    spread = (np.median(J) - J.min()) if cfg.normalize else 1.0
    w = np.exp(-cfg.temperature * (J - J.min()) / max(spread, 1e-9))
    return w / w.sum()


EXPLODED_COST = 100.0
"""Cost of a rollout whose simulation blew up (:class:`~pregrasp.errors.SimulationError`): it
gets no weight, and one bad sample of the noise no longer ends the whole plan."""


def drag_noise(rng: np.random.Generator, samples: int, stages: int, knots: int, std_m: float) -> np.ndarray:
    """Ramped drags (samples, stages, 2, knots, 3) metres: per sample, stage and finger one offset
    ~ N(0, std_m^2 I) scaled by k / (knots - 1) at knot k: none at the stage's first knot, all of it
    at the last (a single knot takes all of it)."""
    d = std_m * rng.normal(size=(samples, stages, 2, 1, 3))
    ramp = np.linspace(0.0, 1.0, knots) if knots > 1 else np.ones(1)
    return d * ramp[:, None]


def optimize(sim: PathSimulator, score_fn, scene, cfg: MppiConfig, knots: int, rng: np.random.Generator,
             keep: int = 1, run_many=None):
    """MPPI on one path; returns (best controls, best cost, cost history per iteration
    (restarts x iterations, S), elite): ``elite`` lists (cost, controls) of the ``keep`` cheapest
    rollouts that ran and kept the finger-relocation rule, over all restarts and iterations,
    cheapest first (its first entry is the best unless only rule-breaking rollouts were cheaper;
    none kept the rule: the best alone).

    ``run_many``: list of Controls -> their Rollouts (None where the simulation exploded), e.g.
    :meth:`plan.rollout_worlds.RolloutWorlds.run`; None: one after the other in ``sim``."""
    if run_many is None:
        def run_many(cs):
            return [run_or_none(sim, c) for c in cs]
    N = len(sim.pairs)
    T0 = scene.object_pose
    inward = np.stack([[-(T0[:3, :3] @ sim.tri_normals[sim.pairs[i, f]]) for f in (0, 1)] for i in range(N)])
    initial_knots = np.repeat((cfg.press_m * inward)[:, :, None, :], knots, axis=2)  # (N, 2, K, 3)
    best, best_cost, history, pool = None, np.inf, [], []
    for it in range(max(int(cfg.restarts), 1) * cfg.iterations):
        if it % cfg.iterations == 0:  # a (re)start: back to the initial sampling distribution
            mean_knots, mean_logits, mode_p = initial_knots, np.zeros((N, 2, 3)), np.full((N, 3), 1.0 / 3.0)
        S = cfg.samples
        kn = mean_knots[None] + cfg.noise_m * rng.normal(size=(S, *mean_knots.shape))
        if cfg.drag_m > 0:
            kn = kn + drag_noise(rng, S, N, knots, cfg.drag_m)
        lg = mean_logits[None] + cfg.bary_noise * rng.normal(size=(S, *mean_logits.shape))
        modes = np.stack([[rng.choice(3, p=mode_p[i]) for i in range(N)] for _ in range(S)])
        ctrls, valid = [], []
        for s_i in range(S):
            m, ok = repair_modes(modes[s_i], sim.pairs)
            modes[s_i] = m
            valid.append(ok)
            ctrls.append(Controls(modes=m, bary=_softmax(lg[s_i]), knots=kn[s_i]))
        rolls = run_many(ctrls)
        ran = np.array([r is not None for r in rolls])
        J = np.full(S, EXPLODED_COST)
        if ran.any():
            J[ran] = rollout_costs([r for r in rolls if r is not None], score_fn, scene, cfg)
        J += np.where(valid, 0.0, 10.0)
        history.append(J)
        kept = np.flatnonzero(ran & np.asarray(valid))  # rollouts that broke the relocation rule never qualify
        pool.extend((float(J[i]), len(pool) + n, ctrls[i]) for n, i in enumerate(kept.tolist()))
        k = int(np.argmin(J))
        if ran[k] and J[k] < best_cost:
            best, best_cost = ctrls[k], float(J[k])
        w = rollout_weights(J, cfg)
        mean_knots = np.einsum("s,s...->...", w, kn)
        mean_logits = np.einsum("s,s...->...", w, lg)
        onehot = np.eye(3)[modes]  # (S, N, 3)
        mode_p = (1 - cfg.mode_learning_rate) * mode_p + cfg.mode_learning_rate * np.einsum("s,snk->nk", w, onehot)
        mode_p /= mode_p.sum(1, keepdims=True)
    elite = [(c, ctrl) for c, _, ctrl in sorted(pool, key=lambda e: e[:2])[:max(int(keep), 1)]]
    if not elite and best is not None:  # no rollout kept the rule: the best that ran, as with one candidate
        elite = [(best_cost, best)]
    return best, best_cost, np.asarray(history), elite


__all__ = ["MODE_ACTIVE", "MppiConfig", "drag_noise", "optimize", "rollout_costs", "rollout_weights"]
