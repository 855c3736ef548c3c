"""The metadata record of a run: what was run, with which seeds, noise and code.

:func:`metadata_for` describes a :class:`~sharp_mj.tasks.SharpEnvironment` as one
JSON-serialisable mapping; the MCAP sink stores it as the file's metadata record and the Rerun sink
as a document. ``sharp replay verify`` compares the digests it holds with the rebuilt world's.
"""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from sharp_mj.core import numerics
from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.noise import ControlNoise
from sharp_mj.core.seeding import EpisodeSeeds
from sharp_mj.core.version import __version__
from sharp_mj.core.world import World

if TYPE_CHECKING:
    from sharp_mj.tasks import SharpEnvironment

FORMAT: str = "sharp-mj-recording"
FORMAT_VERSION: int = 1


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def world_digest(world: World) -> str:
    """sha256 of the compiled world's MJCF (robot, scene and options)."""
    return sha256_text(world.to_xml())


@functools.cache
def git_describe() -> str | None:
    """``git describe --always --dirty --tags`` of the source tree, if it is a git checkout."""
    here = Path(__file__).resolve().parents[1]  # the checkout (replay/ is at its top)
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() or None


def code_version() -> dict[str, Any]:
    """Versions of the code that produced a recording."""
    return {
        "sharp_mj": __version__,
        "git": git_describe(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "platform": f"{sys.platform}-{platform.machine()}",
    }


def noise_description(noise: ControlNoise) -> dict[str, Any]:
    """The noise model, its radius delta and its parameters."""
    params = {k: float(v) for k, v in vars(noise.model).items() if isinstance(v, int | float)}
    return {
        "model": noise.model.name,
        "delta": float(noise.delta),
        "params": params,
        "step_bound": [float(v) for v in noise.step_bound],
    }


def metadata_for(env: SharpEnvironment, **extra: Any) -> dict[str, Any]:
    """The metadata record of a run on ``env``.

    Args:
        env: The environment the run's rollouts use.
        **extra: More JSON-serialisable entries (planner settings, benchmark cell).

    Returns:
        ``robot``, ``env``, ``task_kwargs``, ``environment`` (how to rebuild it with
        :func:`sharp_mj.tasks.load`), ``seeds`` (root seed and stream layout), ``noise`` (model and
        delta), ``timing``, ``code`` (versions, git describe), ``mjcf_sha256`` (compiled world),
        ``robot_mjcf_sha256`` (robot file), ``map`` (name and sha256) and ``scene_sha256``.
    """
    physics, task = env.physics, env.task
    world, robot = physics.world, physics.robot
    occupancy = world.scene.occupancy
    description = dict(env.description)
    try:
        robot_file = hashlib.sha256(robot.xml_path().read_bytes()).hexdigest()
    except (OSError, ModelError):
        robot_file = None
    meta: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "robot": robot.name,
        "robot_kind": robot.kind,
        "dof_names": list(robot.dof_names),
        "env": description.get("env", world.scene.name),
        "task_kwargs": dict(description.get("task_kwargs", {})),
        "environment": description,
        "seeds": {
            "root_seed": task.seed,
            "layout": EpisodeSeeds(task.seed, 0).layout(),
        },
        "noise": noise_description(task.noise),
        "goal": {
            "configuration": list(task.goal.configuration),
            "position": list(task.goal.position),
            "tolerance": task.goal.tolerance,
        },
        "timing": {
            "timestep": robot.timestep,
            "control_period": robot.control_period,
            "n_sub_steps": robot.n_sub_steps,
            "controller_substeps": robot.controller_substeps,
            "step_limit": env.step_limit if np.isfinite(env.step_limit) else None,
        },
        "code": code_version(),
        "numerics": numerics.current().as_dict(),
        "mjcf_sha256": world_digest(world),
        "robot_mjcf_sha256": robot_file,
        "scene_sha256": world.scene.sha256(),
        "map": None
        if occupancy is None
        else {
            "name": occupancy.name,
            "sha256": occupancy.sha256(),
            "shape": list(occupancy.shape),
            "resolution": occupancy.resolution,
            "origin": list(occupancy.origin),
        },
    }
    meta.update(extra)
    return meta


def flat_metadata(run_id: str, metadata: Mapping[str, Any], document: str) -> dict[str, str]:
    """The string-to-string form of an MCAP metadata record: headline fields plus the document."""
    out = {"run_id": run_id, "json": document}
    for key in ("robot", "env", "mjcf_sha256", "scene_sha256"):
        if metadata.get(key) is not None:
            out[key] = str(metadata[key])
    noise = metadata.get("noise")
    if isinstance(noise, Mapping):
        out["noise"] = f"{noise.get('model')} delta={noise.get('delta')}"
    seeds = metadata.get("seeds")
    if isinstance(seeds, Mapping):
        out["root_seed"] = str(seeds.get("root_seed"))
    code = metadata.get("code")
    if isinstance(code, Mapping):
        out["code"] = f"sharp_mj {code.get('sharp_mj')} ({code.get('git') or 'no git'})"
    map_info = metadata.get("map")
    if isinstance(map_info, Mapping):
        out["map_sha256"] = str(map_info.get("sha256"))
    return out
