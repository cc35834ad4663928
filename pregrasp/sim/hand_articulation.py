"""The floating Shadow Hand as a SAPIEN articulation: loading, joint mapping, PD drives.

Frames and units: world frame z up, metres, radians. ``q`` is always in
``hand.meta.joint_names`` order (the pinocchio order; SAPIEN orders its joints breadth-first,
so the two are mapped by name). With ``fix_root=True`` the massless ``hand_root`` link is
welded to the world at ``root_pose`` (identity by default), so ``q[:3]`` are world
translations and the fingertip positions equal ``hand.kinematics.forward(q)``.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from xml.etree import ElementTree as ET

import numpy as np

from pregrasp.errors import AssetError, PregraspError, SimulationError
from pregrasp.sim.sapien_pose import sapien_pose

warnings.filterwarnings("ignore", message="Failed to find system libvulkan")

N_WRIST_TRANSLATION = 3
N_WRIST = 6


@dataclass(frozen=True)
class HandDriveConfig:
    """PD gains of the hand's joint drives (PhysX implicit drives, ``mode='force'``)."""

    wrist_translation_stiffness_n_m: float = 5.0e3
    wrist_translation_damping_n_s_m: float = 1.0e2
    wrist_rotation_stiffness_nm_rad: float = 5.0e2
    wrist_rotation_damping_nm_s_rad: float = 5.0
    finger_stiffness_nm_rad: float = 10.0
    finger_damping_nm_s_rad: float = 0.3
    joint_friction: float = 0.0
    """Coulomb joint friction (SAPIEN's default is 0.05; URDF ``<dynamics>`` is not applied)."""
    hand_gravity: bool = False
    """Whether gravity acts on the hand links. Off by default: the wrist is a floating, driven
    base, so the hand holds its pose without sagging."""


def urdf_without_visuals(urdf_path) -> str:
    """URDF text with every ``<visual>`` removed (SAPIEN's loader needs a renderer for them)."""
    root = ET.parse(urdf_path).getroot()
    for link in root.findall("link"):
        for v in link.findall("visual"):
            link.remove(v)
    return ET.tostring(root, encoding="unicode")


