"""The inner loop's physical world (paper 4.2): the object among the scene's static boxes, and
the thumb and index fingertips as small free spheres (sized like Shadow fingertips, no gravity)
pushed by f = -k (p - p_target) - c v, capped at ``force_cap_N``. Forces reach the object only
through contacts, with the scene's friction; the object has its real mass and inertia.

A finger placed on a contact is put clear of the object's collision parts (see
:meth:`FingertipWorld.place`). A detached finger is parked far from the scene. Every rollout starts
from a saved physics state (:meth:`FingertipWorld.restore`); with ``canonical`` packing, a replay
is bit-identical.

The tips' speed limit (``max_speed_m_s``) is ours, not PhysX's. PhysX's per-body velocity cap
clamps the velocity the applied force gives before the contacts are solved, so a tip of mass m
pressing on something passes it at most m v_max per step: 0.03 kg x 0.5 m/s per 4 ms step is
3.75 N, whatever the force (measured: a tip pulling the bookshelf's 1.5 kg book at 20 N, capped
so, left it standing; uncapped, the same pull tipped it 48 degrees in 0.4 s). Here the force is
limited only while the tip flies free, which is where the speed did harm (tips at 1.5-2 m/s
landing 6-20 mm deep in the object): a step is free when the tip's velocity is the one the last
step's force alone would have given it (no contact took anything away); then the force is cut so
that the tip ends the step at no more than ``max_speed_m_s``. A tip held by a contact gets the full
PD force, up to ``force_cap_N``. So a tip that leaves a contact in a step may end that one step
faster than the limit (at most ``force_cap_N`` dt / m faster: 2.7 m/s, 1 cm); the next step brakes it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from pregrasp.config_dict import config_from_dict
from pregrasp.geometry.environment_distance import box_arrays, point_box_distance
from pregrasp.sim.physics_config import PhysicsConfig
from pregrasp.sim.scene_builder import BODY_FLOATS, build_scene

FINGERS = ("thumb", "index")
_ZERO3 = np.zeros(3, np.float32)
PLACE_CLEARANCE_M = 5e-4
"""Gap (m) left between a placed fingertip and the object's collision parts; the push closes it."""
PARK = np.array([[0.0, 0.0, 10.0], [1.0, 0.0, 10.0]])
"""Where detached fingertips wait (world, m): far from any scene."""
FREE_TOLERANCE_M_S = 1e-3
"""A step was free flight when the tip's velocity is within this of the one its force alone gives
(PhysX's float32 integration differs by about 1e-7 m/s; a contact takes away far more)."""
_POS_VEL = struct.Struct("6f")
_POS = struct.Struct("3f")


