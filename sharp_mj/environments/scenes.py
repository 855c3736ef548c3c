"""The manipulation environments M1 and M2 (paper Sec. 4) and their five fixed tasks each.

Both scenes are static boxes in front of the Fetch-like arm (:mod:`sharp_mj.robots_xml.fetch`),
whose base sits at the origin facing +x; the base's footprint (radius 0.3 m) is kept clear.

* **M1, shelf cabinet**: a table (top at 0.50 m) with a cabinet on it, open toward the robot,
  with two bays (left ``y > 0`` and right ``y < 0``) on three levels. Each compartment is 0.415 m
  wide, 0.25-0.265 m high and 0.33 m deep, so the gripper and forearm must pass the compartment's
  front opening; a free area beside the cabinet on the table is a seventh region.
* **M2, window and slot**: a wall 0.6 m in front of the robot with a 0.40 m x 0.30 m window
  (``y`` in [-0.45, -0.05] m, ``z`` in [0.80, 1.10] m), a block table behind the wall, and a side
  table (``y > 0``, top at 0.70 m) with an apron and a low rail along its near edge, leaving a
  0.31 m slot (``z`` in [0.25, 0.56] m) into the space under its top.

Every task's start and goal lie in different compartments, so a path must pass at least one
opening. Starts and goals are collision-free with at least :data:`TASK_CLEARANCE` of clearance,
``goal_ee`` is the forward kinematics of ``goal``, and each task has an RRT-Connect plan (see
``tests/test_fetch.py``). The configurations were found offline by inverse kinematics (mink) on
end-effector targets inside the compartments, then rounded to 1e-3.
"""

from __future__ import annotations

from dataclasses import dataclass

from sharp_mj.core.exceptions import TaskError, UnknownNameError
from sharp_mj.core.world import Box, Scene

TASK_CLEARANCE = 0.05  # [m], least distance of start and goal configurations to any obstacle
BOUNDS = (-1.0, 2.0, -1.5, 1.5)  # [m], (xmin, xmax, ymin, ymax) of both scenes' floors

Point = tuple[float, float, float]
Slab = tuple[str, Point, Point]  # name, min, max corner


