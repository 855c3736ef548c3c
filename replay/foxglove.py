"""Foxglove protobuf messages for the MCAP file: maps, obstacles, guides and robot poses.

These topics exist so that Foxglove shows a run without custom code; the canonical data lives on
the JSON topics. Grids store row 0 at the grid origin (the bottom of the map), as
:class:`~sharp_mj.core.maps.OccupancyMap` does.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Grid_pb2 import Grid
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector2_pb2 import Vector2
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from numpy.typing import NDArray

from sharp_mj.core.exceptions import ArgumentError, RecordingError
from sharp_mj.replay.model import Shapes
from sharp_mj.replay.paths import FRAME

MESSAGE_TYPES = (Grid, SceneUpdate, PoseInFrame, FrameTransforms)
"""Every Foxglove message type a recording uses."""


def timestamp(ns: int) -> Timestamp:
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _pose(position: NDArray[np.float64], quat_xyzw: NDArray[np.float64]) -> Pose:
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quat_xyzw)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


_GRID_TYPES: dict[str, tuple[Any, np.dtype[Any]]] = {
    "uint8": (PackedElementField.UINT8, np.dtype("<u1")),
    "int32": (PackedElementField.INT32, np.dtype("<i4")),
}


def grid(
    values: NDArray[np.generic],
    *,
    resolution: float,
    origin: tuple[float, float],
    field: str,
    ns: int = 0,
) -> Grid:
    """A ``uint8`` or ``int32`` grid, row 0 at ``origin`` (the bottom of the map)."""
    values = np.asarray(values)
    if values.dtype.name not in _GRID_TYPES or values.ndim != 2:
        raise ArgumentError(
            f"grid values must be 2D uint8 or int32, got {values.dtype} {values.shape}"
        )
    kind, little = _GRID_TYPES[values.dtype.name]
    rows, cols = values.shape
    return Grid(
        timestamp=timestamp(ns),
        frame_id=FRAME,
        pose=_pose(np.array([origin[0], origin[1], 0.0]), np.array([0.0, 0.0, 0.0, 1.0])),
        column_count=cols,
        cell_size=Vector2(x=resolution, y=resolution),
        row_stride=cols * little.itemsize,
        cell_stride=little.itemsize,
        fields=[PackedElementField(name=field, offset=0, type=kind)],
        data=np.ascontiguousarray(values, dtype=little).tobytes(),
    )


def grid_values(message: Grid) -> tuple[NDArray[np.generic], float, tuple[float, float]]:
    """The values, cell size in [m] and origin of a grid written by :func:`grid`."""
    if len(message.fields) != 1 or message.column_count <= 0:
        raise RecordingError("a grid message is malformed (expected one field and columns > 0)")
    kinds = {kind: little for kind, little in _GRID_TYPES.values()}
    little = kinds.get(message.fields[0].type)
    if little is None:
        raise RecordingError(
            f"a grid message has an unsupported field type {message.fields[0].type}"
        )
    flat = np.frombuffer(message.data, dtype=little)
    if flat.size % message.column_count:
        raise RecordingError("a grid message's data does not fill whole rows")
    values = flat.reshape(-1, message.column_count).astype(little.newbyteorder("="))
    origin = (message.pose.position.x, message.pose.position.y)
    return values, float(message.cell_size.x), origin


def boxes(shapes: Shapes, *, entity_id: str, ns: int = 0) -> SceneUpdate:
    """One scene entity with a cube per box."""
    cubes = [
        CubePrimitive(
            pose=_pose(c, q),
            size=Vector3(x=2 * float(s[0]), y=2 * float(s[1]), z=2 * float(s[2])),
            color=Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3])),
        )
        for c, q, s, rgba in zip(
            shapes.centers, shapes.quaternions, shapes.sizes, shapes.colors, strict=True
        )
    ]
    entity = SceneEntity(timestamp=timestamp(ns), frame_id=FRAME, id=entity_id, cubes=cubes)
    return SceneUpdate(entities=[entity])


def spheres(
    points: NDArray[np.float64],
    *,
    entity_id: str,
    diameter: float,
    rgba: tuple[float, ...],
    ns: int = 0,
) -> SceneEntity:
    color = Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    size = Vector3(x=diameter, y=diameter, z=diameter)
    unit = np.array([0.0, 0.0, 0.0, 1.0])
    prims = [SpherePrimitive(pose=_pose(p, unit), size=size, color=color) for p in points]
    return SceneEntity(timestamp=timestamp(ns), frame_id=FRAME, id=entity_id, spheres=prims)


def line_strip(
    points: NDArray[np.float64], *, entity_id: str, rgba: tuple[float, ...], ns: int = 0
) -> SceneUpdate:
    line = LinePrimitive(
        type=LinePrimitive.LINE_STRIP,
        pose=_pose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])),
        thickness=0.04,
        scale_invariant=False,
        points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points],
        color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
    )
    entity = SceneEntity(timestamp=timestamp(ns), frame_id=FRAME, id=entity_id, lines=[line])
    return SceneUpdate(entities=[entity])


class PoseEncoder:
    """Serialises the robot's base pose and body transforms, reusing message objects."""

    def __init__(self, body_names: tuple[str, ...]) -> None:
        self._pose = PoseInFrame(frame_id=FRAME)
        self._tf = FrameTransforms(
            transforms=[FrameTransform(parent_frame_id=FRAME, child_frame_id=n) for n in body_names]
        )

    def encode(
        self, ns: int, positions: NDArray[np.float64], quats: NDArray[np.float64]
    ) -> tuple[bytes, bytes]:
        """``PoseInFrame`` of the first body and ``FrameTransforms`` of all, for one step."""
        sec, nanos = divmod(ns, 1_000_000_000)
        pose = self._pose
        pose.timestamp.seconds, pose.timestamp.nanos = sec, nanos
        _set_pose(pose.pose.position, pose.pose.orientation, positions[0], quats[0])
        for tf, p, q in zip(self._tf.transforms, positions, quats, strict=True):
            tf.timestamp.seconds, tf.timestamp.nanos = sec, nanos
            _set_pose(tf.translation, tf.rotation, p, q)
        return pose.SerializeToString(), self._tf.SerializeToString()


def _set_pose(v: Vector3, r: Quaternion, p: NDArray[np.float64], q: NDArray[np.float64]) -> None:
    v.x, v.y, v.z = float(p[0]), float(p[1]), float(p[2])
    r.x, r.y, r.z, r.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