@dataclass(frozen=True)
class FingertipConfig:
    radius_m: float = 0.01
    mass_kg: float = 0.03
    k_N_per_m: float = 50.0
    damping_N_s_per_m: float = 2.0
    force_cap_N: float = 20.0
    max_speed_m_s: float | None = None
    """Speed limit (m/s) of a fingertip in free flight (None: none; module docstring). A 30 g tip
    pushed by a few newtons against 2 N s/m of damping reaches 1.5-2 m/s, 6-8 mm per 4 ms step,
    and lands that deep in the object before the contact stops it (see ``params.yaml:
    plan.fingertip``). It never limits the force a tip presses or pulls with through a contact."""
    friction_mu: float | None = None
    """Friction coefficient of the fingertip pads (None: the scene's, like every other material).
    PhysX averages the two coefficients of a contact. With the pads at the object's own mu, a
    finger pressing down on a flat object can never slide it: the pad pulls with at most mu N,
    the table holds with mu (N + m g)."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "FingertipConfig":
        return config_from_dict(cls, d, "plan.fingertip")


def _pose(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


class FingertipWorld:
    def __init__(self, scene, tip: FingertipConfig, physics: PhysicsConfig | None = None):
        mu = float(scene.manifest.friction_mu)
        cfg = physics or PhysicsConfig(static_friction=mu, dynamic_friction=mu)
        self.tip, self.scene_def = tip, scene
        self.sim = build_scene(cfg, boxes=scene.boxes, ground=False)
        self.obj_body = self.sim.add_object(scene.obj, scene.object_pose, "object")
        tip_mu = mu if tip.friction_mu is None else float(tip.friction_mu)
        self.bodies = [self.sim.add_sphere(tip.radius_m, tip.mass_kg, _pose(PARK[i]), f, tip_mu, gravity=False,
                                       lock_rotation=True)
                       for i, f in enumerate(FINGERS)]
        self._expected: list = [None, None]
        """Per tip: the velocity (3 floats) the last step's force alone gives it, None after a
        placement or a restore (the next step counts as free)."""
        self.dt = cfg.timestep_s
        system = self.sim.scene.physx_system
        self._physx_step = system.step  # what sapien.Scene.step calls, one lookup less per step
        self._pack_state = system.pack
        dyn = list(system.rigid_dynamic_components)  # the order of the packed state
        self._tip_offsets = [4 * (BODY_FLOATS * next(j for j, d in enumerate(dyn) if d is b) + 4)
                             for b in self.bodies]  # byte offset of each tip's position, then velocity
        self._guard = self.sim.packed_guard()
        self.last_forces = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
        self._boxes = box_arrays(scene.boxes)
        import sapien

        self._Pose = sapien.Pose
        # the collision parts as half-spaces (rows n, d with n.x + d <= 0 inside; object frame)
        self._planes = [ConvexHull(np.asarray(v, float)).equations for v, _ in scene.obj.parts]
        self.initial = self.sim.pack(canonical=True)

    # -- state ---------------------------------------------------------------------------
    def restore(self, state: bytes) -> None:
        """Restore a :meth:`~pregrasp.sim.scene_builder.SimScene.pack` snapshot of this world (e.g.
        :attr:`initial`); the speed limit's memory of the last step goes with it."""
        self.sim.unpack(state)
        self._expected = [None, None]

    def object_pose(self) -> np.ndarray:
        return self.sim.object_pose("object")

    def tip_positions(self) -> np.ndarray:
        """(2, 3) world positions of the thumb and index fingertip centres (the float32 values of
        their poses, read from one packed state)."""
        state, unpack = self._pack_state(), _POS.unpack_from
        return np.array([unpack(state, off) for off in self._tip_offsets])

    def clearance(self, centre_w: np.ndarray, T: np.ndarray | None = None) -> float:
        """Lower bound (m) on the distance from a world point to the object's collision parts
        (negative: the depth inside the nearest part); exact inside a part and on a face's side.
        ``T``: the object's pose if the caller has it (default: read now)."""
        T = self.object_pose() if T is None else T
        x = (np.asarray(centre_w, float) - T[:3, 3]) @ T[:3, :3]
        return float(min((P[:, :3] @ x + P[:, 3]).max() for P in self._planes))

    def environment_overlap(self, i: int) -> float:
        """How deep (m) fingertip ``i``'s sphere reaches into the scene's deepest box (<= 0: clear)."""
        c = np.asarray(self.bodies[i].entity_pose.p, float)
        return float(self.tip.radius_m - point_box_distance(c, *self._boxes))

    def place(self, i: int, point_w: np.ndarray, normal_w: np.ndarray, T: np.ndarray | None = None) -> None:
        """Put fingertip ``i`` on the surface point, at rest, touching from outside (``T``: the
        object's pose if the caller has it; placing a tip does not move the object).

        Point and normal come from the contact graph's decimated mesh, whose triangles can cut
        across an edge of the collision parts: on the foam brick a point 3.4 mm inside them, off
        along its triangle's normal by the tip radius, put the tip's centre 5 mm inside the brick.
        So the tip is moved out along the normal until it clears the parts by
        :data:`PLACE_CLEARANCE_M`; else PhysX pushes it out in one step and kicks the object
        (measured there: a 14.9 mm fingertip penetration at the start of a stage)."""
        n = np.asarray(normal_w, float)
        c = np.asarray(point_w, float) + self.tip.radius_m * n
        T = self.object_pose() if T is None else T
        for _ in range(4):  # the bound is exact on a face's side: one move usually clears it
            gap = self.clearance(c, T) - self.tip.radius_m
            if gap >= PLACE_CLEARANCE_M * 0.5:
                break
            c = c + (PLACE_CLEARANCE_M - gap) * n
        self._put(i, c)

    def park(self, i: int) -> None:
        self._put(i, PARK[i])

    def _put(self, i: int, centre) -> None:
        """Fingertip ``i``'s centre at ``centre`` (3,) world, at rest. A tip never turns (its
        rotation is locked), so its pose is the translation alone, built here directly: the
        general matrix check of :func:`~pregrasp.sim.sapien_pose.sapien_pose` took most of a
        placement's time (measured on a busy machine: 305 us a call against 10 us), for the same pose."""
        b = self.bodies[i]
        b.entity.pose = self._Pose(p=np.asarray(centre, np.float32))
        self._expected[i] = None
        b.set_linear_velocity(_ZERO3)
        b.set_angular_velocity(_ZERO3)

    def step(self, targets, active) -> None:
        """One physics step with the PD-like push of the active fingertips towards ``targets``
        ((2, 3) world, an array or nested lists); ``active`` (2,) bools. The forces applied are
        :meth:`applied_forces`. See :meth:`steps`."""
        self.steps([targets.tolist() if isinstance(targets, np.ndarray) else targets], active)

    def steps(self, targets: list, active) -> None:
        """One physics step per entry of ``targets`` (a list of (2, 3) nested lists, world), each
        with the push of the active fingertips (``active`` (2,) bools) towards it; afterwards
        :meth:`applied_forces` are the last step's forces.

        One Python frame for a whole stage, its lookups made once: this loop is most of a
        rollout's time besides PhysX's own step. Written with scalar arithmetic on Python floats:
        with two bodies, numpy's per-call overhead on 3-vectors costs more than the PhysX step
        itself (a bare step takes about 10 us), and arithmetic on numpy scalars costs about ten
        times that of floats (measured: 8.5 us against under 1 us per finger). The tips' positions
        and velocities come from one read of PhysX's packed state (about 1.4 us for both, against
        5.4 us for the two property reads per finger); they are the float32 values the properties
        return. The forces are those of the numpy expression ``-k (p - target) - c v`` on those
        float32 arrays, formed in float64; numpy forms the damping product ``c v`` in float32 (a
        float times a float32 array), which gives the same value whenever c is a power of two, as
        the configured 2 N s/m is: then the forces are bit-identical to the array form. PhysX
        receives them rounded to float32. With ``max_speed_m_s`` a free tip's force is then cut
        so that the step ends at that speed (module docstring), in the same scalar arithmetic.
        The NaN and speed guard of
        :meth:`~pregrasp.sim.scene_builder.SimScene.check_state` runs on the same read, the one
        after every ``guard_interval_steps``-th step (``packed_guard``: under 3 us against 34-40 us
        for asking the bodies)."""
        t = self.tip
        k, c, cap = t.k_N_per_m, t.damping_N_s_per_m, t.force_cap_N
        pack, unpack, physx_step, sim = self._pack_state, _POS_VEL.unpack_from, self._physx_step, self.sim
        every = sim.cfg.guard_interval_steps
        guard = self._guard or (lambda state: sim.check_state())
        vmax = t.max_speed_m_s
        vmax2 = None if vmax is None else float(vmax) ** 2
        a = self.dt / t.mass_kg  # m/s per N over one step
        tol2 = FREE_TOLERANCE_M_S ** 2
        expected = self._expected
        fingers = [(i, self._tip_offsets[i], self.bodies[i].add_force_torque) for i in (0, 1) if active[i]]
        forces = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
        due = False  # the guard checks the state after every tenth step, from the next step's read
        for tl in targets:
            state = pack()
            if due:
                guard(state)
                due = False
            for i, off, push in fingers:
                px, py, pz, vx, vy, vz = unpack(state, off)
                tx, ty, tz = tl[i]
                fx, fy, fz = -k * (px - tx) - c * vx, -k * (py - ty) - c * vy, -k * (pz - tz) - c * vz
                n = (fx * fx + fy * fy + fz * fz) ** 0.5
                if n > cap:
                    s = cap / n
                    fx, fy, fz = fx * s, fy * s, fz * s
                if vmax2 is not None:
                    e = expected[i]
                    if e is None or (vx - e[0]) ** 2 + (vy - e[1]) ** 2 + (vz - e[2]) ** 2 < tol2:
                        wx, wy, wz = vx + a * fx, vy + a * fy, vz + a * fz  # the velocity it would end with
                        w2 = wx * wx + wy * wy + wz * wz
                        if w2 > vmax2:
                            r = vmax / w2 ** 0.5
                            fx, fy, fz = (r * wx - vx) / a, (r * wy - vy) / a, (r * wz - vz) / a
                            n = (fx * fx + fy * fy + fz * fz) ** 0.5
                            if n > cap:  # braking from above the limit: at most the cap
                                s = cap / n
                                fx, fy, fz = fx * s, fy * s, fz * s
                    expected[i] = (vx + a * fx, vy + a * fy, vz + a * fz)
                forces[i] = f = (fx, fy, fz)
                push(f, _ZERO3)
            physx_step()
            sim.steps_taken += 1
            due = sim.steps_taken % every == 0
        if due:
            guard(pack())
        self.last_forces = forces

    def applied_forces(self) -> np.ndarray:
        """(2, 3) N: the forces of the last :meth:`step`, as PhysX received them (float32 values)."""
        return np.asarray(self.last_forces, np.float32).astype(np.float64)


def contact_summary(world: FingertipWorld) -> dict:
    """Contacts after the last step: deepest fingertip-object and object-environment
    penetration (m, >= 0), and whether each fingertip touches the object."""
    obj = world.obj_body
    tips = {id(b): i for i, b in enumerate(world.bodies)}
    pen_tip, pen_env = 0.0, 0.0
    touching = np.zeros(2, bool)
    for c in world.sim.scene.get_contacts():
        a, b = c.bodies
        if a is not obj and b is not obj:
            continue
        other = b if a is obj else a
        for pt in c.points:
            depth = max(0.0, -float(pt.separation))
            if id(other) in tips:
                pen_tip = max(pen_tip, depth)
                touching[tips[id(other)]] = True
            else:
                pen_env = max(pen_env, depth)
    return {"pen_tip": pen_tip, "pen_env": pen_env, "touching": touching}