@dataclass(frozen=True)
class ArmTask:
    """One manipulation task: an 8-DOF start and goal configuration of the Fetch arm.

    Attributes:
        start: Start configuration, in the order of ``Fetch.dofs``, in [m] and [rad].
        goal: Goal configuration.
        goal_ee: End-effector (``ee`` site) position at ``goal`` in [m].
        start_region: Name of the compartment holding the end effector at ``start``.
        goal_region: Name of the compartment holding the end effector at ``goal``.
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    goal_ee: tuple[float, float, float]
    start_region: str = ""
    goal_region: str = ""

    def __post_init__(self) -> None:
        if len(self.start) != 8 or len(self.goal) != 8 or len(self.goal_ee) != 3:
            raise TaskError(
                f"an ArmTask needs an 8-DOF start and goal and a 3-D goal_ee, got lengths "
                f"{len(self.start)}, {len(self.goal)}, {len(self.goal_ee)}"
            )


@dataclass(frozen=True)
class Opening:
    """An opening the gripper and forearm can pass: a window, a compartment front or a slot.

    Attributes:
        name: Unique in the scene.
        kind: ``"window"``, ``"compartment"`` or ``"slot"``.
        center: Centre of the opening's free box in [m] (world frame).
        half_size: Half extents of the free box along world x, y, z in [m]: the hole through the
            wall, the compartment's inside, the slot between rail and apron.
        inward: Unit vector along which the arm passes, pointing away from the robot.
        framed: World axes along which obstacles bound the free box on both sides.
    """

    name: str
    kind: str
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    inward: tuple[float, float, float]
    framed: tuple[int, ...]


# -- geometry, as axis-aligned slabs given by their corners [m] ------------------------------------
_T = 0.03  # board thickness of the cabinet and the wall

_M1: tuple[Slab, ...] = (
    ("table_top", (0.50, -0.75, 0.46), (1.10, 0.75, 0.50)),
    *(
        (f"table_leg_{i}", (x - 0.025, y - 0.025, 0.0), (x + 0.025, y + 0.025, 0.46))
        for i, (x, y) in enumerate(((0.53, -0.72), (0.53, 0.72), (1.07, -0.72), (1.07, 0.72)))
    ),
    ("cabinet_back", (0.95, -0.46, 0.50), (0.98, 0.46, 1.36)),
    ("cabinet_side_left", (0.62, 0.43, 0.50), (0.98, 0.46, 1.36)),
    ("cabinet_side_right", (0.62, -0.46, 0.50), (0.98, -0.43, 1.36)),
    ("cabinet_divider", (0.62, -0.015, 0.50), (0.95, 0.015, 1.33)),
    ("cabinet_shelf_1", (0.62, -0.43, 0.765), (0.95, 0.43, 0.795)),
    ("cabinet_shelf_2", (0.62, -0.43, 1.045), (0.95, 0.43, 1.075)),
    ("cabinet_top", (0.62, -0.46, 1.33), (0.98, 0.46, 1.36)),
)

_M2: tuple[Slab, ...] = (
    ("wall_below_window", (0.60, -0.90, 0.0), (0.63, 0.30, 0.80)),
    ("wall_above_window", (0.60, -0.90, 1.10), (0.63, 0.30, 1.50)),
    ("wall_left_of_window", (0.60, -0.05, 0.80), (0.63, 0.30, 1.10)),
    ("wall_right_of_window", (0.60, -0.90, 0.80), (0.63, -0.45, 1.10)),
    ("back_table", (0.70, -0.80, 0.0), (1.20, 0.10, 0.70)),
    ("side_table_top", (-0.10, 0.42, 0.66), (0.70, 1.00, 0.70)),
    ("side_table_apron", (-0.10, 0.42, 0.56), (0.70, 0.45, 0.66)),
    ("side_table_rail", (-0.10, 0.42, 0.0), (0.70, 0.47, 0.25)),
    ("side_table_support", (-0.10, 0.85, 0.0), (0.70, 1.00, 0.66)),
)

_LAYOUTS: dict[str, tuple[Slab, ...]] = {"m1": _M1, "m2": _M2}


def _opening(
    name: str, kind: str, lo: Point, hi: Point, inward: Point, framed: tuple[int, ...]
) -> Opening:
    center = tuple(round((a + b) / 2, 6) for a, b in zip(lo, hi, strict=True))
    half = tuple(round((b - a) / 2, 6) for a, b in zip(lo, hi, strict=True))
    return Opening(name, kind, center, half, inward, framed)  # type: ignore[arg-type]


_LEVELS = ((0.50, 0.765), (0.795, 1.045), (1.075, 1.33))  # M1's compartment floors and ceilings
_BAYS = {"left": (0.015, 0.43), "right": (-0.43, -0.015)}
_OPENINGS: dict[str, tuple[Opening, ...]] = {
    "m1": tuple(
        _opening(
            f"shelf_{k}_{bay}",
            "compartment",
            (0.62, y0, z0),
            (0.95, y1, z1),
            (1.0, 0.0, 0.0),
            (1, 2),
        )
        for k, (z0, z1) in enumerate(_LEVELS)
        for bay, (y0, y1) in _BAYS.items()
    ),
    "m2": (
        _opening(
            "window", "window", (0.60, -0.45, 0.80), (0.63, -0.05, 1.10), (1.0, 0.0, 0.0), (1, 2)
        ),
        _opening("slot", "slot", (-0.10, 0.42, 0.25), (0.70, 0.47, 0.56), (0.0, 1.0, 0.0), (2,)),
    ),
}


def openings(name: str) -> tuple[Opening, ...]:
    """The openings of manipulation scene ``name``: M1's six compartments, M2's window and slot."""
    key = name.lower()
    if key not in _OPENINGS:
        raise UnknownNameError("manipulation scene", name, _OPENINGS)
    return _OPENINGS[key]


def _box(slab: Slab) -> Box:
    name, (x0, y0, z0), (x1, y1, z1) = slab
    center = (round((x0 + x1) / 2, 6), round((y0 + y1) / 2, 6), round((z0 + z1) / 2, 6))
    half = (round((x1 - x0) / 2, 6), round((y1 - y0) / 2, 6), round((z1 - z0) / 2, 6))
    return Box(center, half, name=name)


def scene_names() -> tuple[str, ...]:
    """Names of the manipulation scenes."""
    return tuple(_LAYOUTS)


def scene(name: str) -> Scene:
    """The static scene of manipulation environment ``name`` (``"m1"`` or ``"m2"``)."""
    key = name.lower()
    if key not in _LAYOUTS:
        raise UnknownNameError("manipulation scene", name, _LAYOUTS)
    return Scene(key, tuple(_box(s) for s in _LAYOUTS[key]), BOUNDS, enclose=False)


# -- tasks ----------------------------------------------------------------------------------------
# Named poses per scene: (configuration, end-effector position at it), both rounded. A pose is named
# after the compartment holding its end effector.
Pose = tuple[tuple[float, ...], tuple[float, float, float]]

_POSES: dict[str, dict[str, Pose]] = {
    "m1": {
        "beside_cabinet": (
            (0.326, 1.172, 0.33, 0.393, 0.622, 0.932, -1.545, -0.687),
            (0.5504, 0.619, 0.7496),
        ),
        "shelf_0_left": (
            (0.221, 0.858, 0.295, -0.626, 1.344, 0.927, -1.134, 0.437),
            (0.8002, 0.2194, 0.6407),
        ),
        "shelf_0_right": (
            (0.327, -0.272, 0.503, -0.374, 0.941, -0.078, -1.502, 0.332),
            (0.7994, -0.2199, 0.6403),
        ),
        "shelf_1_left": (
            (0.302, 0.395, -0.435, 0.113, 1.857, 0.439, -1.477, -0.156),
            (0.8001, 0.2191, 0.9201),
        ),
        "shelf_1_right": (
            (0.33, 0.019, -0.078, -0.803, 1.751, -0.042, -1.682, 0.796),
            (0.7994, -0.2199, 0.92),
        ),
        "shelf_2_left": (
            (0.078, 0.692, -0.091, 0.34, -1.466, -0.696, 1.341, -0.252),
            (0.8003, 0.2201, 1.1998),
        ),
        "shelf_2_right": (
            (0.086, -0.841, -0.17, -0.581, -1.465, 0.835, 1.179, 0.437),
            (0.7999, -0.2201, 1.2005),
        ),
    },
    "m2": {
        "front_of_wall": (
            (0.234, 0.179, -0.619, 1.472, -1.65, 0.948, -1.603, 1.626),
            (0.449, -0.2495, 0.9003),
        ),
        "front_of_wall_low": (
            (0.356, -1.068, 0.919, -0.325, 0.769, -0.815, -1.81, 0.03),
            (0.4507, -0.2997, 0.55),
        ),
        "through_window": (
            (0.296, -0.14, -0.281, -0.597, 1.625, -0.274, -1.475, 0.623),
            (0.8495, -0.25, 0.9201),
        ),
        "above_side_table": (
            (0.334, 0.863, -0.286, 0.006, 1.986, -0.71, -1.664, -0.089),
            (0.2999, 0.6501, 0.9001),
        ),
        "under_side_table": (
            (0.125, 0.406, 0.645, 0.565, 1.135, -1.393, -1.161, -0.339),
            (0.3002, 0.62, 0.4208),
        ),
    },
}

_TASK_POSES: dict[str, tuple[tuple[str, str], ...]] = {
    "m1": (
        ("beside_cabinet", "shelf_0_left"),
        ("shelf_0_left", "shelf_1_right"),
        ("shelf_1_left", "shelf_2_right"),
        ("shelf_2_left", "shelf_0_right"),
        ("shelf_2_right", "shelf_1_left"),
    ),
    "m2": (
        ("front_of_wall", "through_window"),
        ("above_side_table", "under_side_table"),
        ("under_side_table", "through_window"),
        ("through_window", "above_side_table"),
        ("front_of_wall_low", "through_window"),
    ),
}


def _tasks(name: str) -> tuple[ArmTask, ...]:
    poses = _POSES[name]
    return tuple(
        ArmTask(poses[s][0], poses[g][0], poses[g][1], start_region=s, goal_region=g)
        for s, g in _TASK_POSES[name]
    )


TASKS: dict[str, tuple[ArmTask, ...]] = {name: _tasks(name) for name in _LAYOUTS}
"""The five fixed tasks of each manipulation scene."""


def tasks(name: str) -> tuple[ArmTask, ...]:
    """The five fixed tasks of manipulation scene ``name``."""
    key = name.lower()
    if key not in TASKS:
        raise UnknownNameError("manipulation scene", name, TASKS)
    return TASKS[key]
