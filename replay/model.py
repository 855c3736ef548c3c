"""The compiled world as the sinks and replay tools see it: bodies to track, shapes, obstacles.

Sinks receive only ``qpos`` per step; :class:`SceneModel` turns it into body poses with
``mj_kinematics`` on a private ``MjData`` (about a microsecond per step), so the same code serves
the live sinks (built from a :class:`~sharp_mj.core.world.World`) and the replay tools (built from the
MJCF stored in a recording). Planar robots track their base body only; arms track every robot body
(the Fetch arm's links).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Robot, RobotBinding
from sharp_mj.core.world import OBSTACLE_PREFIX, World

_GEOM = mujoco.mjtGeom


@dataclass(frozen=True, eq=False)
class Shapes:
    """Geoms of one kind, in the frame of the body that carries them.

    Attributes:
        kind: ``"box"``, ``"sphere"``, ``"ellipsoid"``, ``"cylinder"`` or ``"capsule"``.
        centers: ``(n, 3)`` positions in [m].
        quaternions: ``(n, 4)`` rotations, ``(x, y, z, w)``.
        sizes: ``(n, 3)`` MuJoCo ``geom_size`` (half extents, or radius and half length).
        colors: ``(n, 4)`` RGBA in [0, 1].
    """

    kind: str
    centers: NDArray[np.float64]
    quaternions: NDArray[np.float64]
    sizes: NDArray[np.float64]
    colors: NDArray[np.float32]


_KINDS = {
    int(_GEOM.mjGEOM_BOX): "box",
    int(_GEOM.mjGEOM_SPHERE): "sphere",
    int(_GEOM.mjGEOM_ELLIPSOID): "ellipsoid",
    int(_GEOM.mjGEOM_CYLINDER): "cylinder",
    int(_GEOM.mjGEOM_CAPSULE): "capsule",
}


def wxyz_to_xyzw(quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """MuJoCo ``(w, x, y, z)`` quaternions as ``(x, y, z, w)`` (Rerun, Foxglove)."""
    return np.concatenate([quat[..., 1:], quat[..., :1]], axis=-1)


@dataclass(frozen=True, eq=False)
class SceneModel:
    """A compiled world plus the robot that lives in it.

    Attributes:
        model: The compiled model (the sinks never step it).
        robot: The robot.
        occupancy: The occupancy map of navigation worlds.
        name: The scene's name.
        xml: The world's MJCF, when known.
    """

    model: mujoco.MjModel
    robot: Robot
    occupancy: OccupancyMap | None = None
    name: str = ""
    xml: str | None = None
    _data: mujoco.MjData = field(init=False, repr=False)
    _binding: RobotBinding = field(init=False, repr=False)
    _bodies: NDArray[np.int64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        binding = self.robot.bind(self.model)
        if self.robot.kind == "arm":
            bodies = np.asarray(binding.body_ids, dtype=np.int64)
        else:
            bodies = np.array([self.model.body(self.robot.root_body).id], dtype=np.int64)
        object.__setattr__(self, "_data", mujoco.MjData(self.model))
        object.__setattr__(self, "_binding", binding)
        object.__setattr__(self, "_bodies", bodies)

    @classmethod
    def from_world(cls, world: World) -> SceneModel:
        return cls(world.model, world.robot, world.scene.occupancy, world.scene.name)

    @classmethod
    def from_xml(
        cls, xml: str, robot: Robot, *, occupancy: OccupancyMap | None = None, name: str = ""
    ) -> SceneModel:
        return cls(mujoco.MjModel.from_xml_string(xml), robot, occupancy, name, xml)

    # -- bodies ----------------------------------------------------------------------------------
    @property
    def tracked_bodies(self) -> NDArray[np.int64]:
        """Body ids whose poses are logged: the base of a planar robot, every body of an arm."""
        return self._bodies

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(self.model.body(int(b)).name or f"body{b}" for b in self.tracked_bodies)

    def poses(self, qpos: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World poses of the tracked bodies for each row of ``qpos``.

        Returns:
            ``(n, b, 3)`` positions in [m] and ``(n, b, 4)`` quaternions ``(x, y, z, w)``.
        """
        rows = np.asarray(qpos, dtype=float).reshape(-1, self.model.nq)
        bodies, model, data = self._bodies, self.model, self._data
        pos = np.empty((rows.shape[0], bodies.size, 3))
        quat = np.empty((rows.shape[0], bodies.size, 4))
        q, xpos, xquat = data.qpos, data.xpos, data.xquat  # views into the MjData buffers
        for i in range(rows.shape[0]):
            q[:] = rows[i]
            mujoco.mj_kinematics(model, data)
            pos[i] = xpos[bodies]
            quat[i] = xquat[bodies]
        return pos, wxyz_to_xyzw(quat)

    def shapes(self) -> dict[str, list[Shapes]]:
        """The robot's geoms grouped by the tracked body that carries them (at ``qpos0``).

        Geoms of untracked bodies (a planar robot's wheels) are expressed in the frame of their
        nearest tracked ancestor. Meshes and planes are left out.
        """
        m, data = self.model, self._data
        data.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, data)
        tracked = [int(b) for b in self.tracked_bodies]
        out: dict[str, list[Shapes]] = {}
        for body, name in zip(tracked, self.body_names, strict=True):
            rows: dict[str, list[tuple[NDArray[np.float64], ...]]] = {}
            inv = np.empty(4)
            mujoco.mju_negQuat(inv, data.xquat[body])
            for g in self._binding.geom_ids:
                kind = _KINDS.get(int(m.geom_type[g]))
                if kind is None or _carrier(m, int(m.geom_bodyid[g]), tracked) != body:
                    continue
                rel = np.empty(3)
                mujoco.mju_rotVecQuat(rel, data.geom_xpos[g] - data.xpos[body], inv)
                gq = np.empty(4)
                mujoco.mju_mat2Quat(gq, data.geom_xmat[g])
                lq = np.empty(4)
                mujoco.mju_mulQuat(lq, inv, gq)
                rows.setdefault(kind, []).append((rel, lq, m.geom_size[g].copy(), m.geom_rgba[g]))
            out[name] = [
                Shapes(
                    kind,
                    np.array([r[0] for r in group]),
                    wxyz_to_xyzw(np.array([r[1] for r in group])),
                    np.array([r[2] for r in group]),
                    np.array([r[3] for r in group], dtype=np.float32),
                )
                for kind, group in rows.items()
            ]
        return out

    # -- static scene ------------------------------------------------------------------------
    def obstacles(self) -> Shapes:
        """The obstacle boxes (boundary walls included) in world coordinates."""
        m, data = self.model, self._data
        mujoco.mj_kinematics(m, data)
        ids = [g for g in range(m.ngeom) if (m.geom(g).name or "").startswith(OBSTACLE_PREFIX)]
        quats = np.empty((len(ids), 4))
        for i, g in enumerate(ids):
            mujoco.mju_mat2Quat(quats[i], data.geom_xmat[g])
        return Shapes(
            "box",
            np.array(data.geom_xpos[ids]).reshape(-1, 3),
            wxyz_to_xyzw(quats).reshape(-1, 4),
            np.array(m.geom_size[ids]).reshape(-1, 3),
            np.array(m.geom_rgba[ids], dtype=np.float32).reshape(-1, 4),
        )

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the scene in [m]."""
        if self.occupancy is not None:
            return self.occupancy.bounds
        m, data = self.model, self._data
        mujoco.mj_kinematics(m, data)
        xy = data.geom_xpos[:, :2]
        return (
            float(xy[:, 0].min()) - 1,
            float(xy[:, 0].max()) + 1,
            float(xy[:, 1].min()) - 1,
            float(xy[:, 1].max()) + 1,
        )

    def guide_points(
        self, points: NDArray[np.float64], *, height: float = 0.05
    ) -> NDArray[np.float64]:
        """A guide's configurations as 3D points: the base position, or an arm's end effector."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if self.robot.kind != "arm":
            return np.column_stack([points[:, 0], points[:, 1], np.full(len(points), height)])
        ee = getattr(self._binding, "end_effector_position", None)
        out = np.empty((len(points), 3))
        data = self._data
        for i, q in enumerate(points):
            self._binding.set_configuration(data, q)
            mujoco.mj_kinematics(self.model, data)
            out[i] = ee(data) if ee is not None else data.xpos[self.tracked_bodies[-1]]
        return out


def _carrier(model: mujoco.MjModel, body: int, tracked: list[int]) -> int:
    """The nearest tracked ancestor of ``body`` (itself included), or -1."""
    while body >= 0:
        if body in tracked:
            return body
        if body == 0:
            return -1
        body = int(model.body_parentid[body])
    return -1
