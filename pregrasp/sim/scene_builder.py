"""Build and run one physics scene: ground, static boxes, dynamic objects, the hand.

Frames and units: world frame z up (the ground plane is z = 0), metres, seconds, kilograms.
Poses are (4, 4) homogeneous matrices ``world <- body frame``; an object's body frame is its
:class:`~pregrasp.geometry.processed_object.ProcessedObject` frame (the frame of ``parts``).
SAPIEN stores poses and velocities in float32.

Usage::

    sim = build_scene(PhysicsConfig(), boxes=[wall])
    sim.add_object(processed, pose, "apple")
    sim.add_hand(hand, q0)
    sim.step(250)                      # one second at the default 250 Hz
    state = sim.pack(); ...; sim.unpack(state)

``sapien`` (CPU PhysX only; no renderer is created) is imported when a scene is built.
"""

from __future__ import annotations

import math
import struct
import warnings
from dataclasses import dataclass, field

import numpy as np

from pregrasp.errors import AssetError, PregraspError, SimulationError
from pregrasp.hand.hand_geometry import Box
from pregrasp.sim.physics_config import PhysicsConfig
from pregrasp.sim.sapien_pose import sapien_pose

BODY_FLOATS = 13
"""float32 values per rigid dynamic body in PhysX's packed state (:meth:`SimScene.packed_guard`)."""

warnings.filterwarnings("ignore", message="Failed to find system libvulkan")


def _sapien():
    import sapien

    return sapien


