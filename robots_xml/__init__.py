"""MJCF robot models and the modules that name their parts.

Each robot is one MJCF file (primitive geometry only) next to one Python module defining its
:class:`~sharp_mj.core.robot.Robot` subclass. The built-in robots are imported on first use; add a robot
of your own with :func:`register_robot` (or through the ``sharp_mj.plugins`` entry-point group).
"""

from __future__ import annotations

import importlib

from sharp_mj.core.exceptions import DuplicateNameError, UnknownNameError
from sharp_mj.core.robot import Robot

_BUILTIN: dict[str, tuple[str, str]] = {
    "point": ("sharp_mj.robots_xml.point", "Point"),
    "husky": ("sharp_mj.robots_xml.husky", "Husky"),
    "limo": ("sharp_mj.robots_xml.limo", "Limo"),
    "fetch": ("sharp_mj.robots_xml.fetch", "Fetch"),
}
_REGISTERED: dict[str, type[Robot]] = {}


def register_robot(robot: type[Robot], *, replace: bool = False) -> type[Robot]:
    """Register a robot class under ``robot.name``; usable as a class decorator."""
    name = robot.name
    taken = name in _BUILTIN or name in _REGISTERED
    if taken and not replace and _REGISTERED.get(name) is not robot:
        raise DuplicateNameError(f"a robot named {name!r} is registered already")
    _REGISTERED[name] = robot
    return robot


def robot_names() -> tuple[str, ...]:
    """Names of every available robot, built-in and registered."""
    return tuple(sorted(set(_BUILTIN) | set(_REGISTERED)))


def robot_class(name: str) -> type[Robot]:
    """The robot class registered under ``name``."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    if name not in _BUILTIN:
        raise UnknownNameError("robot", name, robot_names())
    module, attr = _BUILTIN[name]
    cls: type[Robot] = getattr(importlib.import_module(module), attr)
    _REGISTERED[name] = cls
    return cls


def get_robot(name: str) -> Robot:
    """An instance of the robot registered under ``name``."""
    return robot_class(name)()


__all__ = ["get_robot", "register_robot", "robot_class", "robot_names"]
