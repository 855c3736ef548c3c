"""Extension: a user's robot and map, registered explicitly or through an entry point."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sharp_mj.core.exceptions import DuplicateNameError

PLUGIN = """
from pathlib import Path
from typing import ClassVar

from sharp_mj import tasks
from sharp_mj.robots_xml.point import Point
from sharp_mj.tasks.builtin import map_scene
from sharp_mj.tasks.registry import EnvironmentSpec, TaskDefinition

HERE = Path(__file__).parent


class SmallPoint(Point):
    name: ClassVar[str] = "small_point"
    xml_file: ClassVar[str] = str(HERE / "small_point.xml")


def register():
    tasks.register_robot(SmallPoint)
    tasks.register_environment(
        EnvironmentSpec(
            name="corridor",
            kind="navigation",
            robots=("small_point", "point"),
            scene_factory=lambda: map_scene(HERE / "corridor.yaml"),
            tasks_factory=lambda: (TaskDefinition(start=(1.0, 1.0), goal=(8.0, 1.0)),),
        )
    )
"""


def _make_plugin(root: Path) -> None:
    from sharp_mj.core.maps import OccupancyMap, save_map
    from sharp_mj.robots_xml import get_robot

    package = root / "corridor_plugin"
    package.mkdir()
    (package / "__init__.py").write_text(PLUGIN)
    xml = get_robot("point").xml_path().read_text().replace('size="0.2 0.1"', 'size="0.1 0.1"')
    (package / "small_point.xml").write_text(xml)
    grid = np.zeros((20, 100), dtype=bool)
    grid[0] = grid[-1] = grid[:, 0] = grid[:, -1] = True
    save_map(OccupancyMap(grid, 0.1), package / "corridor.yaml")
    dist = root / "corridor_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: corridor-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[sharp_mj.plugins]\ncorridor = corridor_plugin:register\n"
    )


def test_entry_point_plugin_adds_a_robot_and_a_map(tmp_path: Path) -> None:
    _make_plugin(tmp_path)
    script = textwrap.dedent(
        """
        import numpy as np
        from sharp_mj import tasks
        assert ("small_point", "corridor") in tasks.all_tasks()
        env = tasks.load("small_point", "corridor", task_kwargs={"task_id": 0, "noise": 0.0})
        ts = env.reset()
        while not ts.last():
            ts = env.step(np.array([0.1, 0.0]))
        print(env.status.value, env.physics.world.model.geom("point_disc").size[0])
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(tmp_path), "MUJOCO_GL": "disable", "PATH": ""},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["reached_goal", "0.1"]


def test_duplicate_registration_is_refused() -> None:
    from sharp_mj import tasks
    from sharp_mj.robots_xml.point import Point

    class Impostor(Point):
        name = "husky"

    with pytest.raises(DuplicateNameError):
        tasks.register_robot(Impostor)
    with pytest.raises(DuplicateNameError):
        tasks.register_environment(tasks.ENVIRONMENTS["s1"])