def principal_inertia(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (3,) and the rotation (3, 3) body <- principal axes (det +1) of a
    symmetric inertia tensor; what PhysX wants as ``inertia`` and ``cmass_local_pose.q``."""
    inertia = np.asarray(inertia, float)
    eigs, vecs = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(vecs) < 0:
        vecs[:, 2] = -vecs[:, 2]
    return eigs, vecs


@dataclass
class SimScene:
    """A built scene. Create with :func:`build_scene`; do not construct directly."""

    cfg: PhysicsConfig
    scene: object  # sapien.Scene with one PhysxCpuSystem
    boxes: dict = field(default_factory=dict)  # name -> PhysxRigidStaticComponent
    objects: dict = field(default_factory=dict)  # name -> PhysxRigidDynamicComponent
    hands: list = field(default_factory=list)  # SimHand
    ground: object = None  # PhysxRigidStaticComponent of the z = 0 plane, if any
    steps_taken: int = 0

    @property
    def system(self):
        return self.scene.physx_system

    def _material(self, static_mu: float, dynamic_mu: float):
        return _sapien().physx.PhysxMaterial(float(static_mu), float(dynamic_mu), self.cfg.restitution)

    def _shape_setup(self, shape) -> None:
        shape.set_contact_offset(self.cfg.contact_offset_m)
        shape.set_rest_offset(self.cfg.rest_offset_m)

    def _check_name(self, name: str) -> None:
        if not name or name in self.objects or name in self.boxes or name == "ground":
            raise PregraspError(f"body name '{name}' is empty or already used in this scene")

    # -- building ----------------------------------------------------------------------------
    def add_box(self, box: Box, name: str | None = None):
        """A static box (environment geometry: table, wall, shelf) with the default material."""
        sapien = _sapien()
        name = name or f"box_{len(self.boxes)}"
        self._check_name(name)
        he = np.asarray(box.half_extents_m, float)
        if he.shape != (3,) or not (he > 0).all():
            raise PregraspError(f"box '{name}' half extents must be three positive numbers, got {he.tolist()}")
        body = sapien.physx.PhysxRigidStaticComponent()
        shape = sapien.physx.PhysxCollisionShapeBox(he.astype(np.float32), self._material(
            self.cfg.static_friction, self.cfg.dynamic_friction))
        self._shape_setup(shape)
        body.attach(shape)
        self._add_entity(body, name, sapien_pose(box.pose, f"box '{name}' pose"))
        self.boxes[name] = body
        return body

    def add_object(self, processed, pose, name: str):
        """A dynamic rigid body from ``processed.parts`` (each part's convex hull is cooked by
        PhysX) with the object's real mass, centre of mass and inertia, and its ``friction_mu``
        (static and dynamic). ``pose``: (4, 4) world <- object frame."""
        sapien = _sapien()
        P = sapien.physx
        self._check_name(name)
        mass = float(processed.mass_kg)
        com = np.asarray(processed.center_of_mass, float)
        eigs, axes = principal_inertia(processed.inertia)
        if not (mass > 0 and np.isfinite(com).all() and np.isfinite(eigs).all() and (eigs > 0).all()):
            raise AssetError(f"object '{processed.object_id}' has invalid mass properties "
                             f"(mass {mass}, principal inertia {eigs.tolist()})")
        if not processed.parts:
            raise AssetError(f"object '{processed.object_id}' has no collision parts")
        body = P.PhysxRigidDynamicComponent()
        material = self._material(processed.friction_mu, processed.friction_mu)
        for verts, _faces in processed.parts:
            shape = P.PhysxCollisionShapeConvexMesh(np.asarray(verts, np.float32), [1.0, 1.0, 1.0], material)
            self._shape_setup(shape)
            body.attach(shape)
        frame = np.eye(4)
        frame[:3, :3], frame[:3, 3] = axes, com
        body.set_mass(mass)
        body.set_cmass_local_pose(sapien.Pose(frame))
        body.set_inertia(eigs.astype(np.float32))
        body.set_solver_position_iterations(self.cfg.solver_position_iterations)
        body.set_solver_velocity_iterations(self.cfg.solver_velocity_iterations)
        self._add_entity(body, name, sapien_pose(pose, f"object '{name}' pose"))
        self.objects[name] = body
        return body

    def add_sphere(self, radius_m: float, mass_kg: float, pose, name: str, friction_mu: float,
                   gravity: bool = True, lock_rotation: bool = False):
        """A dynamic sphere (a fingertip body for the planner), registered like an object so
        that pack/unpack and the explosion guard cover it. ``lock_rotation``: it translates only
        (a fingertip pad does not roll; a free 1 cm sphere spun up to 3,000 rad/s on contact
        friction and tripped the guard)."""
        sapien = _sapien()
        P = sapien.physx
        self._check_name(name)
        body = P.PhysxRigidDynamicComponent()
        shape = P.PhysxCollisionShapeSphere(float(radius_m), self._material(friction_mu, friction_mu))
        self._shape_setup(shape)
        body.attach(shape)
        body.set_mass(float(mass_kg))
        i = 0.4 * float(mass_kg) * float(radius_m) ** 2
        body.set_inertia(np.array([i, i, i], np.float32))
        body.set_disable_gravity(not gravity)
        if lock_rotation:
            body.set_locked_motion_axes([False, False, False, True, True, True])
        body.set_solver_position_iterations(self.cfg.solver_position_iterations)
        body.set_solver_velocity_iterations(self.cfg.solver_velocity_iterations)
        self._add_entity(body, name, sapien_pose(pose, f"sphere '{name}' pose"))
        self.objects[name] = body
        return body

    def add_hand(self, hand, q0, fix_root: bool = True, root_pose=None, drive=None):
        """The floating hand as an articulation (see :mod:`pregrasp.sim.hand_articulation`),
        joints at ``q0`` ((28,), ``hand.meta.joint_names`` order) and PD targets at ``q0``."""
        from pregrasp.sim.hand_articulation import SimHand

        h = SimHand(self.scene, hand, self.cfg, q0, fix_root=fix_root, root_pose=root_pose,
                    drive=drive, group_id=len(self.hands) + 1, name=f"hand_{len(self.hands)}")
        self.hands.append(h)
        return h

    def _add_entity(self, component, name: str, pose) -> None:
        entity = _sapien().Entity()
        entity.name = name
        component.name = name
        entity.add_component(component)
        entity.pose = pose
        self.scene.add_entity(entity)

    # -- the hand (single-hand shortcuts) ---------------------------------------------------
    @property
    def hand(self):
        if len(self.hands) != 1:
            raise PregraspError(f"scene has {len(self.hands)} hands; use scene.hands[i]")
        return self.hands[0]

    def set_hand_q(self, q, hold: bool = True) -> None:
        """Teleport the hand to ``q`` (28,) with zero velocity (and PD targets = q if hold)."""
        self.hand.set_q(q, hold=hold)

    def hand_q(self) -> np.ndarray:
        """(28,) hand joint positions, ``meta.joint_names`` order."""
        return self.hand.q()

    def set_hand_targets(self, q, qvel=None) -> None:
        """PD targets (28,) of the hand's joint drives."""
        self.hand.set_targets(q, qvel)

    def fingertip_positions(self) -> np.ndarray:
        """(5, 3) world fingertip positions, thumb to little."""
        return self.hand.fingertip_positions()

    # -- state ------------------------------------------------------------------------------
    def object_pose(self, name: str) -> np.ndarray:
        """(4, 4) world <- object frame."""
        return np.asarray(self._object(name).entity_pose.to_transformation_matrix(), float)

    def object_velocity(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Linear (3,) m/s of the centre of mass and angular (3,) rad/s, world frame."""
        body = self._object(name)
        return np.asarray(body.linear_velocity, float), np.asarray(body.angular_velocity, float)

    def set_object_pose(self, name: str, pose) -> None:
        self._object(name).entity.pose = sapien_pose(pose, f"object '{name}' pose")

    def set_object_velocity(self, name: str, linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0)) -> None:
        body = self._object(name)
        body.set_linear_velocity(np.asarray(linear, np.float32))
        body.set_angular_velocity(np.asarray(angular, np.float32))

    def _object(self, name: str):
        if name not in self.objects:
            raise PregraspError(f"unknown object '{name}'; valid: {', '.join(sorted(self.objects)) or '(none)'}")
        return self.objects[name]

    def pack(self, canonical: bool = False) -> bytes:
        """Opaque snapshot of every body's pose and velocity and every articulation's root
        pose, joint positions, velocities and drive targets.

        PhysX caches (contact warm starts, sleep state) are not in it, so a replay from
        :meth:`unpack` can differ slightly from the uninterrupted run; with ``canonical=True``
        the live scene is reset to the snapshot at once, so that continuing now and every later
        replay from the snapshot are bit-identical."""
        state = self.system.pack()
        if canonical:
            self.system.unpack(state)
        return state

    def unpack(self, state: bytes) -> None:
        """Restore a :meth:`pack` snapshot of this scene (or of an identically built one)."""
        self.system.unpack(state)

    # -- stepping and the guard -------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of ``cfg.timestep_s``; checks the state every
        ``cfg.guard_interval_steps`` steps and at the end (raises :class:`SimulationError`)."""
        every = self.cfg.guard_interval_steps
        for i in range(int(n)):
            self.scene.step()
            self.steps_taken += 1
            if (i + 1) % every == 0 or i + 1 == n:
                self.check_state()

    def check_state(self) -> None:
        """Raise :class:`SimulationError` if any body or link has a non-finite pose or
        velocity, or moves faster than the config's bounds."""
        for name, body in self.objects.items():
            self._check_body(f"object '{name}'", body)
        for h in self.hands:
            art = h.articulation
            for what, arr in (("joint positions", art.get_qpos()), ("joint velocities", art.get_qvel())):
                if not np.isfinite(arr).all():
                    self._fail(f"{h.name} has non-finite {what}")
            for link in h.links:
                self._check_body(f"{h.name} link '{link.name}'", link)

    def packed_guard(self):
        """A check of a :meth:`pack` snapshot equal to :meth:`check_state` (the same bodies in the
        same order, the same tests on the same values, the same errors), or None where the
        snapshot holds more than rigid bodies (a hand's articulation). ``guard(state)`` raises
        :class:`SimulationError`.

        Why: a rollout already packs the state every step to read its fingertips, while
        :meth:`check_state` asks each body for its pose and velocities (measured: 34-40 us for the
        planner's object and two fingertips, every tenth step, against under 3 us from the
        snapshot). PhysX packs each rigid dynamic body as 13 float32 values: the entity pose's
        quaternion (w x y z) and position, then the linear and angular velocity, the values the
        properties return (tested). The guard knows the bodies present when it is made: make it
        after the last body is added (a snapshot of another size is a ``struct.error``, never a
        silent misread)."""
        if self.hands:
            return None
        dyn = list(self.system.rigid_dynamic_components)
        layout = struct.Struct(f"{BODY_FLOATS * len(dyn)}f")
        if len(self.system.pack()) != layout.size:
            return None
        where = {id(d): BODY_FLOATS * j for j, d in enumerate(dyn)}
        bodies = [(f"object '{name}'", where[id(body)]) for name, body in self.objects.items()]
        unpack, check = layout.unpack, self._check_values

        def guard(state: bytes) -> None:
            v = unpack(state)
            for what, b in bodies:
                check(what, v[b:b + 7], v[b + 7:b + 10], v[b + 10:b + 13])

        return guard

    def _check_body(self, what: str, body) -> None:
        pose = body.entity_pose
        self._check_values(what, pose.p.tolist() + pose.q.tolist(), body.linear_velocity.tolist(),
                           body.angular_velocity.tolist())

    def _check_values(self, what: str, pose, linear, angular) -> None:
        """The guard's tests of one body: its pose (7 floats), linear and angular velocity (3 each).
        On Python floats: called every few steps of every rollout, where numpy's per-call
        overhead on 3-vectors cost more than the physics step (a check of the planner's object
        and two fingertips: 83-92 us on numpy, 16 us on floats)."""
        if not all(map(math.isfinite, pose)):
            self._fail(f"{what} has a non-finite pose")
        v = math.hypot(*linear)
        w = math.hypot(*angular)
        if not (math.isfinite(v) and math.isfinite(w)):
            self._fail(f"{what} has a non-finite velocity")
        if v > self.cfg.max_linear_speed_m_s:
            self._fail(f"{what} moves at {v:.3g} m/s > max_linear_speed_m_s {self.cfg.max_linear_speed_m_s:g}")
        if w > self.cfg.max_angular_speed_rad_s:
            self._fail(f"{what} spins at {w:.3g} rad/s > max_angular_speed_rad_s "
                       f"{self.cfg.max_angular_speed_rad_s:g}")

    def _fail(self, why: str) -> None:
        t = self.steps_taken * self.cfg.timestep_s
        raise SimulationError(f"simulation exploded after {self.steps_taken} steps ({t:.3f} s): {why}")


def build_scene(cfg: PhysicsConfig | None = None, boxes: list[Box] | tuple = (), ground: bool = True) -> SimScene:
    """A CPU PhysX scene with ``cfg`` applied, an optional ground plane at z = 0 and the given
    static boxes (named ``box_0``, ``box_1``, ...)."""
    sapien = _sapien()
    P = sapien.physx
    cfg = cfg or PhysicsConfig()
    # process-wide PhysX defaults, read when the system / shapes / bodies are created
    P.set_scene_config(gravity=np.asarray(cfg.gravity_m_s2, np.float32))
    P.set_default_material(cfg.static_friction, cfg.dynamic_friction, cfg.restitution)
    P.set_shape_config(contact_offset=cfg.contact_offset_m, rest_offset=cfg.rest_offset_m)
    P.set_body_config(solver_position_iterations=cfg.solver_position_iterations,
                      solver_velocity_iterations=cfg.solver_velocity_iterations)
    # never sapien.Scene() without systems: it needs a GPU and crashes the process later
    scene = sapien.Scene([P.PhysxCpuSystem()])
    scene.set_timestep(cfg.timestep_s)
    sim = SimScene(cfg=cfg, scene=scene)
    if ground:
        body = P.PhysxRigidStaticComponent()
        plane = P.PhysxCollisionShapePlane(sim._material(cfg.static_friction, cfg.dynamic_friction))
        plane.set_local_pose(sapien.Pose(q=[0.7071068, 0, -0.7071068, 0]))  # plane normal +x -> +z
        sim._shape_setup(plane)
        body.attach(plane)
        sim._add_entity(body, "ground", sapien.Pose())
        sim.ground = body
    for i, box in enumerate(boxes):
        sim.add_box(box, f"box_{i}")
    return sim
