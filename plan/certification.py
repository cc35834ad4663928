"""Physical certification of a simulated trajectory, reported with every plan.

- penetration: the deepest fingertip-object and object-environment contact over all steps;
- no telekinesis: while no fingertip touches the object, nothing can do work on it, so its
  mechanical energy (kinetic, linear and rotational, plus potential) must not grow; the largest
  gain over such steps is reported (a force applied straight to the object shows up here). A
  momentum balance against the reported contact impulses would be stricter, but PhysX reports
  normal impulses only (friction from the table is missing: measured, the balance is off by
  half of m g dt per step while a finger pushes), so it cannot certify anything;
- at rest: the object's speed at the last step;
- replay: the stored controls, simulated again from the saved initial state, give the stored
  object trajectory (bit-identical with canonical packing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pregrasp.config_dict import config_from_dict


@dataclass(frozen=True)
class CertificationConfig:
    max_penetration_m: float = 0.005
    max_energy_gain_J: float = 1e-4
    max_final_speed_m_s: float = 0.05
    max_replay_error_m: float = 1e-6

    @classmethod
    def from_dict(cls, d: dict | None) -> "CertificationConfig":
        return config_from_dict(cls, d, "plan.certification")


def energy_gain_untouched(mass_kg: float, inertia_body: np.ndarray, poses: np.ndarray, velocity: np.ndarray,
                          angular: np.ndarray, touching: np.ndarray, g: float = 9.81,
                          com_local: np.ndarray | None = None) -> float:
    """Largest one-step growth (J) of the object's mechanical energy over steps in which no
    fingertip touched it at either end. poses (T, 4, 4) object -> world, velocity (of the centre
    of mass, as PhysX reports it), angular (T, 3) world, touching (T, 2) bool; ``inertia_body``
    (3, 3) about the centre of mass, object axes; ``com_local`` (3,) the centre of mass in the
    object frame (None: the frame's origin).

    The potential energy must be the centre of mass's: a YCB mesh's origin sits at the bottom of
    the upright object, 10 cm from the centre of mass of a cracker box lying on its side, and
    there the 1.7 degrees it turns while settling untouched raise the origin 0.7 mm: 1.6 mJ of
    "gain" against 1.4e-7 J for the centre of mass (measured), 16 times the bound."""
    P = np.asarray(poses)
    R = P[:, :3, :3]
    com = np.zeros(3) if com_local is None else np.asarray(com_local, float)
    height = (R @ com)[:, 2] + P[:, 2, 3]
    Iw = R @ np.asarray(inertia_body) @ np.swapaxes(R, 1, 2)
    w = np.asarray(angular, float)
    ke = 0.5 * mass_kg * (np.asarray(velocity) ** 2).sum(1) + 0.5 * np.einsum("ti,tij,tj->t", w, Iw, w)
    pe = mass_kg * g * height
    e = ke + pe
    free = ~np.asarray(touching).any(1)
    both = free[1:] & free[:-1]
    gains = np.diff(e)[both]
    return float(gains.max(initial=0.0))


def certify(record: dict, obj, replay_record: dict | None, cfg: CertificationConfig,
            gravity=(0.0, 0.0, -9.81)) -> dict:
    """Figures and pass/fail flags for one recorded rollout (see the module docstring) of the
    object ``obj`` (a :class:`~pregrasp.geometry.processed_object.ProcessedObject`: its mass,
    inertia and centre of mass, which :func:`energy_gain_untouched` needs together)."""
    gain = energy_gain_untouched(obj.mass_kg, obj.inertia, record["object_pose"], record["object_velocity"],
                                 record["object_angular_velocity"], record["touching"], float(-gravity[2]),
                                 obj.center_of_mass)
    out = {
        "max_penetration_fingertip_object_m": float(np.max(record["pen_tip"], initial=0.0)),
        "max_penetration_object_environment_m": float(np.max(record["pen_env"], initial=0.0)),
        "max_energy_gain_untouched_J": gain,
        "final_object_speed_m_s": float(np.linalg.norm(record["object_velocity"][-1])),
    }
    if replay_record is not None:
        d = np.abs(np.asarray(replay_record["object_pose"]) - np.asarray(record["object_pose"]))
        out["replay_max_error_m"] = float(d.max(initial=0.0))
    out["penetration_ok"] = max(out["max_penetration_fingertip_object_m"],
                                out["max_penetration_object_environment_m"]) <= cfg.max_penetration_m
    out["no_telekinesis"] = gain <= cfg.max_energy_gain_J
    out["at_rest"] = out["final_object_speed_m_s"] <= cfg.max_final_speed_m_s
    out["replay_ok"] = out.get("replay_max_error_m", np.inf) <= cfg.max_replay_error_m
    out["certified"] = bool(out["penetration_ok"] and out["no_telekinesis"] and out["at_rest"] and out["replay_ok"])
    return out