def _joint_efforts(urdf_path) -> dict[str, float]:
    out = {}
    for j in ET.parse(urdf_path).getroot().findall("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get("effort") is not None:
            out[j.get("name")] = float(lim.get("effort"))
    return out


class SimHand:
    """One hand articulation in a :class:`~pregrasp.sim.scene_builder.SimScene`.

    Build it through ``SimScene.add_hand``. All ``q`` arrays are (28,) in
    ``hand.meta.joint_names`` order; positions (5, 3) in metres, world frame.
    """

    def __init__(self, scene, hand, cfg, q0, fix_root: bool = True, root_pose=None,
                 drive: HandDriveConfig | None = None, group_id: int = 1, name: str = "hand"):
        self.hand = hand
        self.drive = drive or HandDriveConfig()
        self.name = name
        urdf = str(hand.urdf)
        loader = scene.create_urdf_loader()
        loader.set_material(cfg.static_friction, cfg.dynamic_friction, cfg.restitution)
        loader.set_density(hand.meta.density_kg_m3)  # only for links without an inertial (none)
        loader.package_dir = None  # what URDFLoader.parse() sets before parsing
        loader.urdf_dir = os.path.dirname(urdf)
        loader.ignore_pairs = []  # collision filtering is done below, from the metadata
        try:
            builders, actors, _ = loader._parse_urdf(urdf_without_visuals(urdf))  # private in 3.0.3
        except Exception as exc:  # noqa: BLE001 - urchin/SAPIEN raise many unrelated types
            raise AssetError(f"SAPIEN could not parse the hand URDF ({exc})", path=urdf) from None
        if len(builders) != 1 or actors:
            raise AssetError(f"expected one articulation in the hand URDF, got {len(builders)} and "
                             f"{len(actors)} loose links", path=urdf)
        for lb in builders[0].link_builders:
            lb.visual_records.clear()
        builders[0].set_initial_pose(sapien_pose(np.eye(4) if root_pose is None else root_pose, "hand root pose"))
        self.articulation = builders[0].build(fix_root_link=fix_root)
        self.articulation.set_name(name)
        art = self.articulation
        art.set_solver_position_iterations(cfg.solver_position_iterations)
        art.set_solver_velocity_iterations(cfg.solver_velocity_iterations)

        sim_names = [j.name for j in art.get_active_joints()]
        names = list(hand.meta.joint_names)
        if sorted(sim_names) != sorted(names):
            raise AssetError(f"SAPIEN joints {sorted(sim_names)} differ from the metadata joints", path=urdf)
        self._to_sim = np.array([names.index(n) for n in sim_names])  # sim[i] = q[_to_sim[i]]
        self._joints = dict(zip(sim_names, art.get_active_joints()))
        self._links = {link.name: link for link in art.get_links()}
        missing = [f for f in hand.meta.fingertip_frames if f not in self._links]
        if missing:
            raise AssetError(f"fingertip links {missing} not in the articulation", path=urdf)
        self._tips = [self._links[f] for f in hand.meta.fingertip_frames]

        self._set_drives(_joint_efforts(urdf))
        for link in art.get_links():
            link.set_disable_gravity(not self.drive.hand_gravity)
            for s in link.collision_shapes:
                s.set_contact_offset(cfg.contact_offset_m)
                s.set_rest_offset(cfg.rest_offset_m)
        self.excluded_bit_pairs = self._filter_self_collisions(group_id)
        self.set_q(q0)

    # -- set-up ------------------------------------------------------------------------------
    def _set_drives(self, efforts: dict[str, float]) -> None:
        d = self.drive
        for i, (name, j) in enumerate(self._joints.items()):
            k = int(self._to_sim[i])
            if k < N_WRIST_TRANSLATION:
                kp, kd = d.wrist_translation_stiffness_n_m, d.wrist_translation_damping_n_s_m
            elif k < N_WRIST:
                kp, kd = d.wrist_rotation_stiffness_nm_rad, d.wrist_rotation_damping_nm_s_rad
            else:
                kp, kd = d.finger_stiffness_nm_rad, d.finger_damping_nm_s_rad
            j.set_drive_properties(kp, kd, force_limit=efforts.get(name, 3.4e38), mode="force")
            j.set_friction(d.joint_friction)

    def _filter_self_collisions(self, group_id: int) -> int:
        """Collision groups: g3 = this hand's id, one shared g2 bit per excluded link pair.

        PhysX already ignores direct parent-child pairs, so those need no bit. Returns the
        number of bits used (at most 32)."""
        if not 1 <= group_id <= 0xFFFF:
            raise SimulationError(f"hand collision group id must be in [1, 65535], got {group_id}")
        for link in self._links.values():
            for s in link.collision_shapes:
                g = s.get_collision_groups()
                g[2], g[3] = 0, group_id
                s.set_collision_groups(g)
        bit = 0
        for a, b in self.hand.meta.self_collision_exclude:
            la, lb = self._links.get(a), self._links.get(b)
            if la is None or lb is None:
                raise AssetError(f"self-collision pair ({a}, {b}) names a link not in the hand", path=self.hand.urdf)
            if la.parent is lb or lb.parent is la or not la.collision_shapes or not lb.collision_shapes:
                continue
            if bit == 32:
                raise AssetError("more than 32 non-adjacent self-collision exclusions", path=self.hand.urdf)
            for link in (la, lb):
                for s in link.collision_shapes:
                    g = s.get_collision_groups()
                    g[2] |= 1 << bit
                    s.set_collision_groups(g)
            bit += 1
        return bit

    # -- joint state -------------------------------------------------------------------------
    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, float)
        if q.shape != (len(self._to_sim),) or not np.isfinite(q).all():
            raise PregraspError(f"hand q must be a finite ({len(self._to_sim)},) array, got shape {q.shape}")
        return q

    def set_q(self, q, hold: bool = True) -> None:
        """Teleport the joints to ``q`` with zero joint velocity; with ``hold`` the drive
        targets become ``q`` too, so the hand stays there."""
        q = self._check_q(q)
        self.articulation.set_qpos(q[self._to_sim].astype(np.float32))
        self.articulation.set_qvel(np.zeros(len(q), np.float32))
        if hold:
            self.set_targets(q)

    def q(self) -> np.ndarray:
        """(28,) current joint positions."""
        out = np.empty(len(self._to_sim))
        out[self._to_sim] = self.articulation.get_qpos()
        return out

    def qvel(self) -> np.ndarray:
        """(28,) current joint velocities (m/s, rad/s)."""
        out = np.empty(len(self._to_sim))
        out[self._to_sim] = self.articulation.get_qvel()
        return out

    def set_targets(self, q, qvel=None) -> None:
        """PD position targets (and optional velocity targets, default 0) in ``q`` order."""
        q = self._check_q(q)
        qv = np.zeros_like(q) if qvel is None else self._check_q(qvel)
        for i, j in enumerate(self._joints.values()):
            k = self._to_sim[i]
            j.set_drive_target(float(q[k]))
            j.set_drive_velocity_target(float(qv[k]))

    def targets(self) -> np.ndarray:
        """(28,) current PD position targets."""
        out = np.empty(len(self._to_sim))
        for i, j in enumerate(self._joints.values()):
            out[self._to_sim[i]] = float(np.asarray(j.drive_target).reshape(-1)[0])
        return out

    # -- link poses --------------------------------------------------------------------------
    def fingertip_positions(self) -> np.ndarray:
        """(5, 3) world positions of the ``*_tip`` links, ``meta.fingertip_frames`` order."""
        return np.array([t.entity_pose.p for t in self._tips], float)

    def link_pose(self, name: str) -> np.ndarray:
        """(4, 4) world <- link frame of one link (URDF link frame)."""
        if name not in self._links:
            raise PregraspError(f"unknown hand link '{name}'; valid: {', '.join(sorted(self._links))}")
        return np.asarray(self._links[name].entity_pose.to_transformation_matrix(), float)

    @property
    def links(self):
        return list(self._links.values())
