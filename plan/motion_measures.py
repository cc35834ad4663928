"""Figures of one synthesized hand motion (the ``motion`` block of a run's metrics.json).

Velocities and jerks are finite differences over the frames' real times (frames are not evenly
spaced: keyframes are inserted between the regular ones), over the 22 finger joints in rad;
the palm's angular change is the rotation angle between consecutive frames' palm orientations.
"""

from __future__ import annotations

import numpy as np

from pregrasp.feasibility.hand_ik import rxyz_matrix


def palm_angle_changes_deg(q: np.ndarray) -> np.ndarray:
    """(F-1,) rotation angle (degrees) of the palm between consecutive frames of q (F, nq)."""
    R = rxyz_matrix(q[:, 3:6])
    rel = np.einsum("fji,fjk->fik", R[:-1], R[1:])
    c = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.degrees(np.arccos(c))


def derivative(x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finite difference of x (F, ...) over times t (F,): (dx/dt (F-1, ...), midpoint times (F-1,))."""
    dt = np.diff(t)
    return np.diff(x, axis=0) / dt.reshape(-1, *([1] * (x.ndim - 1))), 0.5 * (t[1:] + t[:-1])


def motion_measures(res, n_levels: int, timestep_s: float) -> dict:
    """The figures of a :class:`plan.motion.MotionResult`."""
    s, f = res.solution, res.frames
    t = f.steps * timestep_s
    fingers = s.q[:, 6:]
    v, tv = derivative(fingers, t)
    a, ta = derivative(v, tv) if len(v) > 1 else (np.zeros((0, fingers.shape[1])), tv[:0])
    j, _ = derivative(a, ta) if len(a) > 1 else (np.zeros((0, fingers.shape[1])), ta[:0])
    ang = palm_angle_changes_deg(s.q) if len(s.q) > 1 else np.zeros(0)
    palm_v, _ = derivative(s.q[:, :3], t)

    def rms(x):
        return float(np.sqrt(np.mean(x ** 2))) if x.size else 0.0

    failed = s.level >= n_levels
    return {
        "order": res.order,
        "frames": int(len(f)),
        "keyframes": int(f.keyframe.sum()),
        "final_source": res.final_source,
        "max_tip_error_m": round(float(s.tip_error.max()), 6),
        "max_penetration_object_m": round(float(s.object_penetration_m.max()), 6),
        "max_penetration_env_m": round(float(s.environment_penetration_m.max()), 6),
        "self_collision_frames": int(s.self_collision.sum()),
        "max_palm_angle_change_deg": round(float(ang.max()) if ang.size else 0.0, 3),
        "max_palm_speed_m_s": round(float(np.linalg.norm(palm_v, axis=1).max()) if len(palm_v) else 0.0, 4),
        "joint_velocity_rms": round(rms(v), 4),
        "joint_velocity_max": round(float(np.abs(v).max()) if v.size else 0.0, 4),
        "joint_jerk_rms": round(rms(j), 2),
        "levels": [int((s.level == k).sum()) for k in range(n_levels + 1)],
        "loosened_frames": int(((s.level > 0) & ~failed).sum()),
        "failed_frames": int(failed.sum()),
        "wall_s": res.timings_s.get("total"),
        "ik_s_per_frame": res.timings_s.get("per_frame"),
    }


__all__ = ["derivative", "motion_measures", "palm_angle_changes_deg"]
